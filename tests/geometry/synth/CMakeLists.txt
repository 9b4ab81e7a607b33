# `ctrlavatar synth`: garment bindings, the synthesizer's measurable promises, the CLI end to end.
ctrlavatar_add_test(test_garment_binding garment_binding_test.cpp)
ctrlavatar_add_test(test_synth synth_test.cpp)
ctrlavatar_add_test(test_synth_cli synth_cli_test.cpp)
target_compile_definitions(test_synth_cli PRIVATE CTRLAVATAR_CLI="$<TARGET_FILE:ctrlavatar>")
add_dependencies(test_synth_cli ctrlavatar)
