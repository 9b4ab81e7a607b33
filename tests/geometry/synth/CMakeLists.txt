# geometry/synth: garment bindings and the synthesizer (the stage that writes subjects: tests/host/stages).
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_garment_binding garment_binding_test.cpp)
ctrlavatar_add_test(test_subject_synthesizer subject_synthesizer_test.cpp)
# The synthesizer on a glTF rig (MakeHuman): one posing shared with view and the library, stated bounds.
ctrlavatar_add_test(test_synth_rig_posing rig_posing_test.cpp)
