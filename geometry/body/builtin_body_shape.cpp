#include "geometry/body/builtin_body_shape.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ctrlavatar::geometry {

using V3 = Eigen::Vector3d;

namespace body_shape {

namespace {

// Inigo Quilez's exact signed distance to a round cone (spheres of radius ra at a, rb at b, and
// the cone tangent to both), with a at the origin.
double round_cone(const Eigen::Vector3d& pa, const Eigen::Vector3d& ba, double r1, double r2) {
  const double l2 = ba.squaredNorm();
  const double rr = r1 - r2;
  const double a2 = l2 - rr * rr;
  const double il2 = 1.0 / l2;
  const double y = pa.dot(ba);
  const double z = y - l2;
  const double x2 = (pa * l2 - ba * y).squaredNorm();
  const double y2 = y * y * l2;
  const double z2 = z * z * l2;
  const double k = (rr > 0 ? 1.0 : rr < 0 ? -1.0 : 0.0) * rr * rr * x2;
  if ((z > 0 ? 1.0 : z < 0 ? -1.0 : 0.0) * a2 * z2 > k) return std::sqrt(x2 + z2) * il2 - r2;
  if ((y > 0 ? 1.0 : y < 0 ? -1.0 : 0.0) * a2 * y2 < k) return std::sqrt(x2 + y2) * il2 - r1;
  return (std::sqrt(x2 * a2 * il2) + y * rr) * il2 - r1;
}

// Stretches p - origin along unit u by 1/f (undoing a squash by f).
Eigen::Vector3d unsquash(const Eigen::Vector3d& q, const Eigen::Vector3d& u, double f) {
  return q + (1.0 / f - 1.0) * q.dot(u) * u;
}

}  // namespace

double Primitive::distance(const Eigen::Vector3d& p) const {
  switch (kind) {
    case Kind::RoundCone: {
      const Eigen::Vector3d q = flat < 1.0 ? unsquash(p - a, flat_axis, flat) : Eigen::Vector3d(p - a);
      return flat * round_cone(q, b - a, ra, rb);
    }
    case Kind::Ellipsoid: {
      const Eigen::Vector3d q = axes * (p - a);
      return (q.cwiseQuotient(radii).norm() - 1.0) * radii.minCoeff();
    }
    case Kind::RoundBox: {
      const Eigen::Vector3d q = (axes * (p - a)).cwiseAbs() - radii;
      return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0) - ra;
    }
  }
  return std::numeric_limits<double>::infinity();
}

Eigen::AlignedBox3d Primitive::bounds(double margin) const {
  Eigen::AlignedBox3d box;
  switch (kind) {
    case Kind::RoundCone: {
      // The unsquashed cone grown by margin / flat, squashed back (corners of its box).
      const double m = margin / flat;
      Eigen::AlignedBox3d raw;
      raw.extend(V3::Constant(-(ra + m)));
      raw.extend(V3::Constant(ra + m));
      raw.extend(V3((b - a).array() - (rb + m)));
      raw.extend(V3((b - a).array() + (rb + m)));
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d corner = raw.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c));
        box.extend(a + corner - (1.0 - flat) * corner.dot(flat_axis) * flat_axis);
      }
      return box;
    }
    case Kind::Ellipsoid: {
      const Eigen::Vector3d grown = radii * (1.0 + margin / radii.minCoeff());
      const Eigen::Vector3d half = (axes.transpose().cwiseAbs2() * grown.cwiseAbs2()).cwiseSqrt();
      return Eigen::AlignedBox3d(a - half, a + half);
    }
    case Kind::RoundBox: {
      const Eigen::Vector3d half = axes.transpose().cwiseAbs() * (radii.array() + ra + margin).matrix();
      return Eigen::AlignedBox3d(a - half, a + half);
    }
  }
  return box;
}

}  // namespace body_shape

using body_shape::Part;
using body_shape::Primitive;

