# Benchmarks: executables that print a table and write JSON (--json FILE). Host references are
# built -O3 -march=native -ffp-contract=fast so that they are fair peers of the device kernels.
# Each bench also has a CTest entry running it with --quick: that checks every row's output
# against its host computation, not its speed.
add_library(ctrlavatar_bench_harness STATIC harness.cpp)
target_link_libraries(ctrlavatar_bench_harness PUBLIC ctrlavatar_lib PRIVATE ctrlavatar_warnings)

# The benches' target CPU: native here; tools/device-check.sh builds them for x86-64-v3 (AVX2 + FMA),
# so a pack built on this machine runs on another machine's CPU.
set(CTRLAVATAR_BENCH_MARCH native CACHE STRING "-march= for the benches (native, or e.g. x86-64-v3 for a portable build)")

function(ctrlavatar_add_bench name source)
  add_executable(bench_${name} ${source})
  target_link_libraries(bench_${name} PRIVATE ctrlavatar_bench_harness ctrlavatar_warnings Threads::Threads)
  # -Wno-(maybe-)uninitialized: GCC 12 warns inside its own AVX-512 headers when Eigen uses them.
  target_compile_options(bench_${name} PRIVATE -O3 -march=${CTRLAVATAR_BENCH_MARCH} -ffp-contract=fast -Wno-maybe-uninitialized
                                               -Wno-uninitialized)
  target_compile_definitions(bench_${name} PRIVATE CTRLAVATAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(CTRLAVATAR_BUILD_TESTS)
    add_test(NAME bench_${name}_check COMMAND bench_${name} --quick)
    set_tests_properties(bench_${name}_check PROPERTIES TIMEOUT 600)
  endif()
endfunction()

ctrlavatar_add_bench(roofline roofline.cpp)
ctrlavatar_add_bench(deformer deformer.cpp)
ctrlavatar_add_bench(labels labels.cpp)
# nn/: the reference MLPs on the tiled and CLBlast paths beside an Eigen MLP, PyTorch (its JSON
# from bench/peers/torch_mlp.py, when present) and the FMA peak of the same run.
ctrlavatar_add_bench(nn nn.cpp)
# geometry/mesh extraction: hierarchical vs dense points on a stick figure, device marching, the
# reference occupancy network's forward, and a network fitted to the built-in body (its CD, its
# margin measured against dense, points and stage times at 256³/512³ beside the FMA peak).
ctrlavatar_add_bench(extract extract.cpp)
# It holds Eigen matrices the library allocated: built for the library's target (not -march=native), so
# Eigen's alignment and inline code match on both sides.
target_compile_options(bench_extract PRIVATE -march=x86-64)
# render/: SSIM and the VGG16 perceptual loss, forward and backward, beside the FMA peak.
ctrlavatar_add_bench(losses losses.cpp)
# render/: the rasterizer forward and backward beside a host rasterizer on the same cores.
ctrlavatar_add_bench(render render.cpp)
# geometry/avatar: a new pose of a 50k-vertex avatar (IDN⁻¹ fixed point, weights, LBS) with the
# reference-size networks, beside an Eigen host implementation and the FMA peak. No Eigen object
# crosses into the library (bones and points are plain floats), so -march=native is safe here.
ctrlavatar_add_bench(posing posing.cpp)
# geometry/avatar: one training step of the cpu and paper presets split by stage and by network
# (device time by phase, host/ocl/kernel_profile.hpp), the networks' GFLOP/s beside the FMA peak.
ctrlavatar_add_bench(train_step train_step.cpp)
target_compile_options(bench_train_step PRIVATE -march=x86-64)
