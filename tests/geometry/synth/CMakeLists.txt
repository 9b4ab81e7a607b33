# geometry/synth: garment bindings (the synthesizer itself is tested as a stage, tests/host/stages).
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_garment_binding garment_binding_test.cpp)
