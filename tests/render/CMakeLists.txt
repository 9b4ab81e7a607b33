# render/: the host preview rasterizer and PNG output.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_render)
ctrlavatar_add_test(test_geometry_preview preview_test.cpp)
target_link_libraries(test_geometry_preview PRIVATE OpenImageIO::OpenImageIO)
