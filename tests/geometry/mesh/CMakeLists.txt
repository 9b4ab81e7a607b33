# geometry/mesh: marching tetrahedra, topology checks, decimation, relaxation, winding numbers,
# point-to-mesh distances and the geometry metrics.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_geometry_isosurface isosurface_test.cpp)
ctrlavatar_add_test(test_geometry_mesh_topology mesh_topology_test.cpp)
ctrlavatar_add_test(test_geometry_mesh_decimation mesh_decimation_test.cpp)
ctrlavatar_add_test(test_geometry_mesh_relaxation mesh_relaxation_test.cpp)
ctrlavatar_add_test(test_winding_number winding_number_test.cpp)
ctrlavatar_add_test(test_mesh_distance mesh_distance_test.cpp)
ctrlavatar_add_test(test_mesh_metrics metrics_test.cpp)
