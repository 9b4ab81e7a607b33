# host/stages: one job each (view, synth, check), through their Request/Report functions.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_stages)
ctrlavatar_add_test(test_synth synth_test.cpp)
ctrlavatar_add_test(test_view view_test.cpp)
ctrlavatar_add_test(test_train_geometry train_geometry_test.cpp)
# The engine-ready glb export: compression, playback, an independent reader (< 30 s).
ctrlavatar_add_test(test_export export_test.cpp)
# The glb's baked texture atlas: mip-level renders vs vertex colours, split playback, round trip (< 20 s).
ctrlavatar_add_test(test_export_atlas export_atlas_test.cpp)
# Blender and three.js r111 (in Chromium) play the exported glb at three frames (need `blender`,
# `chromium` and `libjs-three`; fail without them).
ctrlavatar_add_test(test_export_clients export_clients_test.cpp)
ctrlavatar_add_test(test_report report_test.cpp)
# The report's viewer in headless Chromium against our rasterizer (needs chromium and libjs-three:
# tools/install-deps.sh); the glb is written with tinygltf directly.
ctrlavatar_add_test(test_report_browser report_browser_test.cpp)
target_link_libraries(test_report_browser PRIVATE TinyGLTF::TinyGLTF)
# The demo stage on a tiny subject: one folder with its report; honest failure; resumable.
ctrlavatar_add_test(test_demo demo_test.cpp)
# The texture stage on a tiny avatar trained in the fixture (< 60 s).
ctrlavatar_add_test(test_train_texture train_texture_test.cpp)
# animate and export AVATAR on a tiny avatar trained in the test; Blender plays the avatar glb
# (needs `blender`; fails without it).
ctrlavatar_add_test(test_animate animate_test.cpp)
ctrlavatar_uses_cli(test_animate)
# eval: the metrics' known answers, every row/frame/part of metrics.json, the oracle (< 40 s).
ctrlavatar_add_test(test_eval eval_test.cpp)
# edit-texture: a painted square follows new poses, the rest stays (< 60 s).
ctrlavatar_add_test(test_edit_texture edit_texture_test.cpp)
ctrlavatar_uses_cli(test_edit_texture)
# The geometry stage learns: 300 steps of the cpu networks (occupancy PE6) on a 2-frame clothed
# subject reach the measured held-out accuracy, far above the body prior alone (~35–45 s). PoCL
# trains on every core, so the test takes both of CI's slots: beside another test the 600-step
# version ran 61–69 s, over issue 16's 60 s of CI time.
ctrlavatar_add_test(test_geometry_accuracy geometry_accuracy_test.cpp)
set_tests_properties(test_geometry_accuracy PROPERTIES PROCESSORS 2)
