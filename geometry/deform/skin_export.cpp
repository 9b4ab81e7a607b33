// Top-4 influences and corrective morph compression. See skin_export.hpp for the math.
#include "geometry/deform/skin_export.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace ctrlavatar::geometry {

TopInfluences top_influences(const SkinningWeights& w) {
  const size_t nv = w.vertex_count();
  TopInfluences out;
  out.joints = JointIndices4::Zero(static_cast<Eigen::Index>(nv), 4);
  out.weights = JointWeights4::Zero(static_cast<Eigen::Index>(nv), 4);
  std::vector<std::pair<double, int32_t>> list;
  for (size_t v = 0; v < nv; ++v) {
    list.clear();
    for (uint32_t i = w.offsets[v]; i < w.offsets[v + 1]; ++i) {
      if (w.weights[i] < 0.0)
        throw std::invalid_argument("top_influences: vertex " + std::to_string(v) + " has a negative weight");
      if (w.weights[i] > 0.0) list.emplace_back(w.weights[i], w.joints[i]);
    }
    // Largest first; equal weights by lower joint index, so the choice never depends on storage order.
    std::sort(list.begin(), list.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    const size_t keep = std::min<size_t>(4, list.size());
    double sum = 0.0;
    for (size_t i = 0; i < keep; ++i) sum += list[i].first;
    if (!(sum > 0.0))
      throw std::invalid_argument("top_influences: vertex " + std::to_string(v) + " has no positive weight");
    const auto vi = static_cast<Eigen::Index>(v);
    for (size_t i = 0; i < 4; ++i) {
      out.joints(vi, static_cast<Eigen::Index>(i)) = list[std::min(i, keep - 1)].second;
      out.weights(vi, static_cast<Eigen::Index>(i)) = i < keep ? list[i].first / sum : 0.0;
    }
  }
  return out;
}

SkinningWeights to_skinning_weights(const TopInfluences& top) {
  SkinningWeights s;
  for (Eigen::Index v = 0; v < top.joints.rows(); ++v) {
    for (int i = 0; i < 4; ++i)
      if (top.weights(v, i) > 0.0) {
        s.joints.push_back(top.joints(v, i));
        s.weights.push_back(top.weights(v, i));
      }
    s.offsets.push_back(static_cast<uint32_t>(s.joints.size()));
  }
  return s;
}

Eigen::VectorXd MorphLevel::offsets(size_t frame) const {
  if (targets.cols() == 0) return Eigen::VectorXd::Zero(targets.rows());
  return targets * weights.row(static_cast<Eigen::Index>(frame)).transpose();
}

namespace {

// Per-vertex distance |d − d̂| over every frame and vertex: mean and max.
void measure(const Eigen::MatrixXd& offsets, MorphLevel& level) {
  const Eigen::Index nf = offsets.rows(), nv = offsets.cols() / 3;
  double sum = 0.0, worst = 0.0;
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::VectorXd r = offsets.row(f).transpose() - level.offsets(static_cast<size_t>(f));
    for (Eigen::Index v = 0; v < nv; ++v) {
      const double d = r.segment<3>(3 * v).norm();
      sum += d;
      worst = std::max(worst, d);
    }
  }
  level.mean_error = sum / static_cast<double>(nf * nv);
  level.max_error = worst;
}

}  // namespace

namespace {

// Box-constrained alternating least squares on W (F × K, entries in [0, 1]) with the targets
// eliminated: T(W) = (WᵀW)⁻¹ Wᵀ D is the least-squares optimum for fixed W, and with the Gram
// matrix G = D Dᵀ everything the W-step needs is F × F sized:
//   T Tᵀ = A Wᵀ G W A,   T D ᵀ = A Wᵀ G,   A = (WᵀW + εI)⁻¹
// The W-step is a per-frame convex QP min ||d_f − Tᵀ w||² over the box, solved by projected
// coordinate descent from the current w (never increasing the error), so the error never rises.
Eigen::MatrixXd refine_weights(const Eigen::MatrixXd& gram, Eigen::MatrixXd w, size_t iterations) {
  const Eigen::Index nf = w.rows(), nk = w.cols();
  for (size_t it = 0; it < iterations; ++it) {
    Eigen::MatrixXd wtw = w.transpose() * w;
    wtw.diagonal().array() += 1e-12 * std::max(1.0, wtw.trace());
    const Eigen::MatrixXd a = wtw.ldlt().solve(Eigen::MatrixXd::Identity(nk, nk));
    const Eigen::MatrixXd wg = w.transpose() * gram;  // K × F
    const Eigen::MatrixXd h = a * wg * w * a;         // T Tᵀ
    const Eigen::MatrixXd g = a * wg;                 // T Dᵀ: column f is T d_f
    double change = 0.0;
    for (Eigen::Index f = 0; f < nf; ++f)
      for (int sweep = 0; sweep < 3; ++sweep)
        for (Eigen::Index k = 0; k < nk; ++k) {
          if (!(h(k, k) > 0.0)) continue;
          const double grad = g(k, f) - h.row(k).dot(w.row(f));
          const double next = std::clamp(w(f, k) + grad / h(k, k), 0.0, 1.0);
          change = std::max(change, std::abs(next - w(f, k)));
          w(f, k) = next;
        }
    if (change < 1e-12) break;
  }
  return w;
}

}  // namespace

