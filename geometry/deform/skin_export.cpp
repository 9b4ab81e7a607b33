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
      if (w.weights[i] < 0.0) throw std::invalid_argument("top_influences: vertex " + std::to_string(v) + " has a negative weight");
      if (w.weights[i] > 0.0) list.emplace_back(w.weights[i], w.joints[i]);
    }
    // Largest first; equal weights by lower joint index, so the choice never depends on storage order.
    std::sort(list.begin(), list.end(), [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    const size_t keep = std::min<size_t>(4, list.size());
    double sum = 0.0;
    for (size_t i = 0; i < keep; ++i) sum += list[i].first;
    if (!(sum > 0.0)) throw std::invalid_argument("top_influences: vertex " + std::to_string(v) + " has no positive weight");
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

MorphCompression compress_morphs(const Eigen::MatrixXd& offsets, const MorphCompressionOptions& options) {
  if (offsets.rows() == 0 || offsets.cols() == 0 || offsets.cols() % 3)
    throw std::invalid_argument("compress_morphs: offsets must be frames × 3V, not " + std::to_string(offsets.rows()) + " × " + std::to_string(offsets.cols()));
  if (!offsets.allFinite()) throw std::invalid_argument("compress_morphs: offsets are not finite");
  if (options.max_targets > 8) throw std::invalid_argument("compress_morphs: at most 8 targets (players blend no more)");
  const Eigen::Index nf = offsets.rows(), n3 = offsets.cols();
  const Eigen::MatrixXd gram = offsets * offsets.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  // Eigen returns ascending eigenvalues: component i is column nf − 1 − i.
  const double top = std::max(0.0, eig.eigenvalues()(nf - 1));
  constexpr double kNegligible = 1e-7;  // metres: a target side that moves nothing by more is dropped

  MorphCompression out;
  MorphLevel level;
  level.targets.resize(n3, 0);
  level.weights.resize(nf, 0);
  measure(offsets, level);
  out.levels.push_back(level);
  for (Eigen::Index i = 0; i < nf; ++i) {
    const double lambda = eig.eigenvalues()(nf - 1 - i);
    if (!(lambda > 1e-24 * top) || top == 0.0) break;  // rank exhausted
    Eigen::VectorXd u = eig.eigenvectors().col(nf - 1 - i);
    // A fixed sign (largest |u_f| positive) so the output never depends on the solver's choice.
    Eigen::Index arg = 0;
    u.cwiseAbs().maxCoeff(&arg);
    if (u(arg) < 0) u = -u;
    const Eigen::VectorXd b = offsets.transpose() * u;
    const double bmax = b.cwiseAbs().maxCoeff();
    std::vector<std::pair<double, std::string>> sides;
    if (u.maxCoeff() * bmax > kNegligible) sides.emplace_back(u.maxCoeff(), "_pos");
    if (-u.minCoeff() * bmax > kNegligible) sides.emplace_back(u.minCoeff(), "_neg");
    if (level.target_count() + sides.size() > options.max_targets) break;
    MorphLevel next = level;
    next.components = static_cast<size_t>(i + 1);
    for (const auto& [c, suffix] : sides) {
      const Eigen::Index k = next.targets.cols();
      next.targets.conservativeResize(Eigen::NoChange, k + 1);
      next.weights.conservativeResize(Eigen::NoChange, k + 1);
      next.targets.col(k) = c * b;
      for (Eigen::Index f = 0; f < nf; ++f) next.weights(f, k) = std::clamp(std::max(0.0, u(f) / c), 0.0, 1.0);
      next.names.push_back("corrective_" + std::to_string(i) + suffix);
    }
    measure(offsets, next);
    out.levels.push_back(next);
    level = std::move(next);
  }
  out.chosen = out.levels.size() - 1;
  for (size_t l = 0; l < out.levels.size(); ++l)
    if (out.levels[l].mean_error <= options.mean_tolerance && out.levels[l].max_error <= options.max_tolerance) {
      out.chosen = l;
      out.met_tolerance = true;
      break;
    }
  return out;
}

}  // namespace ctrlavatar::geometry
