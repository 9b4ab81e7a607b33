# host/stages: one job each (view, synth, check), through their Request/Report functions.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_stages)
ctrlavatar_add_test(test_synth synth_test.cpp)
ctrlavatar_add_test(test_view view_test.cpp)
ctrlavatar_add_test(test_report report_test.cpp)
