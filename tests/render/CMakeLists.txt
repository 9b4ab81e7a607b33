# render/: the host preview rasterizer and PNG output; the image losses and the VGG16 perceptual loss.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_render)
ctrlavatar_add_test(test_geometry_preview preview_test.cpp)
target_link_libraries(test_geometry_preview PRIVATE OpenImageIO::OpenImageIO)
ctrlavatar_add_test(test_render_image_losses image_losses_test.cpp)
ctrlavatar_add_test(test_render_vgg vgg_test.cpp)
