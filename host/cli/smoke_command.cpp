// `ctrlavatar smoke`: builds a kernel program on the chosen device (through the program cache)
// and checks a deterministic reduction against a float64 host reference.
#include <chrono>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <random>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/cli/commands.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/program_cache.hpp"
#include "host/ocl/reduce.hpp"

namespace ctrlavatar::cli {

namespace {

int run_smoke(const GlobalOptions& g, size_t n) {
  auto ctx = g.context();
  std::cout << "device: [" << ctx->device().index << "] " << ctx->device().name << " ("
            << ctx->device().platform_name << ")\n";
  const auto& cache = ctx->cache();
  std::cout << "program cache: " << (cache.enabled() ? cache.directory().string() : "off") << '\n';

  const ocl::Program& prog = ctx->program("ocl_reduce.cl");
  std::cout << "built ocl_reduce.cl in " << std::fixed << std::setprecision(1) << prog.build_ms() << " ms ("
            << (prog.origin() == ocl::ProgramOrigin::DiskCache ? "from the cache" : "compiled") << ")\n";

  std::mt19937 rng(1234);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  std::vector<float> x(n);
  for (auto& v : x) v = dist(rng);
  double ref_sum = 0, ref_abs = 0;
  float ref_max = -INFINITY;
  for (float v : x) {
    ref_sum += v;
    ref_abs += std::fabs(v);
    ref_max = std::max(ref_max, v);
  }
  ocl::Buffer<float> buf(*ctx, x, "smoke input");
  ocl::Reducer reducer(*ctx);
  const auto t0 = std::chrono::steady_clock::now();
  const float sum = reducer.reduce(buf, ocl::ReduceOp::Sum);
  const float mx = reducer.reduce(buf, ocl::ReduceOp::Max);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const double rel = std::fabs(sum - ref_sum) / ref_abs;
  const bool ok = rel <= 1e-6 && mx == ref_max;
  std::cout << std::setprecision(9) << "sum of " << n << " floats: " << sum << " (float64 host: " << ref_sum
            << ", error " << std::scientific << std::setprecision(2) << rel << " of sum|x|)\n"
            << std::fixed << std::setprecision(9) << "max: " << mx << " (host: " << ref_max << ")\n"
            << std::setprecision(1) << "two reductions took " << ms << " ms\n"
            << (ok ? "smoke check passed" : "SMOKE CHECK FAILED") << '\n';
  return ok ? 0 : 1;
}

}  // namespace

Run add_smoke(CLI::App& cmd) {
  auto count = std::make_shared<size_t>(size_t(1) << 22);
  cmd.add_option("-n,--count", *count, "number of random floats to reduce")->check(CLI::PositiveNumber);
  return [count](const GlobalOptions& g) { return run_smoke(g, *count); };
}

}  // namespace ctrlavatar::cli
