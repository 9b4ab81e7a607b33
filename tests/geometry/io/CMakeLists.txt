# geometry/io: PLY, OBJ, glTF scans, .npy.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_geometry_npy npy_test.cpp)
ctrlavatar_add_test(test_mesh_io mesh_io_test.cpp gltf_scan_test.cpp)
# The skinned .glb writer, reloaded with tinygltf itself (linked here for the reload only).
ctrlavatar_add_test(test_gltf_writer gltf_writer_test.cpp)
target_link_libraries(test_gltf_writer PRIVATE TinyGLTF::TinyGLTF)
