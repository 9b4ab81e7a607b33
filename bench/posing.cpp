// A new pose of an avatar (geometry/avatar/avatar_posing.hpp): per vertex IDN⁻¹ by the fixed point
// (Newton where it does not contract), skinning weights at x_c, forward LBS; 50k vertices (--quick:
// 2k), the reference-size networks (nn/configs: f_cond 73 → 2 × 128 → 27, f_delta 54 → 4 × 256
// with a skip → 3, skinning 3 → 5 × 128 → 59 with the SMPL-X hierarchical softmax), SMPL-X's 55
// joints. Parameters: the initial ones moved by a fixed random perturbation so that the IDN bends
// space (the one step is off by millimetres and the fixed point needs several iterations, as a
// trained IDN does); the iteration count is printed with the times.
//
// FLOPs (nn/flops.hpp convention: 2·in·out per Linear per point; elementwise work not counted):
//   IDN⁻¹  Σ over fixed-point evaluations of P·F_delta + Σ over Newton evaluations of 4·M·F_delta
//          (value + 3 tangent slabs), F_delta = Σ 2·in·out of f_delta (f_cond: one row per pose, 0.06
//          MFLOP, counted once per evaluation);
//   weights V·F_skinning;   LBS V·(24·J + 24) (as bench/deformer.cpp counts it).
// Beside it a plain C++/Eigen host implementation of the same computation on all host threads
// (-O3 -march=native): the same fixed point (each pass over the still-iterating points, the same
// tolerance, iterations and one-row f_cond), Eigen GEMMs for the layers, the hierarchical softmax
// per point, LBS as a GEMM of weights and transforms. It has no Newton fallback: the bench fails if
// the device needed one, so both sides did the same work. Checked: host and device posed vertices
// agree to 1e-4 m, and both report every vertex converged. POSING_PROFILE=1: the device time of nn/'s
// launches in one more pose, by category (nn/profile.hpp).
#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <thread>

#include "bench/harness.hpp"
#include "geometry/avatar/avatar_posing.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/flops.hpp"
#include "nn/profile.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The perturbation of f_delta's initial parameters (uniform ±): how far the IDN bends space.
const float kDeltaGain =
    std::getenv("POSING_DELTA_GAIN") ? float(std::atof(std::getenv("POSING_DELTA_GAIN"))) : 3.0f;
const float kDeltaNoise =
    std::getenv("POSING_DELTA_NOISE") ? float(std::atof(std::getenv("POSING_DELTA_NOISE"))) : 0.05f;

template <class F>
void parallel_for(size_t n, F f) {
  const size_t threads = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (size_t t = 0; t < threads; ++t) pool.emplace_back([=] { f(n * t / threads, n * (t + 1) / threads); });
  for (auto& th : pool) th.join();
}

// The forward of an nn::Mlp (value only) in Eigen, on the parameters of the store, the same layout.
class EigenMlp {
 public:
  EigenMlp(const nn::Mlp& mlp, const std::vector<float>& p) : cfg_(mlp.config()) {
    const auto shapes = cfg_.layer_shapes();
    for (size_t l = 0; l < shapes.size(); ++l) {
      const auto& lin = *mlp.linears()[l];
      const size_t in = shapes[l].first, out = shapes[l].second;
      Mat W = Eigen::Map<const Mat>(p.data() + lin.weight_offset(), Eigen::Index(out), Eigen::Index(in));
      if (cfg_.weight_norm)
        for (size_t o = 0; o < out; ++o)
          W.row(Eigen::Index(o)) *= p[lin.g_offset() + o] / W.row(Eigen::Index(o)).norm();
      Wt_.push_back(W.transpose());
      b_.push_back(Eigen::Map<const Eigen::RowVectorXf>(p.data() + lin.bias_offset(), Eigen::Index(out)));
      skip_.push_back(cfg_.is_skip(l));
    }
  }
  // X: P × input (no encoding: f_delta's input is the fusion, skinning's raw xyz).
  Mat forward(const Mat& X) const {
    const float r2 = 1.0f / std::sqrt(2.0f), b = cfg_.beta;
    Mat h = X;
    for (size_t l = 0; l < Wt_.size(); ++l) {
      if (skip_[l]) {
        Mat cat(h.rows(), h.cols() + X.cols());
        cat << r2 * h, r2 * X;
        h = std::move(cat);
      }
      Mat z = h * Wt_[l];
      z.rowwise() += b_[l];
      if (l + 1 < Wt_.size())
        h = ((b * z.array()).max(0.0f) + (-(b * z.array()).abs()).exp().log1p()).matrix() / b;
      else
        h = std::move(z);
    }
    return h;
  }

