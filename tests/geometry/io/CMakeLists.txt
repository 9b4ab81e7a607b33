# geometry/io: PLY, OBJ, glTF scans, .npy.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_geometry_npy npy_test.cpp)
ctrlavatar_add_test(test_mesh_io mesh_io_test.cpp gltf_scan_test.cpp)
