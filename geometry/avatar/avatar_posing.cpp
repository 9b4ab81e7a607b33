#include "geometry/avatar/avatar_posing.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "host/base/errors.hpp"
#include "nn/kernels.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::geometry {

namespace {

// The vertex states of kernels/avatar_posing.cl.
constexpr int kActive = 0, kConverged = 1, kNewton = 2, kNewtonConverged = 3;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Device floats per point a network's forward holds with S slabs: its encoded input, and per layer
// the pre-activation, the activation and the skip concatenation (an over-count is safe).
size_t mlp_floats_per_point(const nn::MlpConfig& c, size_t slabs) {
  size_t f = c.encoded_input();
  for (const auto& [in, out] : c.layer_shapes()) f += in + 2 * out;
  return f * slabs;
}

size_t widest(const nn::MlpConfig& c) {
  size_t w = c.encoded_input();
  for (const auto& [in, out] : c.layer_shapes()) w = std::max({w, in, out});
  return w;
}

}  // namespace

AvatarPoser::AvatarPoser(ocl::Context& ctx, PosingOptions options)
    : options_(options),
      lbs_(ctx),
      fixed_point_(ctx.program("avatar_posing.cl", options.mutate_step ? "-DCTRLAVATAR_MUTATE_STEP=1" : ""),
                   "posing_fixed_point"),
      newton_(ctx.program("avatar_posing.cl", options.mutate_step ? "-DCTRLAVATAR_MUTATE_STEP=1" : ""),
              "posing_newton"),
      gather_(ctx.program("avatar_posing.cl", options.mutate_step ? "-DCTRLAVATAR_MUTATE_STEP=1" : ""),
              "posing_gather3") {
  if (options_.max_iterations < 1)
    throw ArgumentError("posing: max_iterations must be at least 1 (1 is the reference's one step), got " +
                        std::to_string(options_.max_iterations));
  if (options_.max_newton_iterations < 0)
    throw ArgumentError("posing: max_newton_iterations must be 0 or more, got " +
                        std::to_string(options_.max_newton_iterations));
  if (!(options_.tolerance_m > 0) || !std::isfinite(options_.tolerance_m))
    throw ArgumentError("posing: tolerance_m must be a positive number of metres, got " +
                        std::to_string(options_.tolerance_m));
  if (!(options_.contraction > 0) || !(options_.contraction <= 1))
    throw ArgumentError("posing: contraction must be in (0, 1], got " + std::to_string(options_.contraction));
}

size_t AvatarPoser::chunk_points(ocl::Context& ctx, const AvatarModel& model) const {
  const AvatarConfig& c = model.config();
  const size_t J = c.skinning.output;
  // Newton evaluates the IDN with 4 slabs (value + 3 tangents); the fixed point with one.
  size_t floats = mlp_floats_per_point(c.skinning, 1) + 2 * J + 64;  // + LBS, posing state
  size_t largest = std::max(widest(c.skinning), J);
  if (c.idn) {
    const size_t pe = 3 * (1 + 2 * c.fusion_frequencies);
    floats +=
        mlp_floats_per_point(c.f_delta, 4) + 4 * (3 * pe + 2 * pe + 2 * pe + 12);  // PE, ⊙, fusion, c, x_o
    largest = std::max(largest, 4 * widest(c.f_delta));
  }
  size_t n = geometry::chunk_points(MemoryBudget::for_device(ctx.device()), 4 * floats, 4 * largest);
  if (options_.max_chunk_points > 0) n = std::min(n, options_.max_chunk_points);
  return std::max<size_t>(n, 1);
}