 private:
  nn::MlpConfig cfg_;
  std::vector<Mat> Wt_;
  std::vector<Eigen::RowVectorXf> b_;
  std::vector<bool> skip_;
};

// The host peer of AvatarPoser::pose (no Newton: see the top).
struct HostPoser {
  EigenMlp f_cond, f_delta, skin;
  nn::KinematicTree tree;
  float s, tol;
  int max_iterations;
  size_t L;
  int iterations = 0;
  size_t not_converged = 0;
  size_t point_evaluations = 0;  // Σ points over the passes (FLOPs)

  std::vector<float> pose(const std::vector<float>& xo, const std::vector<float>& condition,
                          const std::vector<float>& bones) {
    const size_t V = xo.size() / 3, J = tree.joints(),
                 threads = std::max(1u, std::thread::hardware_concurrency());
    const Mat c = f_cond.forward(Eigen::Map<const Mat>(condition.data(), 1, Eigen::Index(condition.size())));
    std::vector<float> xc = xo, posed(3 * V);
    std::vector<int> iters(threads, 0);
    std::vector<size_t> failed(threads, 0), evals(threads, 0);
    Eigen::Map<const Mat> T(bones.data(), Eigen::Index(J), 12);
    parallel_for(V, [&](size_t lo, size_t hi) {
      const size_t t = lo * threads / std::max<size_t>(V, 1);
      const Eigen::Index P = Eigen::Index(hi - lo), pe = Eigen::Index(3 * (1 + 2 * L));
      Eigen::Map<const Mat> Xo(xo.data() + 3 * lo, P, 3);
      Eigen::Map<Mat> X(xc.data() + 3 * lo, P, 3);
      // As on the device: each pass evaluates the still-iterating points only.
      std::vector<Eigen::Index> act(static_cast<size_t>(P));
      for (Eigen::Index p = 0; p < P; ++p) act[size_t(p)] = p;
      size_t evaluated = 0;
      for (int k = 0;; ++k) {
        const Eigen::Index n = Eigen::Index(act.size());
        Mat Xa(n, 3), U(n, 2 * pe);
        for (Eigen::Index a = 0; a < n; ++a) Xa.row(a) = X.row(act[size_t(a)]);
        // u = [PE₄(x) ⊙ c, c], then r = x + s·f_delta(u) − x_o.
        U.leftCols(3) = Xa;
        for (size_t f = 0; f < L; ++f) {
          const float w = float(1u << f);
          U.middleCols(Eigen::Index((1 + 2 * f) * 3), 3) = (w * Xa.array()).sin().matrix();
          U.middleCols(Eigen::Index((2 + 2 * f) * 3), 3) = (w * Xa.array()).cos().matrix();
        }
        U.leftCols(pe) = (U.leftCols(pe).array().rowwise() * c.row(0).array()).matrix();
        U.rightCols(pe).rowwise() = c.row(0);
        const Mat D = Xa + s * f_delta.forward(U);
        evaluated += size_t(n);
        std::vector<Eigen::Index> next;
        for (Eigen::Index a = 0; a < n; ++a) {
          const Eigen::Index p = act[size_t(a)];
          float r[3], rr = 0;  // plain floats: GCC 12 warns falsely on a fixed-size Eigen row here
          for (int d = 0; d < 3; ++d) {
            r[d] = D(a, d) - Xo(p, d);
            rr += r[d] * r[d];
          }
          if (k >= 1 && std::sqrt(rr) < tol) continue;
          if (k >= max_iterations) {
            ++failed[t];
            continue;
          }
          for (int d = 0; d < 3; ++d) X(p, d) -= r[d];
          next.push_back(p);
        }
        if (next.empty()) {
          iters[t] = k;
          evals[t] = evaluated;
          break;
        }
        act.swap(next);
      }
      // weights at x_c, LBS.
      const Mat logits = 20.0f * skin.forward(X);
      Mat W(P, Eigen::Index(J));
      std::vector<float> mass(J);
      for (Eigen::Index p = 0; p < P; ++p) {
        auto sig = [&](int l) { return 1.0f / (1.0f + std::exp(-logits(p, l))); };
        mass[size_t(tree.order[0])] = 1.0f;
        for (int j : tree.order) {
          const int c0 = tree.child_start[size_t(j)], c1 = tree.child_start[size_t(j) + 1];
          if (c0 == c1) {
            W(p, j) = mass[size_t(j)];
            continue;
          }
          const float g = sig(tree.gate[size_t(j)]);
          W(p, j) = mass[size_t(j)] * (1.0f - g);
          if (c1 - c0 == 1) {
            mass[size_t(tree.children[size_t(c0)])] = mass[size_t(j)] * g;
            continue;
          }
          float mx = -1e30f, sum = 0;
          for (int q = c0; q < c1; ++q) mx = std::max(mx, logits(p, tree.children[size_t(q)]));
          for (int q = c0; q < c1; ++q) sum += std::exp(logits(p, tree.children[size_t(q)]) - mx);
          for (int q = c0; q < c1; ++q)
            mass[size_t(tree.children[size_t(q)])] =
                mass[size_t(j)] * g * std::exp(logits(p, tree.children[size_t(q)]) - mx) / sum;
        }
      }
      const Mat A = W * T;
      for (Eigen::Index p = 0; p < P; ++p)
        for (int r = 0; r < 3; ++r)
          posed[3 * (lo + size_t(p)) + size_t(r)] =
              A(p, 4 * r) * X(p, 0) + A(p, 4 * r + 1) * X(p, 1) + A(p, 4 * r + 2) * X(p, 2) + A(p, 4 * r + 3);
    });
    iterations = *std::max_element(iters.begin(), iters.end());
    not_converged = 0;
    point_evaluations = 0;
    for (size_t f : failed) not_converged += f;
    for (size_t e : evals) point_evaluations += e;
    return posed;
  }
};

