// The canonical mesh's hands from the body model. See body_hands.hpp.
#include "geometry/avatar/body_hands.hpp"

#include <algorithm>
#include <stdexcept>

#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/winding_number.hpp"

namespace ctrlavatar::geometry {
namespace {

// × the hand's length: the blend along the axis, and the fade beyond the hand's vertex box.
constexpr double kBlendStart = 0.10, kBlendEnd = 0.25, kFadeStart = 0.15, kFadeEnd = 0.25;
constexpr double kOnSurface = 1e-4;  // metres: ∇d from the closest face within this

double smoothstep(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return s * s * (3 - 2 * s);
}
double smoothstep_slope(double s) { return s <= 0 || s >= 1 ? 0.0 : 6 * s * (1 - s); }

}  // namespace

// α = along(t) · Π_a fade(o_a): t the distance past the wrist along u, o_a how far x lies outside
// the hand's vertex box on axis a.
double HandRegion::blend(const Eigen::Vector3d& x) const { return blend_and_gradient(x, nullptr); }

Eigen::Vector3d HandRegion::blend_gradient(const Eigen::Vector3d& x) const {
  Eigen::Vector3d g;
  blend_and_gradient(x, &g);
  return g;
}

double HandRegion::blend_and_gradient(const Eigen::Vector3d& x, Eigen::Vector3d* gradient) const {
  if (gradient) gradient->setZero();
  if ((x.array() <= lower.array()).any() || (x.array() >= upper.array()).any()) return 0;
  const double span = (kBlendEnd - kBlendStart) * length, fade = (kFadeEnd - kFadeStart) * length;
  const double s = ((x - wrist).dot(axis) - kBlendStart * length) / span;
  const double along = smoothstep(s);
  if (along == 0) return 0;
  double factor[3], slope[3];  // the fade per axis and its derivative in x_a
  for (int a = 0; a < 3; ++a) {
    const double below = hand_lower(a) - x(a), above = x(a) - hand_upper(a);
    const double outside = std::max({0.0, below, above});
    const double r = (outside - kFadeStart * length) / fade;
    factor[a] = 1 - smoothstep(r);
    slope[a] = outside == 0 ? 0.0 : -smoothstep_slope(r) / fade * (above > below ? 1.0 : -1.0);
  }
  const double box = factor[0] * factor[1] * factor[2];
  if (gradient) {
    *gradient = (smoothstep_slope(s) / span * box) * axis;
    for (int a = 0; a < 3; ++a) {
      double others = along;
      for (int b = 0; b < 3; ++b)
        if (b != a) others *= factor[b];
      (*gradient)(a) += others * slope[a];
    }
  }
  return along * box;
}

std::array<HandRegion, 2> body_hand_regions(const CanonicalBody& body) {
  const auto& parts = body.shaped.part_labels;
  if (parts.size() != body.shaped.vertex_count())
    throw std::invalid_argument("body hands: the body has no part label per vertex");
  std::array<HandRegion, 2> out;
  const char* sides[] = {"left", "right"};
  for (int h = 0; h < 2; ++h) {
    HandRegion& r = out[size_t(h)];
    r.side = sides[h];
    try {
      r.wrist = body.canonical_joint(r.side + "_wrist");
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("body hands: ") + e.what());
    }
    const BodyPart part = h == 0 ? BodyPart::LeftHand : BodyPart::RightHand;
    std::vector<Eigen::Vector3d> hand;
    for (size_t v = 0; v < parts.size(); ++v)
      if (parts[v] == part)
        hand.emplace_back(body.canonical_vertices[3 * v], body.canonical_vertices[3 * v + 1],
                          body.canonical_vertices[3 * v + 2]);
    if (hand.size() < 4)
      throw std::invalid_argument("body hands: the body's " + r.side + " hand has " +
                                  std::to_string(hand.size()) + " vertices");
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    r.lower = Eigen::Vector3d::Constant(1e30);
    r.upper = Eigen::Vector3d::Constant(-1e30);
    for (const auto& p : hand) {
      centroid += p;
      r.lower = r.lower.cwiseMin(p);
      r.upper = r.upper.cwiseMax(p);
    }
    centroid /= double(hand.size());
    if ((centroid - r.wrist).norm() < 1e-6)
      throw std::invalid_argument("body hands: the " + r.side + " hand's centroid is at its wrist");
    r.axis = (centroid - r.wrist).normalized();
    for (const auto& p : hand) r.length = std::max(r.length, (p - r.wrist).dot(r.axis));
    if (r.length <= 0)
      throw std::invalid_argument("body hands: the " + r.side + " hand does not extend past its wrist");
    r.hand_lower = r.lower;
    r.hand_upper = r.upper;
    r.lower.array() -= kFadeEnd * r.length;
    r.upper.array() += kFadeEnd * r.length;
  }
  return out;
}

