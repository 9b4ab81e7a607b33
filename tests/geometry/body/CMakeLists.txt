# Geometry tests. SMPL-X-layout fixtures are generated at build time by make_smplx_fixtures.py
# (numpy; Debian's /usr/bin/python3 has it) into the build tree: no binary fixture is committed.
set(CTRLAVATAR_NUMPY_PYTHON /usr/bin/python3 CACHE FILEPATH "A Python 3 with numpy, for the geometry test fixtures")
execute_process(COMMAND ${CTRLAVATAR_NUMPY_PYTHON} -c "import numpy"
                RESULT_VARIABLE numpy_missing OUTPUT_QUIET ERROR_QUIET)
set(fixture_dir ${CMAKE_CURRENT_BINARY_DIR}/fixtures)
if(numpy_missing)
  message(WARNING "ctrlavatar: ${CTRLAVATAR_NUMPY_PYTHON} has no numpy; the SMPL-X fixture tests will be skipped "
                  "(apt-get install python3-numpy, or set CTRLAVATAR_NUMPY_PYTHON)")
  set(fixture_dir "")
else()
  add_custom_command(
    OUTPUT ${fixture_dir}/stamp
    COMMAND ${CTRLAVATAR_NUMPY_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/make_smplx_fixtures.py ${fixture_dir}
    COMMAND ${CTRLAVATAR_NUMPY_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/make_gltf_fixtures.py ${fixture_dir}
    COMMAND ${CMAKE_COMMAND} -E touch ${fixture_dir}/stamp
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/make_smplx_fixtures.py ${CMAKE_CURRENT_SOURCE_DIR}/make_gltf_fixtures.py
    COMMENT "Generating SMPL-X-layout and glTF test fixtures with numpy")
  add_custom_target(geometry_fixtures DEPENDS ${fixture_dir}/stamp)
endif()

function(ctrlavatar_add_geometry_test name)
  ctrlavatar_add_test(${name} ${ARGN})
  target_compile_definitions(${name} PRIVATE CTRLAVATAR_GEOMETRY_FIXTURES="${fixture_dir}")
  if(TARGET geometry_fixtures)
    add_dependencies(${name} geometry_fixtures)
  endif()
endfunction()

ctrlavatar_add_geometry_test(test_geometry_npy npy_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_smplx smplx_model_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_gltf_fixtures gltf_fixture_test.cpp)

ctrlavatar_add_geometry_test(test_geometry_kinematics kinematics_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_pose_io pose_io_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_preview preview_test.cpp)
target_link_libraries(test_geometry_preview PRIVATE OpenImageIO::OpenImageIO)
ctrlavatar_add_geometry_test(test_geometry_robustness robustness_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_builtin_body builtin_body_test.cpp)

# Two tests cross-check against assimp, an independent reader of glTF and BVH (CesiumMan's joint
# matrices, CMU BVH forward kinematics); only they link it, the library does not.
find_package(assimp CONFIG QUIET)
if(assimp_FOUND)
  ctrlavatar_add_geometry_test(test_geometry_gltf gltf_skin_test.cpp)
  target_link_libraries(test_geometry_gltf PRIVATE assimp::assimp)
  ctrlavatar_add_geometry_test(test_geometry_bvh_retarget bvh_retarget_test.cpp)
  target_link_libraries(test_geometry_bvh_retarget PRIVATE assimp::assimp)
else()
  message(WARNING "ctrlavatar: assimp not found (apt-get install libassimp-dev): "
                  "test_geometry_gltf and test_geometry_bvh_retarget are not built")
endif()

# Host mesh toolkit for generated meshes: marching tetrahedra, topology checks, decimation, relaxation.
ctrlavatar_add_geometry_test(test_geometry_isosurface isosurface_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_mesh_topology mesh_topology_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_mesh_decimation mesh_decimation_test.cpp)
ctrlavatar_add_geometry_test(test_geometry_mesh_relaxation mesh_relaxation_test.cpp)
