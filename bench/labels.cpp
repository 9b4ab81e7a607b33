// Inside/outside labels: generalised winding numbers by the exact sum and by the Barnes-Hut tree
// on the device, beside the exact sum on the host threads, on a torus of many triangles.
#include <cmath>
#include <iostream>
#include <random>
#include <thread>

#include "bench/harness.hpp"
#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/winding_number.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

float host_triangle_winding(const float* q, const float* v0, const float* v1, const float* v2) {
  float a[3], b[3], c[3];
  for (int k = 0; k < 3; ++k) a[k] = v0[k] - q[k], b[k] = v1[k] - q[k], c[k] = v2[k] - q[k];
  auto dot = [](const float* x, const float* y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
  const float la = std::sqrt(dot(a, a)), lb = std::sqrt(dot(b, b)), lc = std::sqrt(dot(c, c));
  const float bc[3] = {b[1] * c[2] - b[2] * c[1], b[2] * c[0] - b[0] * c[2], b[0] * c[1] - b[1] * c[0]};
  const float den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
  return 2.0f * std::atan2(dot(a, bc), den) / float(4 * M_PI);
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt = bench::parse_options(
      argc, argv, "bench_labels: winding numbers, exact and Barnes-Hut, device and host");
  try {
    auto ctx = ocl::Context::create(opt.device);
    bench::Report report("bench_labels", ctx->device());
    const auto mesh = opt.quick ? torus(0.8, 0.3, 64, 32) : torus(0.8, 0.3, 400, 128);
    const size_t F = mesh.triangle_count();
    const size_t nq = opt.quick ? 1024 : 8192;
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(-1.2f, 1.2f);
    std::vector<float> q(3 * nq);
    for (auto& v : q) v = u(rng);
    WindingNumbers wn(*ctx, mesh);
    const std::string size = std::to_string(nq) + " queries x " + std::to_string(F) + " triangles";
    const double flops_exact = double(nq) * double(F) * 40.0;  // ~40 FLOPs per triangle (atan2 counted as 10)

    std::vector<float> exact, tree;
    const double exact_ms =
        bench::median_host_ms([&] { exact = wn.evaluate_exact(q); }, opt.warmup, std::min(opt.repeats, 3));
    const double tree_ms = bench::median_host_ms([&] { tree = wn.evaluate(q); }, opt.warmup, opt.repeats);
    std::vector<float> host(nq);
    const double host_ms = bench::median_host_ms(
        [&] {
          const size_t threads = std::max(1u, std::thread::hardware_concurrency());
          std::vector<std::thread> pool;
          for (size_t t = 0; t < threads; ++t)
            pool.emplace_back([&, t] {
              for (size_t i = nq * t / threads; i < nq * (t + 1) / threads; ++i) {
                float s = 0;
                for (size_t f = 0; f < F; ++f)
                  s += host_triangle_winding(&q[3 * i], &mesh.positions[3 * mesh.triangles[3 * f]],
                                             &mesh.positions[3 * mesh.triangles[3 * f + 1]],
                                             &mesh.positions[3 * mesh.triangles[3 * f + 2]]);
                host[i] = s;
              }
            });
          for (auto& th : pool) th.join();
        },
        std::min(opt.warmup, 1), 1);
    double worst = 0, worst_host = 0;
    size_t disagree = 0;
    for (size_t i = 0; i < nq; ++i) {
      worst = std::max(worst, double(std::fabs(tree[i] - exact[i])));
      worst_host = std::max(worst_host, double(std::fabs(host[i] - exact[i])));
      disagree += (tree[i] > 0.5f) != (exact[i] > 0.5f);
    }
    if (worst_host > 1e-3 || worst > 0.05)
      throw std::runtime_error("winding numbers disagree: tree " + std::to_string(worst) + ", host " +
                               std::to_string(worst_host));
    bench::Row hrow{"host exact (C++ threads)", size, "host", flops_exact, 0, host_ms, "itself", 0, true};
    hrow.reference_rate = hrow.gflops();
    bench::Row erow{"winding exact", size,        "device",      flops_exact, 0,
                    exact_ms,        hrow.kernel, hrow.gflops(), true};
    // The tree row is reported in "equivalent" GFLOP/s: the exact sum's FLOPs over the tree's time.
    bench::Row trow{"winding tree (beta 4)", size, "device", flops_exact, 0, tree_ms, hrow.kernel,
                    hrow.gflops(),           true};
    report.add(hrow);
    report.add(erow);
    report.add(trow);
    report.print(std::cout);
    std::cout << "tree: " << exact_ms / tree_ms << "x faster than the exact sum, worst |dw| " << worst << ", "
              << disagree << " of " << nq << " labels differ; queries/s " << double(nq) / (tree_ms * 1e-3)
              << "\n";
    if (!opt.json.empty()) report.write_json(opt.json);
  } catch (const std::exception& e) {
    std::cerr << "bench_labels: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
