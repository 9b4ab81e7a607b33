# The CLI end to end: --help on every subcommand, devices, smoke; `ctrlavatar synth`.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_stages)
ctrlavatar_add_test(test_cli cli_test.cpp)
ctrlavatar_uses_cli(test_cli)
ctrlavatar_add_test(test_synth_cli synth_cli_test.cpp)
ctrlavatar_uses_cli(test_synth_cli)
ctrlavatar_add_test(test_extract_cli extract_cli_test.cpp)
ctrlavatar_uses_cli(test_extract_cli)
