ctrlavatar_add_test(test_device_selection device_selection_test.cpp)
ctrlavatar_add_test(test_buffer buffer_test.cpp)
ctrlavatar_add_test(test_kernel kernel_test.cpp)
ctrlavatar_add_test(test_embedded_kernels embedded_kernels_test.cpp)
ctrlavatar_add_test(test_program_cache program_cache_test.cpp)

# The reduction test re-runs this probe under POCL_MAX_PTHREAD_COUNT=1 and =2 (PoCL reads the
# variable at start-up, so each setting needs its own process).
add_executable(reduce_probe reduce_probe.cpp)
target_link_libraries(reduce_probe PRIVATE ctrlavatar_lib ctrlavatar_warnings)
ctrlavatar_add_test(test_reduce reduce_test.cpp)
target_compile_definitions(test_reduce PRIVATE CTRLAVATAR_REDUCE_PROBE="$<TARGET_FILE:reduce_probe>")
add_dependencies(test_reduce reduce_probe)

# The CLI end to end: --help on every subcommand, devices, smoke.
ctrlavatar_add_test(test_cli cli_test.cpp)
target_compile_definitions(test_cli PRIVATE CTRLAVATAR_CLI="$<TARGET_FILE:ctrlavatar>")
add_dependencies(test_cli ctrlavatar)
