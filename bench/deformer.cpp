// Deformer benchmarks: LBS (vertices/s), skinning-grid precompute (nodes/s), Broyden root finding
// on the grid (solves/s, iterations per solve, fraction converged), each beside a host reference
// of the same computation in the same run (Eigen / plain C++ on all host threads, -O3 -march=native)
// and the roofline ratio (counted bytes / triad bandwidth for the memory-bound rows).
#include <Eigen/Dense>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <random>
#include <thread>

#include "bench/harness.hpp"
#include "geometry/deform/broyden_deformer.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/deform/mlp_deformer.hpp"
#include "geometry/fields/skinning_field.hpp"
#include "geometry/deform/skinning_grid.hpp"
#include "host/ocl/kernel.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

template <class F>
void parallel_for(size_t n, F f) {
  const size_t threads = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (size_t t = 0; t < threads; ++t) pool.emplace_back([=] { f(n * t / threads, n * (t + 1) / threads); });
  for (auto& th : pool) th.join();
}

// A chain of J bones along x, each bent `angle` about z at its root; weights fall off smoothly
// between neighbouring bones (a bent cylinder, like a limb or a finger).
struct ChainRig {
  size_t J;
  double length = 1.6;
  std::vector<float> T;  // J x 12
  explicit ChainRig(size_t joints, double angle) : J(joints), T(12 * joints) {
    Eigen::Matrix4d world = Eigen::Matrix4d::Identity();
    for (size_t j = 0; j < J; ++j) {
      const double x0 = -0.8 + length * double(j) / double(J);
      Eigen::Matrix4d to = Eigen::Matrix4d::Identity(), from = Eigen::Matrix4d::Identity(),
                      rot = Eigen::Matrix4d::Identity();
      to(0, 3) = x0;
      from(0, 3) = -x0;
      rot.block<3, 3>(0, 0) =
          Eigen::AngleAxisd(j == 0 ? 0.0 : angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      world = world * to * rot * from;  // bending at x0 in the bent frame of the parent
      to_affine12(world, &T[12 * j]);
    }
  }
  std::vector<float> weights_at(const Eigen::Vector3f& p) const {
    std::vector<float> w(J);
    float s = 0;
    for (size_t j = 0; j < J; ++j) {
      const double c = -0.8 + length * (double(j) + 0.5) / double(J);
      const double d = (p.x() - c) / (length / double(J));
      s += w[j] = float(std::exp(-2.0 * d * d));
    }
    for (auto& v : w) v /= s;
    return w;
  }
};

}  // namespace

