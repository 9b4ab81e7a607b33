# geometry/synth: garment bindings and the synthesizer (the stage that writes subjects: tests/host/stages).
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_garment_binding garment_binding_test.cpp)
ctrlavatar_add_test(test_subject_synthesizer subject_synthesizer_test.cpp)
