# render/: the host preview, cameras, the device rasterizer, the image losses and the VGG16 perceptual loss.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_render)
ctrlavatar_add_test(test_geometry_preview preview_test.cpp)
target_link_libraries(test_geometry_preview PRIVATE OpenImageIO::OpenImageIO)
ctrlavatar_add_test(test_camera camera_test.cpp)

# The rasterizer test re-runs this probe under POCL_MAX_PTHREAD_COUNT=1 and =2 (one process each).
add_executable(raster_probe raster_probe.cpp)
target_link_libraries(raster_probe PRIVATE ctrlavatar_render ctrlavatar_warnings)
ctrlavatar_add_test(test_rasterizer raster_test.cpp)
target_compile_definitions(test_rasterizer PRIVATE CTRLAVATAR_RASTER_PROBE="$<TARGET_FILE:raster_probe>")
add_dependencies(test_rasterizer raster_probe)

ctrlavatar_add_test(test_render_image_losses image_losses_test.cpp)
ctrlavatar_add_test(test_render_vgg vgg_test.cpp)

# The texture stage's parts: the colour field, one texture step, the appearance metrics, and
# fitting the colour MLP to renders of a small textured subject.
ctrlavatar_add_test(test_render_color_field color_field_test.cpp)
ctrlavatar_add_test(test_render_color_field_fit color_field_fit_test.cpp)
# The texture step test re-runs this probe under POCL_MAX_PTHREAD_COUNT=1 and =2 (one process each).
add_executable(texture_probe texture_probe.cpp)
target_link_libraries(texture_probe PRIVATE ctrlavatar_render ctrlavatar_test_support ctrlavatar_warnings)
ctrlavatar_add_test(test_render_texture_step texture_step_test.cpp)
target_compile_definitions(test_render_texture_step PRIVATE CTRLAVATAR_TEXTURE_PROBE="$<TARGET_FILE:texture_probe>")
add_dependencies(test_render_texture_step texture_probe)
ctrlavatar_add_test(test_render_metrics metrics_test.cpp)
ctrlavatar_add_test(test_render_texture_fit texture_fit_test.cpp)
ctrlavatar_add_test(test_render_lpips lpips_test.cpp)
ctrlavatar_add_test(test_render_plot plot_test.cpp)
