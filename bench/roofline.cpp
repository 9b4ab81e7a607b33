// The roofline every later benchmark divides by: FMA throughput with scalar float and with
// float4/8/16 kernels, and memory bandwidth (copy, triad), each beside a host reference of the
// same computation on all host threads (-O3 -march=native, vector extensions).
#include <cmath>
#include <cstring>
#include <iostream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "bench/harness.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"

using namespace ctrlavatar;

namespace {

constexpr float kA = 0.9999f, kB = 0.0001f;  // the FMA chain x <- a·x + b stays bounded

// The value fma_peak writes for work-item gid, computed on the host in the same order.
float fma_peak_expected(size_t gid, int iters, int vec) {
  const float x0 = static_cast<float>(gid) * 1e-7f;
  float x[8] = {x0, x0 + 0.1f, x0 + 0.2f, x0 + 0.3f, x0 + 0.4f, x0 + 0.5f, x0 + 0.6f, x0 + 0.7f};
  for (int i = 0; i < iters; ++i)
    for (float& v : x) v = std::fma(v, kA, kB);
  const float s = ((x[0] + x[1]) + (x[2] + x[3])) + ((x[4] + x[5]) + (x[6] + x[7]));
  if (vec == 1) return s;
  float acc = 0;
  for (int l = 0; l < vec; ++l) acc += s;
  return acc;
}

using f32x16 = float __attribute__((vector_size(64)));
constexpr int kHostChains = 16;

// Host FMA peak: per thread 16 chains of 16-lane FMAs (compiled to AVX-512 or 2×AVX2 FMAs); more
// chains than the FMA latency × ports needs, so the loop is throughput-bound.
double host_fma(int threads, long iters) {
  std::vector<std::thread> pool;
  std::vector<float> sink(threads);
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([t, iters, &sink] {
      f32x16 x[kHostChains];
      for (int k = 0; k < kHostChains; ++k)
        for (int l = 0; l < 16; ++l) x[k][l] = 0.1f * k + 1e-3f * l + t;
      const f32x16 a = f32x16{} + kA, b = f32x16{} + kB;
      for (long i = 0; i < iters; ++i)
        for (int k = 0; k < kHostChains; ++k) x[k] = x[k] * a + b;  // contracted to FMA (-ffp-contract=fast)
      float s = 0;
      for (int k = 0; k < kHostChains; ++k)
        for (int l = 0; l < 16; ++l) s += x[k][l];
      sink[t] = s;
    });
  }
  for (auto& th : pool) th.join();
  return sink[0];
}

