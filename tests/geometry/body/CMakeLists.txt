# geometry/body: SMPL-X and glTF bodies, kinematics, poses and motion, BVH retargeting, the built-in body.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_geometry_smplx smplx_model_test.cpp)
ctrlavatar_add_test(test_geometry_gltf_fixtures gltf_fixture_test.cpp)

ctrlavatar_add_test(test_geometry_kinematics kinematics_test.cpp)
ctrlavatar_add_test(test_geometry_pose_io pose_io_test.cpp)
ctrlavatar_add_test(test_geometry_robustness robustness_test.cpp)
ctrlavatar_add_test(test_geometry_hostile_input hostile_input_test.cpp)
ctrlavatar_add_test(test_geometry_builtin_body builtin_body_test.cpp)

# Two tests cross-check against assimp, an independent reader of glTF and BVH (CesiumMan's joint
# matrices, CMU BVH forward kinematics); only they link it, the library does not.
find_package(assimp CONFIG QUIET)
if(assimp_FOUND)
  ctrlavatar_add_test(test_geometry_gltf gltf_skin_test.cpp)
  target_link_libraries(test_geometry_gltf PRIVATE assimp::assimp)
  ctrlavatar_add_test(test_geometry_bvh_retarget bvh_retarget_test.cpp)
  target_link_libraries(test_geometry_bvh_retarget PRIVATE assimp::assimp)
else()
  message(WARNING "ctrlavatar: assimp not found (apt-get install libassimp-dev): "
                  "test_geometry_gltf and test_geometry_bvh_retarget are not built")
endif()
ctrlavatar_add_test(test_body_loader body_loader_test.cpp)
ctrlavatar_add_test(test_geometry_rig_retarget rig_retarget_test.cpp)
