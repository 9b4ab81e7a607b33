# host/ocl: device choice, buffers, kernels, the embedded sources, the program cache, reductions.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_ocl)
ctrlavatar_add_test(test_device_selection device_selection_test.cpp)
ctrlavatar_add_test(test_buffer buffer_test.cpp)
ctrlavatar_add_test(test_kernel kernel_test.cpp)
ctrlavatar_add_test(test_embedded_kernels embedded_kernels_test.cpp)
ctrlavatar_add_test(test_program_cache program_cache_test.cpp)

# The reduction test re-runs this probe under POCL_MAX_PTHREAD_COUNT=1 and =2 (PoCL reads the
# variable at start-up, so each setting needs its own process).
add_executable(reduce_probe reduce_probe.cpp)
target_link_libraries(reduce_probe PRIVATE ctrlavatar_ocl ctrlavatar_warnings)
ctrlavatar_add_test(test_reduce reduce_test.cpp)
target_compile_definitions(test_reduce PRIVATE CTRLAVATAR_REDUCE_PROBE="$<TARGET_FILE:reduce_probe>")
add_dependencies(test_reduce reduce_probe)