PosedAvatar AvatarPoser::pose(ocl::Context& ctx, AvatarModel& model,
                              const std::vector<float>& canonical_vertices,
                              const std::vector<float>& condition, const std::vector<float>& bones) {
  const auto t_total = std::chrono::steady_clock::now();
  auto& q = ctx.queue();
  const AvatarConfig& cfg = model.config();
  const size_t J = model.skinning().joints();
  if (canonical_vertices.size() % 3 != 0)
    throw ArgumentError("posing: canonical_vertices has " + std::to_string(canonical_vertices.size()) +
                        " values, not a multiple of 3 (V x 3)");
  for (size_t i = 0; i < canonical_vertices.size(); ++i)
    if (!std::isfinite(canonical_vertices[i]))
      throw ArgumentError("posing: canonical_vertices: vertex " + std::to_string(i / 3) + " is not finite");
  if (cfg.idn && !options_.bypass_delta && condition.size() != kConditionWidth)
    throw ArgumentError("posing: condition has " + std::to_string(condition.size()) + " values, expected " +
                        std::to_string(kConditionWidth) + " (pose_condition)");
  if (bones.size() != 12 * J)
    throw ArgumentError("posing: bones has " + std::to_string(bones.size()) +
                        " values, expected J x 12 = " + std::to_string(12 * J) +
                        " for the skinning field's " + std::to_string(J) + " joints");

  const size_t V = canonical_vertices.size() / 3;
  PosedAvatar out;
  PosingReport& rep = out.report;
  rep.vertices = V;
  out.posed.resize(3 * V);
  out.canonical.resize(3 * V);
  out.error.assign(V, 0.0f);
  out.reference_error.assign(V, 0.0f);
  out.status.assign(V, PosingStatus::FixedPoint);
  if (options_.with_weights) out.weights.resize(V * J);
  if (V == 0) return out;

  const size_t chunk = chunk_points(ctx, model);
  ocl::Buffer<float> bones_d(ctx, bones, "posing bones");
  nn::Tensor xo_t, xc_t;
  ocl::Buffer<float> posed_d;
  const int max_k = options_.max_iterations, max_newton = options_.max_newton_iterations;
  const float tol = options_.tolerance_m, rho = options_.contraction;

  for (size_t begin = 0; begin < V; begin += chunk) {
    const size_t P = std::min(chunk, V - begin);
    ++rep.chunks;
    const std::vector<float> xo_h(canonical_vertices.begin() + long(3 * begin),
                                  canonical_vertices.begin() + long(3 * (begin + P)));
    xo_t.reshape(ctx, P, 3, 1, "posing x_o");
    xo_t.upload(q, xo_h);
    xc_t.reshape(ctx, P, 3, 1, "posing x_c");
    std::vector<float> xc_h = xo_h;
    std::vector<float> err_h(P, 0.0f), err_ref_h(P, 0.0f);
    std::vector<int> status_h(P, kConverged);

    // ---- IDN⁻¹: the fixed point, then Newton where it does not contract ----
    const auto t_idn = std::chrono::steady_clock::now();
    if (cfg.idn && !options_.bypass_delta) {
      // The delta's reach per vertex (AvatarModel::delta_mask), 1 where the model sets none.
      std::vector<float> mask_h(P, 1.0f);
      if (model.delta_mask())
        for (size_t i = 0; i < P; ++i) {
          const float m = model.delta_mask()(&xo_h[3 * i]);
          if (!(m >= 0.0f && m <= 1.0f))
            throw ArgumentError("posing: the delta mask at vertex " + std::to_string(begin + i) + " is " +
                                std::to_string(m) + ", outside [0, 1]");
          mask_h[i] = m;
        }
      ocl::Buffer<float> mask_d(ctx, mask_h, "posing delta mask");
      ocl::Buffer<float> x_prev(ctx, 3 * P, "posing x_prev"), r_prev(ctx, P, "posing r_prev"),
          err(ctx, P, "posing error"), err_ref(ctx, P, "posing reference error");
      ocl::Buffer<int> status(ctx, P, "posing status");
      if (options_.poison) {
        x_prev.poison(q);
        r_prev.poison(q);
        err.poison(q);
        err_ref.poison(q);
      }
      status.fill(q, kActive);
      // The evaluated vertices: all at first, then only the still-active ones, gathered when fewer
      // than 3/4 of the last evaluation remain (a pass's cost is its point count).
      std::vector<cl_uint> active(P);
      for (size_t i = 0; i < P; ++i) active[i] = cl_uint(i);
      ocl::Buffer<cl_uint> active_d(ctx, active, "posing active vertices");
      nn::Tensor xe(ctx, xo_h, P, 3, 1, "posing evaluated x_c");
      size_t n_eval = P;
      int k = 0;
      for (;; ++k) {
        const nn::Tensor& y = model.delta_forward(ctx, xe, condition, false);
        ++rep.idn_evaluations;
        rep.fixed_point_point_evaluations += n_eval;
        fixed_point_.set_args(active_d, xo_t.buffer(), mask_d, y.buffer(), xe.buffer(), xc_t.buffer(), x_prev,
                              r_prev, status, err, err_ref, k, max_k, tol, rho, nn::u32(n_eval));
        fixed_point_.launch1d(q, n_eval, nn::kLocal);
        if (k == 0) continue;  // nothing can have stopped at k = 0
        status.download(q, status_h.data(), P);
        active.clear();
        for (size_t i = 0; i < P; ++i)
          if (status_h[i] == kActive) active.push_back(cl_uint(i));
        if (active.empty()) break;
        if (4 * active.size() < 3 * n_eval) {
          n_eval = active.size();
          active_d.upload(q, active.data(), n_eval);
          xe.reshape(ctx, n_eval, 3, 1);
          gather_.set_args(active_d, xc_t.buffer(), xe.buffer(), nn::u32(n_eval));
          gather_.launch1d(q, n_eval, nn::kLocal);
        }
      }
      rep.iterations = std::max(rep.iterations, k);
      xc_t.buffer().download(q, xc_h.data(), 3 * P);
      err.download(q, err_h.data(), P);
      err_ref.download(q, err_ref_h.data(), P);

      std::vector<unsigned> idx;
      for (size_t i = 0; i < P; ++i)
        if (status_h[i] == kNewton) idx.push_back(unsigned(i));
      rep.newton_vertices += idx.size();
      if (!idx.empty() && max_newton > 0) {
        const auto t_newton = std::chrono::steady_clock::now();
        const size_t M = idx.size();
        std::vector<float> xg(3 * M), xog(3 * M), mg(M);
        for (size_t j = 0; j < M; ++j) {
          mg[j] = mask_h[idx[j]];
          for (int c = 0; c < 3; ++c) {
            xg[3 * j + c] = xc_h[3 * idx[j] + c];
            xog[3 * j + c] = xo_h[3 * idx[j] + c];
          }
        }
        nn::Tensor xn(ctx, xg, M, 3, 1, "posing newton x");
        ocl::Buffer<float> xo_n(ctx, xog, "posing newton x_o"), mask_n(ctx, mg, "posing newton mask"),
            x_best(ctx, 3 * M, "posing newton x_best"), d(ctx, 3 * M, "posing newton step"),
            r_best(ctx, M, "posing newton r_best"), lambda(ctx, M, "posing newton lambda"),
            err_n(ctx, M, "posing newton error");
        ocl::Buffer<int> status_n(ctx, M, "posing newton status");
        if (options_.poison) {
          x_best.poison(q);
          d.poison(q);
          r_best.poison(q);
          lambda.poison(q);
          err_n.poison(q);
        }
        status_n.fill(q, kNewton);
        std::vector<int> sn(M);
        int it = 0;
        for (; it < max_newton; ++it) {
          const nn::Tensor& y = model.delta_forward(ctx, xn, condition, true);
          ++rep.idn_evaluations;
          rep.newton_point_evaluations += M;
          newton_.set_args(xo_n, mask_n, y.buffer(), xn.buffer(), x_best, d, r_best, lambda, status_n, err_n,
                           it, max_newton, tol, nn::u32(M));
          newton_.launch1d(q, M, nn::kLocal);
          status_n.download(q, sn.data(), M);
          if (std::none_of(sn.begin(), sn.end(), [](int s) { return s == kNewton; })) break;
        }
        rep.newton_iterations = std::max(rep.newton_iterations, std::min(it + 1, max_newton));
        std::vector<float> xb(3 * M), en(M);
        x_best.download(q, xb.data(), 3 * M);
        err_n.download(q, en.data(), M);
        for (size_t j = 0; j < M; ++j) {
          for (int c = 0; c < 3; ++c) xc_h[3 * idx[j] + c] = xb[3 * j + c];
          err_h[idx[j]] = en[j];
          status_h[idx[j]] = sn[j];
        }
        xc_t.upload(q, xc_h);
        rep.newton_seconds += seconds_since(t_newton);
      }
    } else {
      xc_t.upload(q, xo_h);  // x_c = x_o exactly: no delta (or bypassed), nothing to solve
    }
    q.finish();
    rep.idn_seconds += seconds_since(t_idn);

    // ---- weights at x_c (or the cache's at x_o where the offset is small), forward LBS ----
    const auto t_w = std::chrono::steady_clock::now();
    std::vector<cl_uint> far;  // with the cache: the vertices evaluated at x_c
    if (options_.weight_cache_m > 0.0f) {
      const float t2 = options_.weight_cache_m * options_.weight_cache_m;
      for (size_t i = 0; i < P; ++i) {
        float d2 = 0;
        for (int c = 0; c < 3; ++c)
          d2 += (xc_h[3 * i + c] - xo_h[3 * i + c]) * (xc_h[3 * i + c] - xo_h[3 * i + c]);
        if (!(d2 < t2)) far.push_back(cl_uint(i));
      }
    }
    const bool use_cache = options_.weight_cache_m > 0.0f && far.size() < P;
    const ocl::Buffer<float>* w_d = nullptr;
    if (use_cache) {
      const std::vector<float>& cached = cached_weights(ctx, model, canonical_vertices, chunk, rep);
      std::vector<float> w_h(cached.begin() + long(J * begin), cached.begin() + long(J * (begin + P)));
      if (!far.empty()) {
        std::vector<float> xf(3 * far.size());
        for (size_t j = 0; j < far.size(); ++j)
          for (int c = 0; c < 3; ++c) xf[3 * j + c] = xc_h[3 * far[j] + c];
        nn::Tensor xf_t(ctx, xf, far.size(), 3, 1, "posing far x_c");
        const nn::Tensor& wf = model.skinning().weights(ctx, xf_t);
        std::vector<float> wf_h(J * far.size());
        wf.buffer().download(q, wf_h.data(), wf_h.size());
        for (size_t j = 0; j < far.size(); ++j)
          std::copy(wf_h.begin() + long(J * j), wf_h.begin() + long(J * (j + 1)),
                    w_h.begin() + long(J * far[j]));
      }
      rep.weight_cache_hits += P - far.size();
      if (weights_d_.size() < J * P) weights_d_ = ocl::Buffer<float>(ctx, J * P, "posing cached weights");
      weights_d_.upload(q, w_h.data(), J * P);
      w_d = &weights_d_;
    } else {
      w_d = &model.skinning().weights(ctx, xc_t).buffer();
    }
    q.finish();
    rep.weights_seconds += seconds_since(t_w);
    const auto t_lbs = std::chrono::steady_clock::now();
    if (posed_d.size() < 3 * P) posed_d = ocl::Buffer<float>(ctx, 3 * P, "posing posed");
    if (options_.poison) posed_d.poison(q);
    lbs_.forward(xc_t.buffer(), *w_d, bones_d, P, J, posed_d);
    posed_d.download(q, out.posed.data() + 3 * begin, 3 * P);
    rep.lbs_seconds += seconds_since(t_lbs);
    if (options_.with_weights) w_d->download(q, out.weights.data() + J * begin, J * P);

    for (size_t i = 0; i < P; ++i) {
      const size_t v = begin + i;
      for (int c = 0; c < 3; ++c) out.canonical[3 * v + c] = xc_h[3 * i + c];
      out.error[v] = err_h[i];
      out.reference_error[v] = err_ref_h[i];
      out.status[v] = status_h[i] == kConverged         ? PosingStatus::FixedPoint
                      : status_h[i] == kNewtonConverged ? PosingStatus::Newton
                                                        : PosingStatus::NotConverged;
    }
  }

  // The summary in float64, in vertex order (deterministic); a non-finite error counts as infinite.
  double sum = 0, sum_ref = 0;
  for (size_t v = 0; v < V; ++v) {
    const double e = std::isfinite(out.error[v]) ? out.error[v] : std::numeric_limits<double>::infinity();
    const double er = std::isfinite(out.reference_error[v]) ? out.reference_error[v]
                                                            : std::numeric_limits<double>::infinity();
    rep.max_error_m = std::max(rep.max_error_m, e);
    rep.max_reference_error_m = std::max(rep.max_reference_error_m, er);
    sum += e;
    sum_ref += er;
    if (out.status[v] == PosingStatus::NotConverged) ++rep.not_converged;
  }
  rep.mean_error_m = sum / double(V);
  rep.mean_reference_error_m = sum_ref / double(V);
  rep.total_seconds = seconds_since(t_total);
  return out;
}

const std::vector<float>& AvatarPoser::cached_weights(ocl::Context& ctx, AvatarModel& model,
                                                      const std::vector<float>& canonical_vertices,
                                                      size_t chunk, PosingReport& report) {
  if (cache_model_ == &model && cache_vertices_ == canonical_vertices) return cache_weights_;
  const auto t0 = std::chrono::steady_clock::now();
  const size_t V = canonical_vertices.size() / 3, J = model.skinning().joints();
  cache_weights_.assign(V * J, 0.0f);
  nn::Tensor x;
  for (size_t begin = 0; begin < V; begin += chunk) {
    const size_t P = std::min(chunk, V - begin);
    x.reshape(ctx, P, 3, 1, "posing cache x_o");
    x.upload(ctx.queue(), std::vector<float>(canonical_vertices.begin() + long(3 * begin),
                                             canonical_vertices.begin() + long(3 * (begin + P))));
    model.skinning().weights(ctx, x).buffer().download(ctx.queue(), cache_weights_.data() + J * begin, J * P);
  }
  cache_model_ = &model;
  cache_vertices_ = canonical_vertices;
  report.weight_cache_fill_seconds +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return cache_weights_;
}

}  // namespace ctrlavatar::geometry