MorphCompression compress_morphs(const Eigen::MatrixXd& offsets, const MorphCompressionOptions& options) {
  if (offsets.rows() == 0 || offsets.cols() == 0 || offsets.cols() % 3)
    throw std::invalid_argument("compress_morphs: offsets must be frames × 3V, not " +
                                std::to_string(offsets.rows()) + " × " + std::to_string(offsets.cols()));
  if (!offsets.allFinite()) throw std::invalid_argument("compress_morphs: offsets are not finite");
  if (options.max_targets > 8)
    throw std::invalid_argument("compress_morphs: at most 8 targets (players blend no more)");
  const Eigen::Index nf = offsets.rows(), n3 = offsets.cols();
  const Eigen::MatrixXd gram = offsets * offsets.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  // Eigen returns ascending eigenvalues: component i is column nf − 1 − i.
  const double top = std::max(0.0, eig.eigenvalues()(nf - 1));
  constexpr double kNegligible = 1e-7;  // metres: a target side that moves nothing by more is dropped

  // The ± pair targets of the leading components, in order, up to the budget.
  Eigen::MatrixXd pair_w(nf, 0);
  std::vector<std::string> pair_names;
  std::vector<size_t> pair_component;
  for (Eigen::Index i = 0; i < nf && static_cast<size_t>(pair_w.cols()) < options.max_targets; ++i) {
    const double lambda = eig.eigenvalues()(nf - 1 - i);
    if (!(lambda > 1e-24 * top) || top == 0.0) break;  // rank exhausted
    Eigen::VectorXd u = eig.eigenvectors().col(nf - 1 - i);
    // A fixed sign (largest |u_f| positive) so the output never depends on the solver's choice.
    Eigen::Index arg = 0;
    u.cwiseAbs().maxCoeff(&arg);
    if (u(arg) < 0) u = -u;
    const double bmax = (offsets.transpose() * u).cwiseAbs().maxCoeff();
    for (const auto& [c, suffix] : {std::pair<double, const char*>{u.maxCoeff(), "_pos"},
                                    std::pair<double, const char*>{u.minCoeff(), "_neg"}}) {
      if (!(std::abs(c) * bmax > kNegligible) || static_cast<size_t>(pair_w.cols()) >= options.max_targets)
        continue;
      pair_w.conservativeResize(Eigen::NoChange, pair_w.cols() + 1);
      for (Eigen::Index f = 0; f < nf; ++f)
        pair_w(f, pair_w.cols() - 1) = std::clamp(std::max(0.0, u(f) / c), 0.0, 1.0);
      pair_names.push_back("corrective_" + std::to_string(i) + suffix);
      pair_component.push_back(static_cast<size_t>(i + 1));
    }
  }

  MorphCompression out;
  MorphLevel none;
  none.targets.resize(n3, 0);
  none.weights.resize(nf, 0);
  measure(offsets, none);
  out.levels.push_back(none);
  for (Eigen::Index k = 1; k <= pair_w.cols(); ++k) {
    MorphLevel level;
    level.components = pair_component[static_cast<size_t>(k - 1)];
    level.names.assign(pair_names.begin(), pair_names.begin() + k);
    level.weights = refine_weights(gram, pair_w.leftCols(k), options.refine_iterations);
    Eigen::MatrixXd wtw = level.weights.transpose() * level.weights;
    wtw.diagonal().array() += 1e-12 * std::max(1.0, wtw.trace());
    level.targets = (wtw.ldlt().solve(level.weights.transpose() * offsets)).transpose();  // (3V) × K
    measure(offsets, level);
    out.levels.push_back(std::move(level));
  }
  out.chosen = out.levels.size() - 1;
  for (size_t l = 0; l < out.levels.size(); ++l)
    if (out.levels[l].mean_error <= options.mean_tolerance &&
        out.levels[l].max_error <= options.max_tolerance) {
      out.chosen = l;
      out.met_tolerance = true;
      break;
    }
  return out;
}

}  // namespace ctrlavatar::geometry
