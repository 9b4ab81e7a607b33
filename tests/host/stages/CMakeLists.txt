# host/stages: one job each (view, synth, check), through their Request/Report functions.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_stages)
ctrlavatar_add_test(test_synth synth_test.cpp)
ctrlavatar_add_test(test_view view_test.cpp)
# The engine-ready glb export: compression, playback, an independent reader (< 30 s).
ctrlavatar_add_test(test_export export_test.cpp)
# Blender imports the exported glb and evaluates it at three frames (needs `blender`; fails without).
ctrlavatar_add_test(test_export_blender export_blender_test.cpp)
