# geometry/io: PLY, OBJ, glTF scans, .npy.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_geometry_npy npy_test.cpp)
ctrlavatar_add_test(test_mesh_io mesh_io_test.cpp gltf_scan_test.cpp)
# The skinned .glb writer, reloaded with tinygltf itself (linked here for the reload only) and,
# where assimp is installed, read by assimp's independent glTF 2.0 importer.
find_package(assimp CONFIG QUIET)
if(assimp_FOUND)
  ctrlavatar_add_test(test_gltf_writer gltf_writer_test.cpp gltf_writer_assimp_test.cpp)
  target_link_libraries(test_gltf_writer PRIVATE TinyGLTF::TinyGLTF assimp::assimp)
else()
  message(WARNING "ctrlavatar: assimp not found (apt-get install libassimp-dev): the writer's assimp cross-check is not built")
  ctrlavatar_add_test(test_gltf_writer gltf_writer_test.cpp)
  target_link_libraries(test_gltf_writer PRIVATE TinyGLTF::TinyGLTF)
endif()