namespace {

// SMPL-X joint indices used below (left side; the right side is +15 for the hand, +1 elsewhere).
enum : int {
  kPelvis = 0,
  kLeftHip = 1,
  kSpine1 = 3,
  kLeftKnee = 4,
  kSpine2 = 6,
  kLeftAnkle = 7,
  kSpine3 = 9,
  kLeftFoot = 10,
  kNeck = 12,
  kLeftCollar = 13,
  kHead = 15,
  kLeftShoulder = 16,
  kLeftElbow = 18,
  kLeftWrist = 20,
  kJaw = 22,
  kLeftEye = 23,
  kLeftIndex1 = 25,
  kLeftThumb1 = 37,
  kRightIndex1 = 40
};
constexpr double kMaxBlend = 0.04;    // the widest smooth-union radius used below
constexpr double kCullMargin = 0.15;  // parts farther than this (lower bound) are skipped
constexpr double kCullCell = 0.04;

// Quadratic polynomial smooth minimum: exactly min(a, b) once |a − b| ≥ k, and a convex
// combination of the gradients in between (so it stays 1-Lipschitz).
double smooth_min(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

// Rows: u (along dir), and two perpendicular axes, the second as close to `up` as possible.
Eigen::Matrix3d frame_along(const V3& dir, const V3& up) {
  const V3 u = dir.normalized();
  V3 v = (up - up.dot(u) * u).normalized();
  Eigen::Matrix3d m;
  m.row(0) = u;
  m.row(1) = v;
  m.row(2) = u.cross(v);
  return m;
}

class PartList {
 public:
  std::vector<Part> parts;
  bool mirror = false;  // build the right side from left-side coordinates (x → −x)

  V3 m(const V3& p) const { return mirror ? V3(-p.x(), p.y(), p.z()) : p; }
  Eigen::Matrix3d m(const Eigen::Matrix3d& axes) const {
    Eigen::Matrix3d out = axes;
    if (mirror) out.col(0) *= -1.0;
    return out;
  }

  void cone(const V3& a, const V3& b, double ra, double rb, double blend, const V3& flat_axis = V3::UnitZ(),
            double flat = 1.0) {
    Part part;
    part.primitive.kind = Primitive::Kind::RoundCone;
    part.primitive.a = m(a);
    part.primitive.b = m(b);
    part.primitive.ra = ra;
    part.primitive.rb = rb;
    part.primitive.flat_axis = m(flat_axis).normalized();
    part.primitive.flat = flat;
    part.blend = blend;
    parts.push_back(part);
  }
  void ellipsoid(const V3& c, const V3& radii, double blend,
                 const Eigen::Matrix3d& axes = Eigen::Matrix3d::Identity(), bool subtract = false) {
    Part part;
    part.primitive.kind = Primitive::Kind::Ellipsoid;
    part.primitive.a = m(c);
    part.primitive.radii = radii;
    part.primitive.axes = m(axes);
    part.blend = blend;
    part.subtract = subtract;
    parts.push_back(part);
  }
  void box(const V3& c, const V3& half, double rounding, double blend,
           const Eigen::Matrix3d& axes = Eigen::Matrix3d::Identity()) {
    Part part;
    part.primitive.kind = Primitive::Kind::RoundBox;
    part.primitive.a = m(c);
    part.primitive.radii = half;
    part.primitive.ra = rounding;
    part.primitive.axes = m(axes);
    part.blend = blend;
    parts.push_back(part);
  }
};

// Finger radii at the knuckle, the middle and end joints and the tip (index, middle, pinky,
// ring, thumb: SMPL-X order). About 1.6 cm thick with 6–7 mm between neighbours at the knuckles.
constexpr double kFingerRadii[5][4] = {{0.0082, 0.0075, 0.0069, 0.0062},
                                       {0.0085, 0.0078, 0.0072, 0.0064},
                                       {0.0072, 0.0066, 0.0061, 0.0055},
                                       {0.0080, 0.0074, 0.0068, 0.0061},
                                       {0.0115, 0.0098, 0.0090, 0.0080}};

// One side's limbs (left-side joint indices `o` offsets: `side` 0 left, 1 right).
void add_limbs(PartList& L, const std::vector<V3>& J, const std::vector<V3>& ends, int side) {
  L.mirror = side == 1;
  // Everything below is written in left-side coordinates; right-side joints are mirrored back.
  auto j = [&](int left_index) {
    const int index = side == 0 ? left_index : (left_index >= kLeftIndex1 ? left_index + 15 : left_index + 1);
    return L.m(J[static_cast<size_t>(index)]);
  };
  auto end = [&](int left_index) {
    const int index = side == 0 ? left_index : (left_index >= kLeftIndex1 ? left_index + 15 : left_index + 1);
    return L.m(ends[static_cast<size_t>(index)]);
  };
  const V3 up = V3::UnitY();
  // Shoulder girdle: trapezius from the neck base to the shoulder, and the deltoid.
  const V3 S = j(kLeftShoulder), E = j(kLeftElbow), W = j(kLeftWrist);
  L.cone(V3(0.0, S.y() + 0.01, -0.02), V3(S.x() - 0.03, S.y() + 0.012, -0.008), 0.048, 0.044, 0.035,
         V3::UnitZ(), 0.8);
  L.ellipsoid(S + V3(0.012, 0.0, 0.0), V3(0.062, 0.05, 0.054), 0.03);
  L.ellipsoid(V3(0.066, 1.265, 0.05) + V3(0, S.y() - 1.37, 0), V3(0.07, 0.055, 0.05), 0.03);  // pectoral
  // Arm: upper arm with a biceps, forearm wider across (z) than thick near the wrist.
  L.cone(S, E, 0.045, 0.035, 0.03);
  L.ellipsoid(S + 0.45 * (E - S) + V3(0, 0.004, 0.004), V3(0.085, 0.034, 0.036), 0.02,
              frame_along(E - S, up));
  L.cone(E, W, 0.038, 0.026, 0.015, V3::UnitY(), 0.82);
  L.ellipsoid(E + 0.25 * (W - E), V3(0.075, 0.029, 0.035), 0.02, frame_along(W - E, up));
  // Hand: palm block from the wrist to the knuckle line, thenar eminence, five fingers.
  const V3 index1 = j(kLeftIndex1), pinky1 = j(kLeftIndex1 + 6), middle1 = j(kLeftIndex1 + 3);
  const double width_hi = index1.z() + kFingerRadii[0][0], width_lo = pinky1.z() - kFingerRadii[2][0];
  const double palm_start = W.x() + 0.004, palm_end = std::min(index1.x(), middle1.x());
  const double rounding = 0.0085;
  L.box(V3(0.5 * (palm_start + palm_end), W.y() - 0.002, 0.5 * (width_hi + width_lo)),
        V3(0.5 * (palm_end - palm_start) - rounding * 0.5, 0.0125 - rounding,
           0.5 * (width_hi - width_lo) - rounding),
        rounding, 0.015);
  const V3 thumb1 = j(kLeftThumb1);
  L.ellipsoid(thumb1 + V3(0.003, 0.001, -0.004), V3(0.028, 0.012, 0.016), 0.01,
              frame_along(j(kLeftThumb1 + 1) - thumb1, up));
  for (int f = 0; f < 5; ++f) {
    const int base = kLeftIndex1 + 3 * f;
    const V3 p1 = j(base), p2 = j(base + 1), p3 = j(base + 2), tip = end(base + 2);
    const double* r = kFingerRadii[f];
    L.cone(p1, p2, r[0], r[1], f == 4 ? 0.01 : 0.005);
    L.cone(p2, p3, r[1], r[2], 0.002);
    L.cone(p3, tip, r[2], r[3], 0.002);
  }
  // Leg: thigh with the quadriceps, knee, shank with the calf.
  const V3 H = j(kLeftHip), K = j(kLeftKnee), A = j(kLeftAnkle), B = j(kLeftFoot);
  L.cone(H + V3(-0.004, 0.02, -0.005), K, 0.076, 0.056, 0.03);
  L.ellipsoid(H + 0.42 * (K - H) + V3(0.0, 0, 0.012), V3(0.076, 0.17, 0.074), 0.03);
  L.ellipsoid(K + V3(0, 0, 0.012), V3(0.05, 0.055, 0.05), 0.02);
  L.cone(K, A, 0.052, 0.034, 0.02);
  L.ellipsoid(K + 0.33 * (A - K) + V3(0, 0, -0.02), V3(0.046, 0.11, 0.048), 0.03);
  L.ellipsoid(A, V3(0.036, 0.03, 0.034), 0.012);  // malleoli
  // Foot: heel, the forefoot block, the instep and a row of toes; flat soles come from the
  // y ≥ 0 cut in evaluate().
  const V3 forward = V3(B.x() - A.x(), 0, B.z() - A.z()).normalized();
  const Eigen::Matrix3d foot_axes =
      frame_along(V3(forward.z(), 0, -forward.x()), up);  // rows: lateral, up, forward
  L.ellipsoid(V3(A.x(), 0.03, A.z() - 0.022), V3(0.031, 0.036, 0.038), 0.015);
  L.box(V3(A.x() + 0.003, 0.025, 0.5 * (A.z() - 0.03 + B.z() + 0.015)),
        V3(0.03, 0.01, 0.5 * (B.z() + 0.015 - A.z() + 0.03) - 0.013), 0.016, 0.025, foot_axes);
  L.cone(A + V3(0, 0.005, 0.005), V3(B.x(), 0.035, B.z() - 0.03), 0.036, 0.024, 0.02);
  const double yaw = 0.3;  // the little toes end short of the big toe
  const Eigen::Matrix3d toe_axes = frame_along(V3(std::cos(yaw), 0, -std::sin(yaw)), up);
  L.box(V3(B.x() + 0.006, 0.016, B.z() + 0.045), V3(0.026, 0.002, 0.016), 0.012, 0.012, toe_axes);
  L.mirror = false;
}

}  // namespace

std::vector<V3> builtin_bone_ends(const std::vector<V3>& J) {
  if (J.size() != 55) throw std::invalid_argument("builtin_bone_ends: 55 SMPL-X joint positions expected");
  std::vector<V3> e(55);
  const int main_child[55] = {kSpine1,
                              kLeftKnee,
                              kLeftKnee + 1,
                              kSpine2,
                              kLeftAnkle,
                              kLeftAnkle + 1,
                              kSpine3,
                              kLeftFoot,
                              kLeftFoot + 1,
                              kNeck,
                              -1,
                              -1,
                              kHead,
                              kLeftShoulder,
                              kLeftShoulder + 1,
                              -1,
                              kLeftElbow,
                              kLeftElbow + 1,
                              kLeftWrist,
                              kLeftWrist + 1,
                              kLeftIndex1 + 3,
                              kRightIndex1 + 3,
                              -1,
                              -1,
                              -1};
  for (int i = 0; i < 25; ++i)
    if (main_child[i] >= 0) e[static_cast<size_t>(i)] = J[static_cast<size_t>(main_child[i])];
  for (int side = 0; side < 2; ++side) {  // toes: 8 cm ahead of the ball of the foot
    const V3 a = J[static_cast<size_t>(kLeftAnkle + side)], b = J[static_cast<size_t>(kLeftFoot + side)];
    e[static_cast<size_t>(kLeftFoot + side)] =
        b + 0.08 * V3(b.x() - a.x(), 0, b.z() - a.z()).normalized() + V3(0, 0.005, 0);
  }
  e[kHead] = J[kHead] + V3(0, 0.15, -0.01);  // the crown
  e[kJaw] = J[kJaw] + V3(0, -0.018, 0.03);   // the chin
  for (int eye = kLeftEye; eye <= kLeftEye + 1; ++eye)
    e[static_cast<size_t>(eye)] = J[static_cast<size_t>(eye)] + V3(0, 0, 0.012);
  for (int first = 25; first < 55; first += 3) {
    e[static_cast<size_t>(first)] = J[static_cast<size_t>(first + 1)];
    e[static_cast<size_t>(first + 1)] = J[static_cast<size_t>(first + 2)];
    const bool thumb = (first - 25) % 15 == 12;
    e[static_cast<size_t>(first + 2)] =
        J[static_cast<size_t>(first + 2)] +
        (thumb ? 0.8 : 0.75) * (J[static_cast<size_t>(first + 2)] - J[static_cast<size_t>(first + 1)]);
  }
  return e;
}

BuiltinBodyField::BuiltinBodyField(const std::vector<V3>& J) {
  const std::vector<V3> ends = builtin_bone_ends(J);
  PartList L;
  auto ty = [&](double y) { return J[kPelvis].y() + (y - 0.90) * (J[kNeck].y() - J[kPelvis].y()) / 0.52; };
  // Trunk: hips, abdomen, chest and the upper chest, each wider (x) than deep (z).
  L.cone(V3(0, ty(0.86), -0.005), V3(0, ty(0.96), -0.005), 0.145, 0.148, kMaxBlend, V3::UnitZ(), 0.74);
  L.cone(V3(0, ty(0.96), -0.005), V3(0, ty(1.09), 0.0), 0.148, 0.118, 0.03, V3::UnitZ(), 0.70);
  L.cone(V3(0, ty(1.10), 0.0), V3(0, ty(1.29), 0.0), 0.118, 0.165, 0.03, V3::UnitZ(), 0.68);
  L.cone(V3(0, ty(1.29), -0.005), V3(0, ty(1.36), -0.015), 0.162, 0.11, 0.03, V3::UnitZ(), 0.60);
  for (int side = 0; side < 2; ++side) {  // buttocks
    const double s = side == 0 ? 1.0 : -1.0;
    L.ellipsoid(V3(s * 0.068, ty(0.85), -0.055), V3(0.085, 0.09, 0.07), 0.03);
  }
  for (int side = 0; side < 2; ++side) add_limbs(L, J, ends, side);
  // Neck and head: cranium, mid-face, jaw and chin, cheekbones, nose, eye sockets and eyeballs,
  // brow ridges, lips, ears. Offsets are from the head joint (1.53 m in the rest skeleton).
  const V3 h = J[kHead] - V3(0, 1.53, 0.01);
  L.cone(V3(0, J[kNeck].y() - 0.06, -0.02), V3(0, J[kHead].y(), 0.0), 0.058, 0.052, 0.025);
  L.ellipsoid(h + V3(0, 1.605, -0.005), V3(0.076, 0.097, 0.098), 0.02);
  L.ellipsoid(h + V3(0, 1.56, 0.04), V3(0.066, 0.06, 0.062), 0.02);
  L.ellipsoid(h + V3(0, 1.505, 0.035), V3(0.056, 0.04, 0.052), 0.02);
  L.ellipsoid(h + V3(0, 1.478, 0.072), V3(0.02, 0.016, 0.014), 0.012);
  for (double s : {1.0, -1.0}) L.ellipsoid(h + V3(s * 0.045, 1.563, 0.062), V3(0.022, 0.014, 0.02), 0.015);
  L.cone(h + V3(0, 1.582, 0.095), h + V3(0, 1.541, 0.112), 0.0075, 0.0095, 0.01);
  L.ellipsoid(h + V3(0, 1.540, 0.101), V3(0.016, 0.009, 0.011), 0.006);
  for (int eye = kLeftEye; eye <= kLeftEye + 1; ++eye) {
    const V3 c = J[static_cast<size_t>(eye)];
    L.ellipsoid(c + V3(0, 0.002, 0.018), V3(0.016, 0.016, 0.016), 0.008, Eigen::Matrix3d::Identity(), true);
    L.ellipsoid(c, V3::Constant(0.0118), 0.002);
  }
  for (double s : {1.0, -1.0})
    L.cone(h + V3(s * 0.012, 1.597, 0.094), h + V3(s * 0.052, 1.600, 0.080), 0.009, 0.007, 0.01);
  L.ellipsoid(h + V3(0, 1.514, 0.086), V3(0.024, 0.0065, 0.009), 0.004);
  L.ellipsoid(h + V3(0, 1.503, 0.084), V3(0.021, 0.0065, 0.009), 0.004);
  for (double s : {1.0, -1.0}) L.ellipsoid(h + V3(s * 0.077, 1.575, -0.008), V3(0.014, 0.03, 0.019), 0.006);
  parts_ = std::move(L.parts);
  if (parts_.size() > std::numeric_limits<uint16_t>::max())
    throw std::logic_error("BuiltinBodyField: too many parts");

  far_value_ = kCullMargin - 2.0 * kMaxBlend;
  bounds_ = Eigen::AlignedBox3d();
  for (const Part& p : parts_) bounds_.extend(p.primitive.bounds(far_value_));
  bounds_.min().y() = std::max(bounds_.min().y(), -far_value_);  // the sole cut
  // Culling grid over the bounds.
  grid_cell_ = kCullCell;
  grid_origin_ = bounds_.min();
  grid_size_ = ((bounds_.max() - bounds_.min()) / grid_cell_).array().ceil().cast<int>().max(1);
  const size_t cells = static_cast<size_t>(grid_size_.prod());
  std::vector<std::vector<uint16_t>> lists(cells);
  for (size_t i = 0; i < parts_.size(); ++i) {
    const Eigen::AlignedBox3d b = parts_[i].primitive.bounds(kCullMargin);
    const Eigen::Vector3i lo = ((b.min() - grid_origin_) / grid_cell_).array().floor().cast<int>().max(0);
    const Eigen::Vector3i hi =
        ((b.max() - grid_origin_) / grid_cell_).array().floor().cast<int>().min(grid_size_.array() - 1);
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x)
          lists[static_cast<size_t>((z * grid_size_.y() + y) * grid_size_.x() + x)].push_back(
              static_cast<uint16_t>(i));
  }
  cell_offsets_.assign(cells + 1, 0);
  for (size_t c = 0; c < cells; ++c)
    cell_offsets_[c + 1] = cell_offsets_[c] + static_cast<uint32_t>(lists[c].size());
  cell_parts_.reserve(cell_offsets_.back());
  for (const auto& l : lists) cell_parts_.insert(cell_parts_.end(), l.begin(), l.end());
}