// The canonical body for d(x): the exact distance on the host, the sign on the device.
struct BodyHandsField::Body {
  Body(ocl::Context& ctx, TriangleMesh m)
      : mesh(std::move(m)), tree(mesh_vertices(mesh), mesh_triangles(mesh)), winding(ctx, mesh) {}
  TriangleMesh mesh;
  TriangleTree tree;
  WindingNumbers winding;

  // Signed distances (positive inside) at the points, and their gradients when asked.
  void signed_distance(const std::vector<Eigen::Vector3d>& x, std::vector<double>& d,
                       std::vector<Eigen::Vector3d>* gradient) {
    std::vector<float> q(3 * x.size());
    for (size_t i = 0; i < x.size(); ++i)
      for (int a = 0; a < 3; ++a) q[3 * i + size_t(a)] = float(x[i](a));
    const std::vector<float> w = winding.evaluate(q);
    d.resize(x.size());
    if (gradient) gradient->resize(x.size());
    for (size_t i = 0; i < x.size(); ++i) {
      int triangle = -1;
      Eigen::Vector3d c;
      const double distance = tree.closest(x[i], triangle, c);
      const double sign = w[i] > 0.5f ? 1.0 : -1.0;
      d[i] = sign * distance;
      if (!gradient) continue;
      if (distance > kOnSurface) {
        (*gradient)[i] = sign * (x[i] - c) / distance;
      } else {
        const auto& t = tree.triangles();
        const Eigen::Vector3d a = tree.vertices().row(t(triangle, 0)).transpose(),
                              b = tree.vertices().row(t(triangle, 1)).transpose(),
                              e = tree.vertices().row(t(triangle, 2)).transpose();
        (*gradient)[i] = -(b - a).cross(e - a).normalized();  // into the body
      }
    }
  }
};

BodyHandsField::BodyHandsField(ocl::Context& ctx, GridField& inner, const CanonicalBody& body,
                               double logits_per_metre)
    : WrappedField(inner),
      hands_(body_hand_regions(body)),
      k_(logits_per_metre),
      body_(std::make_unique<Body>(ctx, body.canonical_mesh())) {
  if (!(k_ > 0)) throw std::invalid_argument("body hands: logits per metre must be positive");
}

BodyHandsField::~BodyHandsField() = default;

double hands_blend(const std::array<HandRegion, 2>& hands, const Eigen::Vector3d& x) {
  return std::max(hands[0].blend(x), hands[1].blend(x));
}

double BodyHandsField::blend(const Eigen::Vector3d& x) const { return hands_blend(hands_, x); }

void BodyHandsField::values(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* values,
                            AllocationLog& log) {
  inner_.values(ctx, xyz, n, capacity, values, log);
  std::vector<size_t> at;
  std::vector<Eigen::Vector3d> x;
  std::vector<double> alpha;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    const double a = blend(p);
    if (a <= 0) continue;
    at.push_back(i);
    x.push_back(p);
    alpha.push_back(a);
  }
  if (at.empty()) return;
  blended_ += at.size();
  std::vector<double> d;
  body_->signed_distance(x, d, nullptr);
  for (size_t k = 0; k < at.size(); ++k)
    values[at[k]] = float((1 - alpha[k]) * double(values[at[k]]) + alpha[k] * k_ * d[k]);
}

void BodyHandsField::gradients(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity,
                               float* gradients, AllocationLog& log) {
  inner_.gradients(ctx, xyz, n, capacity, gradients, log);
  std::vector<size_t> at;
  std::vector<Eigen::Vector3d> x;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    if (blend(p) > 0) at.push_back(i), x.push_back(p);
  }
  if (at.empty()) return;
  // f_net itself is needed where α changes (the (k d − f_net) ∇α term).
  std::vector<float> packed(3 * at.size()), f_net(at.size());
  for (size_t k = 0; k < at.size(); ++k) std::copy_n(xyz + 3 * at[k], 3, &packed[3 * k]);
  for (size_t first = 0; first < at.size(); first += capacity) {
    const size_t m = std::min(capacity, at.size() - first);
    inner_.values(ctx, &packed[3 * first], m, capacity, &f_net[first], log);
  }
  std::vector<double> d;
  std::vector<Eigen::Vector3d> grad_d;
  body_->signed_distance(x, d, &grad_d);
  for (size_t k = 0; k < at.size(); ++k) {
    const HandRegion& h = hands_[0].blend(x[k]) >= hands_[1].blend(x[k]) ? hands_[0] : hands_[1];
    const double a = h.blend(x[k]);
    float* g = gradients + 3 * at[k];
    const Eigen::Vector3d grad_net(g[0], g[1], g[2]);
    const Eigen::Vector3d out =
        (1 - a) * grad_net + a * k_ * grad_d[k] + (k_ * d[k] - double(f_net[k])) * h.blend_gradient(x[k]);
    for (int c = 0; c < 3; ++c) g[c] = float(out(c));
  }
}

}  // namespace ctrlavatar::geometry