template <class F>
void host_parallel(int threads, size_t n, F f) {
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back([=] { f(n * t / threads, n * (t + 1) / threads); });
  for (auto& th : pool) th.join();
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt =
      bench::parse_options(argc, argv,
                           "bench_roofline: FMA throughput (float, float4/8/16) and memory bandwidth "
                           "(copy, triad) of an OpenCL device, beside host references");
  try {
    auto ctx = ocl::Context::create(opt.device);
    auto& q = ctx->queue();
    const int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    bench::Report report("bench_roofline", ctx->device());

    // ---- host FMA peak (the reference for every FMA row) ----
    const long host_iters = opt.quick ? 200000 : 20000000;
    const double host_fma_ms =
        bench::median_host_ms([&] { host_fma(threads, host_iters); }, opt.warmup, opt.repeats);
    bench::Row host_row;
    host_row.kernel = "host fma 16-lane";
    host_row.where = "host";
    host_row.size = std::to_string(threads) + " threads x " + std::to_string(host_iters) + " iters";
    host_row.flops = 2.0 * kHostChains * 16 * host_iters * threads;
    host_row.ms = host_fma_ms;
    host_row.reference = "itself";
    host_row.reference_rate = host_row.gflops();
    host_row.checked = true;  // nothing to check beyond the arithmetic the compiler emitted
    const double host_peak = report.add(host_row).gflops();

    // ---- device FMA rows ----
    const size_t items =
        1024 * std::max<size_t>(ctx->device().compute_units, 1) * (ctx->device().is_gpu() ? 64 : 2);
    for (int vec : {1, 4, 8, 16}) {
      const int iters = (opt.quick ? 64 : 4096) * 16 / vec;
      const auto& prog = ctx->program("bench_roofline.cl", "-DVEC=" + std::to_string(vec));
      ocl::Kernel k(prog, "fma_peak");
      ocl::Buffer<float> out(*ctx, items, "fma_peak out");
      out.poison(q);
      k.set_args(out, kA, kB, iters);
      bench::Row row;
      row.kernel = vec == 1 ? "fma float" : "fma float" + std::to_string(vec);
      row.size = std::to_string(items) + " work-items x " + std::to_string(iters) + " iters";
      row.flops = 2.0 * 8 * vec * static_cast<double>(iters) * items;
      row.ms = bench::median_device_ms([&] { return k.launch1d(q, items, 64); }, opt.warmup, opt.repeats);
      const auto got = out.download(q);
      for (size_t gid : {size_t(0), items / 2, items - 1}) {
        const float want = fma_peak_expected(gid, iters, vec);
        if (!(std::fabs(got[gid] - want) <= 1e-5f * std::fabs(want)))
          throw std::runtime_error(row.kernel + ": work-item " + std::to_string(gid) + " wrote " +
                                   std::to_string(got[gid]) + ", expected " + std::to_string(want));
      }
      row.checked = true;
      row.reference = "host fma 16-lane";
      row.reference_rate = host_peak;
      report.add(row);
    }

    // ---- memory bandwidth ----
    const size_t n = opt.quick ? (size_t(1) << 20) : (size_t(1) << 25);  // floats per array (128 MiB full)
    const cl_uint n16 = static_cast<cl_uint>(n / 16);
    std::vector<float> hb(n), hc(n), ha(n);
    for (size_t i = 0; i < n; ++i) {
      hb[i] = 1.0f + (i % 1000) * 1e-3f;
      hc[i] = 2.0f - (i % 777) * 1e-3f;
    }
    ocl::Buffer<float> a(*ctx, n, "a"), b(*ctx, hb, "b"), c(*ctx, hc, "c");
    const float s = 0.5f;
    const std::string size = std::to_string(n) + " floats/array";

    // host references first, so device rows can divide by them
    const double host_copy_ms = bench::median_host_ms(
        [&] {
          host_parallel(threads, n,
                        [&](size_t lo, size_t hi) { std::memcpy(&ha[lo], &hb[lo], (hi - lo) * 4); });
        },
        opt.warmup, opt.repeats);
    const double host_triad_ms = bench::median_host_ms(
        [&] {
          host_parallel(threads, n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) ha[i] = hb[i] + s * hc[i];
          });
        },
        opt.warmup, opt.repeats);
    bench::Row hcopy{"host copy (memcpy)", size, "host", 0, 8.0 * n, host_copy_ms, "itself", 0, true};
    hcopy.reference_rate = hcopy.gbps();
    bench::Row htriad{"host triad", size, "host", 2.0 * n, 12.0 * n, host_triad_ms, "itself", 0, true};
    htriad.reference_rate = htriad.gflops();
    const double host_copy_gbps = report.add(hcopy).gbps();
    const double host_triad_gbps = htriad.gbps();
    report.add(htriad);

    const auto& prog = ctx->program("bench_roofline.cl");
    ocl::Kernel copy(prog, "stream_copy");
    copy.set_args(b, a, n16);
    a.poison(q);
    bench::Row rcopy{"stream copy float16", size,           "device", 0, 8.0 * n, 0,
                     "host copy (memcpy)",  host_copy_gbps, false};
    rcopy.ms = bench::median_device_ms([&] { return copy.launch1d(q, n16, 64); }, opt.warmup, opt.repeats);
    if (a.download(q) != hb) throw std::runtime_error("stream copy: output differs from input");
    rcopy.checked = true;
    report.add(rcopy);

    ocl::Kernel triad(prog, "stream_triad");
    triad.set_args(a, b, c, s, n16);
    a.poison(q);
    // Triad moves 12 bytes for 2 FLOPs: report it by bandwidth, against the host triad's GB/s.
    bench::Row rtriad{"stream triad float16", size, "device", 0, 12.0 * n, 0, "host triad (GB/s)",
                      host_triad_gbps,        false};
    rtriad.ms = bench::median_device_ms([&] { return triad.launch1d(q, n16, 64); }, opt.warmup, opt.repeats);
    const auto ga = a.download(q);
    for (size_t i = 0; i < n; ++i)
      if (ga[i] != std::fma(s, hc[i], hb[i]))
        throw std::runtime_error("stream triad: element " + std::to_string(i) + " is wrong");
    rtriad.checked = true;
    report.add(rtriad);

    report.print(std::cout);
    if (const auto* f16 = report.find("fma float16"); f16)
      std::cout << "roofline: peak " << f16->gflops() << " GFLOP/s, bandwidth " << rtriad.gbps()
                << " GB/s (triad), ridge " << f16->gflops() / rtriad.gbps() << " FLOP/byte\n";
    if (!opt.json.empty()) report.write_json(opt.json);
  } catch (const std::exception& e) {
    std::cerr << "bench_roofline: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