double BuiltinBodyField::value(const V3& p) const {
  const Eigen::Vector3i c = ((p - grid_origin_) / grid_cell_).array().floor().cast<int>();
  double acc = far_value_;
  if ((c.array() >= 0).all() && (c.array() < grid_size_.array()).all()) {
    const size_t cell = static_cast<size_t>((c.z() * grid_size_.y() + c.y()) * grid_size_.x() + c.x());
    acc = std::numeric_limits<double>::infinity();
    for (uint32_t k = cell_offsets_[cell]; k < cell_offsets_[cell + 1]; ++k) {
      const Part& part = parts_[cell_parts_[k]];
      const double d = part.primitive.distance(p);
      if (part.subtract) {
        acc = -smooth_min(-acc, d, part.blend);
      } else {
        acc = std::isinf(acc) ? d : smooth_min(acc, d, part.blend);
      }
    }
    if (std::isinf(acc)) acc = far_value_;
  }
  acc = std::max(acc, -p.y());  // flat soles: nothing below the floor
  return std::clamp(acc, -far_value_, far_value_);
}

void BuiltinBodyField::evaluate(const double* xyz, size_t count, double* values) const {
  for (size_t i = 0; i < count; ++i) values[i] = value(V3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]));
}

}  // namespace ctrlavatar::geometry
