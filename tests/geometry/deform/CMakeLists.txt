set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
# Device kinematics, LBS, the skinning grid and the Broyden deformer, each against float64 host
# references; one executable (one process: the kernels build once).
ctrlavatar_add_test(test_deformer kinematics_test.cpp lbs_test.cpp skinning_grid_test.cpp broyden_test.cpp
                    body_round_trip_test.cpp mlp_field_test.cpp)
# Top-4 influences and corrective morph compression for the glTF export (host only, < 1 s).
ctrlavatar_add_test(test_skin_export skin_export_test.cpp)