int main(int argc, char** argv) {
  const auto opt =
      bench::parse_options(argc, argv,
                           "bench_deformer: LBS, skinning-grid precompute and Broyden root finding on an "
                           "OpenCL device, beside host references");
  try {
    auto ctx = ocl::Context::create(opt.device);
    auto& q = ctx->queue();
    bench::Report report("bench_deformer", ctx->device());
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(-1, 1);

    // ---- triad bandwidth: the roofline's memory ceiling, measured here so ratios are same-run ----
    const size_t nt = opt.quick ? (1 << 20) : (1 << 24);
    ocl::Buffer<float> ta(*ctx, nt, "a"), tb(*ctx, std::vector<float>(nt, 1.0f), "b"),
        tc(*ctx, std::vector<float>(nt, 2.0f), "c");
    ocl::Kernel triad(ctx->program("bench_roofline.cl"), "stream_triad");
    triad.set_args(ta, tb, tc, 0.5f, cl_uint(nt / 16));
    bench::Row trow{
        "stream triad float16", std::to_string(nt) + " floats", "device", 0, 12.0 * nt, 0, "itself", 0, true};
    trow.ms =
        bench::median_device_ms([&] { return triad.launch1d(q, nt / 16, 64); }, opt.warmup, opt.repeats);
    trow.reference_rate = trow.gbps();
    const double triad_gbps = report.add(trow).gbps();

    // ---- LBS, 55 joints, dense weights ----
    const size_t n = opt.quick ? (1 << 12) : (1 << 18), J = 55;
    std::vector<float> x(3 * n), w(n * J), T(12 * J);
    for (auto& v : x) v = u(rng);
    for (size_t i = 0; i < n; ++i) {
      float s = 0;
      for (size_t j = 0; j < J; ++j)
        s += w[i * J + j] = (rng() % 8 == 0) ? 0.5f + 0.5f * u(rng) + 0.5f : 0.0f;
      if (s == 0) w[i * J] = s = 1;
      for (size_t j = 0; j < J; ++j) w[i * J + j] /= s;
    }
    for (auto& v : T) v = u(rng);
    ocl::Buffer<float> dx(*ctx, x, "x"), dw(*ctx, w, "w"), dT(*ctx, T, "T"), dy(*ctx, 3 * n, "y");
    LinearBlendSkinning lbs(*ctx);
    const double lbs_flops = double(n) * (24.0 * J + 24.0), lbs_bytes = double(n) * (3 + J + 3) * 4.0;
    bench::Row lrow{
        "lbs forward (J=55)", std::to_string(n) + " points", "device", lbs_flops, lbs_bytes, 0, "", 0, false};
    lrow.ms =
        bench::median_device_ms([&] { return lbs.forward(dx, dw, dT, n, J, dy); }, opt.warmup, opt.repeats);
    // host: Eigen, blended transforms as a GEMM then one affine apply per point
    using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Eigen::Map<const RowMat> W(w.data(), Eigen::Index(n), Eigen::Index(J)), TT(T.data(), Eigen::Index(J), 12);
    RowMat A(n, 12);
    std::vector<float> hy(3 * n);
    const double host_lbs_ms = bench::median_host_ms(
        [&] {
          parallel_for(n, [&](size_t lo, size_t hi) {
            A.middleRows(Eigen::Index(lo), Eigen::Index(hi - lo)).noalias() =
                W.middleRows(Eigen::Index(lo), Eigen::Index(hi - lo)) * TT;
            for (size_t i = lo; i < hi; ++i)
              for (int r = 0; r < 3; ++r)
                hy[3 * i + r] = A(Eigen::Index(i), 4 * r) * x[3 * i] +
                                A(Eigen::Index(i), 4 * r + 1) * x[3 * i + 1] +
                                A(Eigen::Index(i), 4 * r + 2) * x[3 * i + 2] + A(Eigen::Index(i), 4 * r + 3);
          });
        },
        opt.warmup, opt.repeats);
    const auto got = dy.download(q);
    double max_err = 0;
    for (size_t i = 0; i < 3 * n; ++i) max_err = std::max(max_err, double(std::fabs(got[i] - hy[i])));
    if (max_err > 1e-3)
      throw std::runtime_error("lbs forward differs from the host by " + std::to_string(max_err));
    lrow.checked = true;
    bench::Row hl{"host lbs (Eigen GEMM)",
                  std::to_string(n) + " points",
                  "host",
                  lbs_flops,
                  lbs_bytes,
                  host_lbs_ms,
                  "itself",
                  0,
                  true};
    hl.reference_rate = hl.gflops();
    lrow.reference = "host lbs (Eigen GEMM)";
    lrow.reference_rate = hl.gflops();
    report.add(lrow);
    report.add(hl);
    std::cout << "lbs: " << double(n) / (lrow.ms * 1e-3) * 1e-6 << " M vertices/s on the device, "
              << double(n) / (host_lbs_ms * 1e-3) * 1e-6 << " M on the host; "
              << lbs_bytes / (lrow.ms * 1e6) / triad_gbps << " of triad bandwidth\n";

    // ---- grid precompute: 64 x 64 x 16 nodes x 55 joints ----
    GridSpec spec;
    spec.lo = Eigen::Vector3f(-1.0f, -1.0f, -0.3f);
    spec.hi = Eigen::Vector3f(1.0f, 1.0f, 0.3f);
    const size_t V = spec.nodes();
    SkinningGrid grid(*ctx, spec, J);
    std::vector<float> gw(V * J);
    for (size_t v = 0; v < V; ++v) {
      float s = 0;
      for (size_t j = 0; j < J; ++j) s += gw[v * J + j] = (j % 7 == v % 7) ? 1.0f + u(rng) * 0.5f : 0.0f;
      for (size_t j = 0; j < J; ++j) gw[v * J + j] /= s;
    }
    grid.set_weights(gw);
    const double blend_flops = double(V) * J * 24.0, blend_bytes = double(V) * (J + 12) * 4.0;
    bench::Row brow{"grid blend (J=55)",
                    std::to_string(V) + " nodes",
                    "device",
                    blend_flops,
                    blend_bytes,
                    0,
                    "",
                    0,
                    false};
    brow.ms = bench::median_device_ms([&] { return grid.blend(dT); }, opt.warmup, opt.repeats);
    Eigen::Map<const RowMat> GW(gw.data(), Eigen::Index(V), Eigen::Index(J));
    RowMat GA(V, 12);
    const double host_blend_ms = bench::median_host_ms(
        [&] {
          parallel_for(V, [&](size_t lo, size_t hi) {
            GA.middleRows(Eigen::Index(lo), Eigen::Index(hi - lo)).noalias() =
                GW.middleRows(Eigen::Index(lo), Eigen::Index(hi - lo)) * TT;
          });
        },
        opt.warmup, opt.repeats);
    const auto ga = grid.transforms().download(q);
    for (size_t e = 0; e < ga.size(); e += 97)
      if (std::fabs(ga[e] - GA.data()[e]) > 1e-4f)
        throw std::runtime_error("grid blend differs from the host");
    brow.checked = true;
    bench::Row hb{"host grid blend (Eigen GEMM)",
                  std::to_string(V) + " nodes",
                  "host",
                  blend_flops,
                  blend_bytes,
                  host_blend_ms,
                  "itself",
                  0,
                  true};
    hb.reference_rate = hb.gflops();
    brow.reference = hb.kernel;
    brow.reference_rate = hb.gflops();
    report.add(brow);
    report.add(hb);

    // ---- Broyden on the grid: a 6-bone chain bent 40° per joint ----
    const ChainRig rig(6, 40 * M_PI / 180);
    GridSpec cs;
    cs.lo = Eigen::Vector3f(-1.0f, -0.4f, -0.4f);
    cs.hi = Eigen::Vector3f(1.0f, 0.4f, 0.4f);
    SkinningGrid chain(*ctx, cs, rig.J);
    std::vector<float> cw(cs.nodes() * rig.J);
    for (size_t v = 0; v < cs.nodes(); ++v) {
      const auto wv = rig.weights_at(cs.node_position(v));
      std::copy(wv.begin(), wv.end(), cw.begin() + std::ptrdiff_t(v * rig.J));
    }
    chain.set_weights(cw);
    ocl::Buffer<float> cT(*ctx, rig.T, "chain bones"), inv(*ctx, invert_affine12(rig.T), "inverse bones");
    chain.blend(cT);
    const size_t m = opt.quick ? 2048 : (1 << 16), inits = 3;
    std::vector<float> xc(3 * m);
    for (size_t i = 0; i < m; ++i) {
      xc[3 * i] = 0.75f * u(rng);
      xc[3 * i + 1] = 0.15f * u(rng);
      xc[3 * i + 2] = 0.15f * u(rng);
    }
    ocl::Buffer<float> dxc(*ctx, xc, "x_c"), dxd(*ctx, 3 * m, "x_d");
    chain.forward(dxc, m, dxd);
    std::vector<int> init(m * inits);
    for (size_t i = 0; i < m; ++i) {
      const int b = std::clamp(int((xc[3 * i] + 0.8) / rig.length * double(rig.J)), 0, int(rig.J) - 1);
      init[i * inits] = b;
      init[i * inits + 1] = std::max(b - 1, 0);
      init[i * inits + 2] = std::min(b + 1, int(rig.J) - 1);
    }
    ocl::Buffer<int> dinit(*ctx, init, "init bones");
    BroydenOptions bo;  // Fast-SNARF's: 10 iterations, 1e-4, 0.5
    BroydenDeformer deformer(*ctx, bo);
    DeformerRoots roots;
    const auto xdh = dxd.download(q);
    bench::Row rrow{
        "broyden grid (10 it)", std::to_string(m) + " points x 3 bones", "device", 0, 0, 0, "", 0, false};
    rrow.ms = bench::median_host_ms(
        [&] {
          deformer.solve(chain, dxd, m, dinit, inits, inv, roots);
          q.finish();
        },
        opt.warmup, opt.repeats);
    const auto its = roots.iterations.download(q);
    const auto val = roots.valid.download(q);
    double it_sum = 0;
    size_t conv = 0;  // points with at least one valid root
    for (size_t k = 0; k < m * inits; ++k) it_sum += its[k];
    for (size_t i = 0; i < m; ++i) {
      bool any = false;
      for (size_t a = 0; a < inits; ++a) any |= val[i * inits + a] != 0;
      conv += any;
    }
    // bytes: per evaluation 8 corners x 12 floats (cached after the first touch; counted anyway)
    const double evals = it_sum + double(m * inits);
    rrow.bytes = evals * 8 * 12 * 4.0;
    rrow.checked = true;
    rrow.reference = "host broyden (same algorithm)";
    // host reference: the same algorithm, float, on all threads
    const auto Ah = chain.transforms().download(q);
    const auto invh = invert_affine12(rig.T);
    auto lookup = [&](const Eigen::Vector3f& p, Eigen::Matrix3f& Jm) {
      const int nn[3] = {cs.nx, cs.ny, cs.nz};
      float uu[3], f[3];
      int i0[3];
      for (int k = 0; k < 3; ++k) {
        uu[k] =
            std::clamp((p[k] - cs.lo[k]) / (cs.hi[k] - cs.lo[k]) * float(nn[k] - 1), 0.0f, float(nn[k] - 1));
        i0[k] = std::min(int(uu[k]), nn[k] - 2);
        f[k] = uu[k] - float(i0[k]);
      }
      float a[12] = {0};
      for (int c = 0; c < 8; ++c) {
        const int cx = c & 1, cy = (c >> 1) & 1, cz = (c >> 2) & 1;
        const float t = (cx ? f[0] : 1 - f[0]) * (cy ? f[1] : 1 - f[1]) * (cz ? f[2] : 1 - f[2]);
        const size_t v =
            (size_t(i0[2] + cz) * size_t(nn[1]) + size_t(i0[1] + cy)) * size_t(nn[0]) + size_t(i0[0] + cx);
        for (int e = 0; e < 12; ++e) a[e] += t * Ah[12 * v + e];
      }
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) Jm(r, c) = a[4 * r + c];  // the blended rotation (the host skips dA/dx)
      return Eigen::Vector3f(a[0] * p.x() + a[1] * p.y() + a[2] * p.z() + a[3],
                             a[4] * p.x() + a[5] * p.y() + a[6] * p.z() + a[7],
                             a[8] * p.x() + a[9] * p.y() + a[10] * p.z() + a[11]);
    };
    std::vector<int> host_conv(m * inits);
    const double host_broyden_ms = bench::median_host_ms(
        [&] {
          parallel_for(m * inits, [&](size_t lo, size_t hi) {
            for (size_t k = lo; k < hi; ++k) {
              const size_t i = k / inits;
              const Eigen::Vector3f target(xdh[3 * i], xdh[3 * i + 1], xdh[3 * i + 2]);
              const float* ib = &invh[12 * size_t(init[k])];
              Eigen::Vector3f p(ib[0] * target.x() + ib[1] * target.y() + ib[2] * target.z() + ib[3],
                                ib[4] * target.x() + ib[5] * target.y() + ib[6] * target.z() + ib[7],
                                ib[8] * target.x() + ib[9] * target.y() + ib[10] * target.z() + ib[11]);
              Eigen::Matrix3f Jm;
              Eigen::Vector3f g = lookup(p, Jm) - target;
              Eigen::Matrix3f Ji = Jm.inverse();
              float best = g.norm();
              for (int it = 0; it < bo.max_iterations && best >= bo.converged; ++it) {
                const Eigen::Vector3f d = -Ji * g;
                const Eigen::Vector3f p1 = p + d;
                const Eigen::Vector3f g1 = lookup(p1, Jm) - target;
                best = std::min(best, g1.norm());
                if (!(g1.norm() < bo.diverged)) break;
                const Eigen::Vector3f jdg = Ji * (g1 - g);
                const float den = d.dot(jdg);
                if (std::fabs(den) > 1e-30f) Ji += ((d - jdg) / den) * (d.transpose() * Ji);
                p = p1;
                g = g1;
              }
              host_conv[k] = best < bo.converged;
            }
          });
        },
        opt.warmup, opt.repeats);
    if (conv < m * 99 / 100)
      throw std::runtime_error("broyden: only " + std::to_string(conv) + " of " + std::to_string(m) +
                               " points have a root");
    size_t hconv = 0;
    for (size_t i = 0; i < m; ++i) {
      bool any = false;
      for (size_t a = 0; a < inits; ++a) any |= host_conv[i * inits + a] != 0;
      hconv += any;
    }
    bench::Row hr{"host broyden (same algorithm)",
                  rrow.size,
                  "host",
                  0,
                  rrow.bytes,
                  host_broyden_ms,
                  "itself",
                  0,
                  true};
    hr.reference_rate = hr.gbps();
    rrow.reference_rate = hr.gbps();
    report.add(rrow);
    report.add(hr);
    std::cout << "broyden: " << double(m * inits) / (rrow.ms * 1e-3) * 1e-6 << " M solves/s on the device ("
              << double(m * inits) / (host_broyden_ms * 1e-3) * 1e-6 << " M on the host), "
              << it_sum / double(m * inits) << " iterations per solve; " << 100.0 * double(conv) / double(m)
              << "% of points have a valid root (" << 100.0 * double(hconv) / double(m) << "% on the host)\n";

    // ---- Broyden with the skinning MLP in the loop (5 x 128, the reference size) on the same rig ----
    // The field is freshly initialised, not fitted: a speed row (the round trip is tested in
    // tests/geometry/deform); a few percent of points diverge on such a random field.
    {
      nn::KinematicTree tree([&] {
        std::vector<int> parents(rig.J);
        for (size_t j = 0; j < rig.J; ++j) parents[j] = int(j) - 1;
        return parents;
      }());
      auto config = nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs" /
                                        "skinning.json");
      config.output = tree.logits();
      nn::ParameterStore store;
      SkinningField field(*ctx, store, config, tree);
      store.allocate(*ctx);
      field.initialize(*ctx, 1);
      const size_t mm = opt.quick ? 512 : 8192;
      nn::Tensor txc(*ctx, std::vector<float>(xc.begin(), xc.begin() + std::ptrdiff_t(3 * mm)), mm, 3, 1,
                     "x_c");
      const auto& wc = field.evaluate(*ctx, txc);
      ocl::Buffer<float> mxd(*ctx, 3 * mm, "x_d (MLP)");
      LinearBlendSkinning(*ctx).forward(txc.buffer(), wc.buffer(), cT, mm, rig.J, mxd);
      ocl::Buffer<int> minit(*ctx, std::vector<int>(init.begin(), init.begin() + std::ptrdiff_t(mm * inits)),
                             "init bones");
      BroydenOptions mo;
      mo.max_iterations = 50;
      mo.diverged = 1.0f;
      MlpDeformer mlp(*ctx, mo);
      DeformerRoots mroots;
      bench::Row mrow{"broyden mlp (5x128, <=50 it)",
                      std::to_string(mm) + " points x 3 bones",
                      "device",
                      0,
                      0,
                      0,
                      "broyden grid (10 it)",
                      0,
                      false};
      mrow.ms = bench::median_host_ms(
          [&] {
            mlp.solve(field, cT, inv, mxd, mm, minit, inits, mroots);
            q.finish();
          },
          opt.warmup, std::min(opt.repeats, 3));
      const auto mval = mroots.valid.download(q);
      size_t mconv = 0;
      for (size_t i = 0; i < mm; ++i) {
        bool any = false;
        for (size_t a = 0; a < inits; ++a) any |= mval[i * inits + a] != 0;
        mconv += any;
      }
      if (mconv < mm * 90 / 100)
        throw std::runtime_error("broyden mlp: only " + std::to_string(mconv) + " of " + std::to_string(mm) +
                                 " points have a root");
      mrow.checked = true;
      // Compared by solves per second with the grid deformer (rates as "GB/s" columns would mislead).
      const double grid_solves = double(m * inits) / (rrow.ms * 1e-3),
                   mlp_solves = double(mm * inits) / (mrow.ms * 1e-3);
      report.add(mrow);
      std::cout << "broyden mlp: " << mlp_solves * 1e-3 << " k solves/s (" << mlp.last_evaluations()
                << " field evaluations), " << grid_solves / mlp_solves << "x slower than the grid; "
                << 100.0 * double(mconv) / double(mm) << "% of points have a valid root\n";
    }

    report.print(std::cout);
    if (!opt.json.empty()) report.write_json(opt.json);
  } catch (const std::exception& e) {
    std::cerr << "bench_deformer: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