// J rigid bone transforms: rotations up to 0.4 rad about random axes, translations up to 5 cm.
std::vector<float> random_bones(size_t J, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<float> b(12 * J);
  for (size_t j = 0; j < J; ++j) {
    Eigen::Vector3d axis(u(rng), u(rng), u(rng));
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4 * u(rng), axis.normalized()).toRotationMatrix();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) b[12 * j + size_t(4 * r + c)] = float(R(r, c));
      b[12 * j + size_t(4 * r + 3)] = float(0.05 * u(rng));
    }
  }
  return b;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt = bench::parse_options(
      argc, argv,
      "bench_posing: a new pose of an avatar (IDN⁻¹ fixed point, weights, LBS) with "
      "the reference-size networks, beside an Eigen host implementation and the FMA peak");
  try {
    auto ctx = ocl::Context::create(opt.device);
    auto& q = ctx->queue();
    bench::Report report("bench_posing", ctx->device());
    const size_t V = opt.quick ? 2000 : 50000;
    const int repeats = opt.quick ? 1 : std::max(1, std::min(opt.repeats, 3));

    const double peak = bench::add_fma_peak(*ctx, opt, report);

    // ---- the avatar ----
    const nn::KinematicTree tree = nn::KinematicTree::smplx();
    const AvatarConfig cfg =
        AvatarConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs", tree, true);
    AvatarModel model(*ctx, cfg, tree);
    model.initialize(*ctx, 42);
    std::vector<float> theta = model.store().download_params(q);
    {
      std::mt19937 rng(7);
      std::uniform_real_distribution<float> u(-kDeltaNoise, kDeltaNoise);
      const size_t off = model.f_delta()->parameter_offset(), n = model.f_delta()->parameter_count();
      for (size_t i = off; i < off + n; ++i) theta[i] += u(rng);
      // and its weight-norm gains g scaled: the Lipschitz constant of f_delta grows by kDeltaGain per layer.
      const auto shapes = cfg.f_delta.layer_shapes();
      for (size_t l = 0; l < shapes.size(); ++l)
        for (size_t o = 0; o < shapes[l].second; ++o)
          theta[model.f_delta()->linears()[l]->g_offset() + o] *= kDeltaGain;
      model.store().upload_params(q, theta);
    }
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-1, 1);
    std::vector<float> xo(3 * V);
    for (size_t i = 0; i < V; ++i) {  // a body-sized box: 0.9 × 1.8 × 0.4 m
      xo[3 * i] = 0.45f * u(rng);
      xo[3 * i + 1] = 0.9f * u(rng);
      xo[3 * i + 2] = 0.2f * u(rng);
    }
    std::vector<float> body_pose(kBodyPoseWidth), expr(kExpressionWidth);
    for (auto& v : body_pose) v = 0.6f * u(rng);
    for (auto& v : expr) v = u(rng);
    const std::vector<float> condition = pose_condition(body_pose, expr);
    const std::vector<float> bones = random_bones(tree.joints(), 5);

    // ---- device ----
    PosingOptions po;
    AvatarPoser poser(*ctx, po);
    PosedAvatar dev = poser.pose(*ctx, model, xo, condition, bones);  // warm-up (kernel builds)
    std::vector<double> t_total, t_idn, t_w, t_lbs;
    for (int r = 0; r < repeats; ++r) {
      dev = poser.pose(*ctx, model, xo, condition, bones);
      t_total.push_back(dev.report.total_seconds);
      t_idn.push_back(dev.report.idn_seconds);
      t_w.push_back(dev.report.weights_seconds);
      t_lbs.push_back(dev.report.lbs_seconds);
    }
    if (std::getenv("POSING_PROFILE")) {  // device time of nn/'s launches in one more pose, by category
      nn::profile::enable(true);
      poser.pose(*ctx, model, xo, condition, bones);
      nn::profile::enable(false);
      std::map<std::string, std::pair<double, double>> by;  // ms, flops
      double all = 0;
      for (const auto& r : nn::profile::take()) {
        by[r.category].first += r.ms;
        by[r.category].second += r.flops;
        all += r.ms;
      }
      std::cout << "nn/ launches of one pose (device ms, GFLOP/s):\n";
      for (const auto& [k, v] : by)
        std::cout << "  " << std::left << std::setw(28) << k << std::right << std::setw(10) << std::fixed
                  << std::setprecision(1) << v.first << std::setw(8)
                  << (v.first > 0 ? v.second / (v.first * 1e6) : 0.0) << "\n";
      std::cout << "  total " << all << " ms\n";
    }
    const PosingReport& rep = dev.report;
    if (rep.newton_vertices > 0)
      throw std::runtime_error("bench_posing: " + std::to_string(rep.newton_vertices) +
                               " vertices needed the Newton fallback, which the host peer does not have");
    if (rep.not_converged > 0)
      throw std::runtime_error("bench_posing: " + std::to_string(rep.not_converged) +
                               " vertices did not converge");

    const double f_delta = nn::mlp_flops(cfg.f_delta).forward(), f_cond = nn::mlp_flops(cfg.f_cond).forward(),
                 f_skin = nn::mlp_flops(cfg.skinning).forward(), J = double(tree.joints());
    const double idn_flops = double(rep.fixed_point_point_evaluations) * f_delta +
                             4.0 * double(rep.newton_point_evaluations) * f_delta +
                             rep.idn_evaluations * f_cond;
    const double w_flops = double(V) * f_skin, lbs_flops = double(V) * (24.0 * J + 24.0);
    const double total_flops = idn_flops + w_flops + lbs_flops;
    const std::string size =
        std::to_string(V) + " vertices, " + std::to_string(rep.iterations) + " iterations";

    // ---- host ----
    HostPoser host{EigenMlp(*model.f_cond(), theta),
                   EigenMlp(*model.f_delta(), theta),
                   EigenMlp(model.skinning().mlp(), theta),
                   tree,
                   cfg.delta_scale,
                   po.tolerance_m,
                   po.max_iterations,
                   cfg.fusion_frequencies};
    std::vector<float> host_posed;
    std::vector<double> t_host;
    for (int r = 0; r < repeats + 1; ++r) {  // the first is the warm-up
      const auto t0 = std::chrono::steady_clock::now();
      host_posed = host.pose(xo, condition, bones);
      if (r > 0)
        t_host.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    double worst = 0;
    for (size_t i = 0; i < 3 * V; ++i)
      worst = std::max(worst, double(std::fabs(host_posed[i] - dev.posed[i])));
    const bool agree = worst < 1e-4 && host.not_converged == 0;
    if (!agree)
      throw std::runtime_error("bench_posing: host and device posed vertices differ by " +
                               std::to_string(worst) +
                               " m (host not converged: " + std::to_string(host.not_converged) + ")");
    // The host's FLOPs: its own point evaluations (the still-iterating points per pass, as on the device).
    const double host_flops = double(host.point_evaluations) * f_delta +
                              double(V) * (f_skin + 24.0 * J + 24.0) + double(host.iterations + 1) * f_cond;

    const double ms_total = 1e3 * median(t_total), ms_host = 1e3 * median(t_host);
    report.add(bench::Row{"pose: IDN⁻¹ fixed point", size, "device", idn_flops, 0, 1e3 * median(t_idn),
                          "fma float16 (peak)", peak, true});
    report.add(bench::Row{"pose: weights w(x_c)", std::to_string(V) + " vertices", "device", w_flops, 0,
                          1e3 * median(t_w), "fma float16 (peak)", peak, true});
    report.add(bench::Row{"pose: LBS (J=55)", std::to_string(V) + " vertices", "device", lbs_flops,
                          double(V) * (3 + 3 + J) * 4.0, 1e3 * median(t_lbs), "fma float16 (peak)", peak,
                          true});
    const double dev_rate = report
                                .add(bench::Row{"pose: total", size, "device", total_flops, 0, ms_total,
                                                "fma float16 (peak)", peak, true})
                                .gflops();
    report.add(bench::Row{"pose: total, Eigen host",
                          std::to_string(V) + " vertices, " + std::to_string(host.iterations) +
                              " iterations, " + std::to_string(std::thread::hardware_concurrency()) +
                              " threads",
                          "host", host_flops, 0, ms_host, "pose: total", dev_rate, true});
    // The optional weight cache (PosingOptions::weight_cache_m): the weights at x_o reused where the
    // IDN offset is below the tolerance. Rated with the exact weights' FLOPs (an effective rate, so
    // the ratio is the weights' speed-up over "pose: weights w(x_c)"); the size names the error it
    // costs in the posed vertices against the exact pose.
    const double w_rate = w_flops / (median(t_w) * 1e9);
    // Tolerances at the 25th and 50th percentile of this IDN's offsets ‖x_c − x_o‖ (a perturbed IDN
    // moves every vertex by millimetres; a trained one's offsets differ per subject).
    std::vector<float> offsets(V);
    for (size_t v = 0; v < V; ++v) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k) {
        const double d = double(dev.canonical[3 * v + size_t(k)]) - double(xo[3 * v + size_t(k)]);
        d2 += d * d;
      }
      offsets[v] = float(std::sqrt(d2));
    }
    std::sort(offsets.begin(), offsets.end());
    std::ostringstream cache_note;
    for (const float tol_mm :
         {std::round(offsets[V / 4] * 1e4f) / 10.0f, std::round(offsets[V / 2] * 1e4f) / 10.0f}) {
      PosingOptions co = po;
      co.weight_cache_m = tol_mm * 1e-3f;
      AvatarPoser cached(*ctx, co);
      PosedAvatar c = cached.pose(*ctx, model, xo, condition, bones);  // warm-up: fills the cache
      const double fill_ms = 1e3 * c.report.weight_cache_fill_seconds;
      std::vector<double> t_c;
      for (int r = 0; r < repeats; ++r) {
        c = cached.pose(*ctx, model, xo, condition, bones);
        t_c.push_back(c.report.weights_seconds);
      }
      double max_err = 0, sum_err = 0;
      for (size_t v = 0; v < V; ++v) {
        double d2 = 0;
        for (int k = 0; k < 3; ++k) {
          const double d = double(c.posed[3 * v + size_t(k)]) - double(dev.posed[3 * v + size_t(k)]);
          d2 += d * d;
        }
        max_err = std::max(max_err, std::sqrt(d2));
        sum_err += std::sqrt(d2);
      }
      std::ostringstream sz;
      sz << std::fixed << std::setprecision(1) << 100.0 * double(c.report.weight_cache_hits) / double(V)
         << "% cached, error max " << std::setprecision(3) << max_err * 1e3 << " mean "
         << sum_err / double(V) * 1e3 << " mm";
      std::ostringstream name;
      name << "pose: weights, cache " << tol_mm << " mm";
      report.add(bench::Row{name.str(), sz.str(), "device", w_flops, 0, 1e3 * median(t_c),
                            "pose: weights w(x_c)", w_rate, true});
      cache_note << "\nweight cache " << tol_mm << " mm: " << sz.str() << ", weights " << 1e3 * median(t_c)
                 << " ms (exact " << 1e3 * median(t_w) << " ms), filled once in " << fill_ms << " ms";
    }
    report.print(std::cout);
    std::cout << cache_note.str() << '\n';
    std::cout << std::defaultfloat << std::setprecision(4) << "\nper pose: device " << ms_total << " ms ("
              << double(V) / (ms_total * 1e-3) << " vertices/s), IDN⁻¹ "
              << 1e3 * median(t_idn) / std::max(rep.idn_evaluations, 1) << " ms per evaluation over "
              << rep.idn_evaluations << " evaluations (" << rep.iterations << " iterations, tolerance "
              << po.tolerance_m << " m), weights " << 1e3 * median(t_w) << " ms, LBS " << 1e3 * median(t_lbs)
              << " ms; host " << ms_host << " ms (" << double(V) / (ms_host * 1e-3)
              << " vertices/s)\nround trip: exact max " << rep.max_error_m << " m mean " << rep.mean_error_m
              << " m; the reference's one step max " << rep.max_reference_error_m << " m mean "
              << rep.mean_reference_error_m << " m; not converged " << rep.not_converged << ", Newton "
              << rep.newton_vertices << ", chunks " << rep.chunks << "; points evaluated "
              << rep.fixed_point_point_evaluations << " (device), " << host.point_evaluations
              << " (host) = " << double(rep.fixed_point_point_evaluations) / double(V) << " × V"
              << "; host-device posed max diff " << worst << " m\nGFLOP/s device " << dev_rate << " ("
              << 100.0 * dev_rate / peak << "% of the FMA peak " << peak << "), host "
              << host_flops / (ms_host * 1e6) << "\n";
    if (!opt.json.empty()) report.write_json(opt.json);
  } catch (const std::exception& e) {
    std::cerr << "bench_posing: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
