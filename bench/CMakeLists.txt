# Benchmarks: executables that print a table and write JSON (--json FILE). Host references are
# built -O3 -march=native so that they are fair peers of the device kernels.
add_library(ctrlavatar_bench_harness STATIC harness.cpp)
target_link_libraries(ctrlavatar_bench_harness PUBLIC ctrlavatar_lib PRIVATE ctrlavatar_warnings)

add_executable(bench_roofline roofline.cpp)
target_link_libraries(bench_roofline PRIVATE ctrlavatar_bench_harness ctrlavatar_warnings Threads::Threads)
target_compile_options(bench_roofline PRIVATE -O3 -march=native -ffp-contract=fast)

if(CTRLAVATAR_BUILD_TESTS)
  # A quick run checks that every row computes the right values (not its speed).
  add_test(NAME bench_roofline_check COMMAND bench_roofline --quick)
  set_tests_properties(bench_roofline_check PROPERTIES TIMEOUT 600)
endif()

add_executable(bench_deformer deformer.cpp)
target_link_libraries(bench_deformer PRIVATE ctrlavatar_bench_harness ctrlavatar_warnings Threads::Threads)
# -Wno-maybe-uninitialized: GCC 12 warns inside its own AVX-512 headers when Eigen uses them.
target_compile_options(bench_deformer PRIVATE -O3 -march=native -ffp-contract=fast -Wno-maybe-uninitialized)
target_compile_definitions(bench_deformer PRIVATE CTRLAVATAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(CTRLAVATAR_BUILD_TESTS)
  add_test(NAME bench_deformer_check COMMAND bench_deformer --quick)
  set_tests_properties(bench_deformer_check PROPERTIES TIMEOUT 600)
endif()

add_executable(bench_labels labels.cpp)
target_link_libraries(bench_labels PRIVATE ctrlavatar_bench_harness ctrlavatar_warnings Threads::Threads)
target_compile_options(bench_labels PRIVATE -O3 -march=native -ffp-contract=fast)
if(CTRLAVATAR_BUILD_TESTS)
  add_test(NAME bench_labels_check COMMAND bench_labels --quick)
  set_tests_properties(bench_labels_check PROPERTIES TIMEOUT 600)
endif()

# nn/: the reference MLPs on the tiled and CLBlast paths beside an Eigen MLP, PyTorch (its JSON
# from bench/peers/torch_mlp.py, when present) and the FMA peak of the same run.
add_executable(bench_nn nn.cpp)
target_link_libraries(bench_nn PRIVATE ctrlavatar_bench_harness ctrlavatar_warnings Threads::Threads)
# -Wno-uninitialized: GCC 12 flags _mm512_undefined_epi32 in its own headers (Eigen's vector exp/sin).
target_compile_options(bench_nn PRIVATE -O3 -march=native -ffp-contract=fast -Wno-maybe-uninitialized -Wno-uninitialized)
target_compile_definitions(bench_nn PRIVATE CTRLAVATAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(CTRLAVATAR_BUILD_TESTS)
  add_test(NAME bench_nn_check COMMAND bench_nn --quick)
  set_tests_properties(bench_nn_check PROPERTIES TIMEOUT 600)
endif()
