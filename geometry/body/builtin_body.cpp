#include "geometry/body/builtin_body.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "geometry/body/builtin_body_shape.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/mesh/isosurface.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/mesh/mesh_decimation.hpp"
#include "geometry/mesh/mesh_relaxation.hpp"
#include "geometry/body/part_labels.hpp"

namespace ctrlavatar::geometry {

namespace {

using V3 = Eigen::Vector3d;

// Isosurface grid: fine enough to keep the 6–7 mm finger gaps open (checked by the test; 3 and
// 4 mm pass too), coarse enough that decimation, the slow step and linear in its input (~300k
// vertices here, 470k at 4 mm, 840k at 3 mm), stays affordable.
constexpr double kCellSize = 0.005;
constexpr size_t kTargetVertices = 20000;  // after decimation
constexpr int kWeightDiffusion = 8;        // Laplacian smoothing passes over the skinning weights
constexpr size_t kMaxInfluences = 8;

enum : int { kJaw = 22, kLeftEye = 23, kRightEye = 24, kHead = 15, kLeftWrist = 20, kRightWrist = 21 };

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// Bone radii (m) at each joint's end of its bone and at the far end: the girth the body has
// around that bone, so that distances to bones of very different thickness compare fairly.
struct BoneRadii {
  double start, end;
};
std::array<BoneRadii, 55> bone_radii() {
  std::array<BoneRadii, 55> r{};
  const auto both = [&](int left, BoneRadii v) {
    r[static_cast<size_t>(left)] = v;
    r[static_cast<size_t>(left + 1)] = v;
  };
  r[0] = {0.14, 0.135};    // pelvis → spine1
  both(1, {0.085, 0.05});  // hips
  r[3] = {0.135, 0.13};
  both(4, {0.05, 0.035});  // knees → ankles
  r[6] = {0.13, 0.14};
  both(7, {0.05, 0.025});  // ankles (heel included) → balls
  r[9] = {0.14, 0.055};    // spine3 → neck
  both(10, {0.025, 0.015});
  r[12] = {0.055, 0.055};   // neck → head
  both(13, {0.05, 0.045});  // collars
  r[15] = {0.085, 0.06};    // head → crown
  both(16, {0.045, 0.035});
  both(18, {0.035, 0.026});
  both(20, {0.03, 0.03});          // wrist → palm
  r[22] = r[23] = r[24] = {0, 0};  // jaw and eyes: assigned by masks, not by distance
  const double finger[5][4] = {{0.0082, 0.0075, 0.0069, 0.0062},
                               {0.0085, 0.0078, 0.0072, 0.0064},
                               {0.0072, 0.0066, 0.0061, 0.0055},
                               {0.0080, 0.0074, 0.0068, 0.0061},
                               {0.012, 0.0098, 0.0090, 0.0080}};
  for (int side = 0; side < 2; ++side)
    for (int f = 0; f < 5; ++f)
      for (int k = 0; k < 3; ++k)
        r[static_cast<size_t>(25 + 15 * side + 3 * f + k)] = {finger[f][k], finger[f][k + 1]};
  return r;
}

struct Segment {
  V3 a, b;
  double ra, rb;
  // Closest point and the interpolated radius there.
  void nearest(const V3& p, V3& q, double& r) const {
    const V3 ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    q = a + t * ab;
    r = ra + t * (rb - ra);
  }
};

std::vector<Segment> bones(const std::vector<V3>& J) {
  const std::vector<V3> ends = builtin_bone_ends(J);
  const auto radii = bone_radii();
  std::vector<Segment> s(55);
  for (size_t j = 0; j < 55; ++j) s[j] = {J[j], ends[j], radii[j].start, radii[j].end};
  return s;
}

std::vector<std::vector<int>> vertex_neighbours(size_t n, const Triangles& t) {
  std::vector<std::vector<int>> nb(n);
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = t(f, c), b = t(f, (c + 1) % 3);
      nb[static_cast<size_t>(a)].push_back(b);
      nb[static_cast<size_t>(b)].push_back(a);
    }
  for (auto& l : nb) {
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
  }
  return nb;
}

// The mouth line, rising towards the ears, below which the lower face follows the jaw.
double jaw_mask(const V3& p, const V3& head) {
  const V3 q = p - (head - V3(0, 1.53, 0.01));  // offsets as in builtin_body_shape.cpp
  const double mouth_y = 1.5085 + 0.5 * std::max(0.0, 0.088 - q.z());
  return (1.0 - smoothstep(mouth_y - 0.004, mouth_y + 0.004, q.y())) * smoothstep(-0.03, 0.01, q.z()) *
         smoothstep(1.425, 1.465, q.y());
}

// Skinning weights: each bone's share falls off with the vertex's distance to it relative to the
// body's girth there, (ρ_min / ρ_j)^8, then the head's share is split with the jaw (below the
// mouth line) and the eyes (the eyeballs), then Laplacian diffusion over the mesh, at most 8
// influences, each vertex summing to 1.
Eigen::MatrixXd skinning_weights(const Vertices& V, const Triangles& T, const std::vector<V3>& J) {
  const std::vector<Segment> bone = bones(J);
  const size_t n = static_cast<size_t>(V.rows());
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), 55);
  for (size_t v = 0; v < n; ++v) {
    const V3 p = V.row(static_cast<Eigen::Index>(v)).transpose();
    std::array<double, 55> rho;
    double best = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < 55; ++j) {
      rho[j] = std::numeric_limits<double>::infinity();
      if (bone[j].ra <= 0) continue;
      V3 q;
      double r;
      bone[j].nearest(p, q, r);
      rho[j] = std::max((p - q).norm(), 1e-4) / r;
      best = std::min(best, rho[j]);
    }
    double sum = 0;
    for (size_t j = 0; j < 55; ++j) {
      if (!std::isfinite(rho[j])) continue;
      const double ratio = rho[j] / best;
      const double x = std::pow(1.0 / ratio, 8.0) * (1.0 - smoothstep(1.8, 2.4, ratio));
      w(static_cast<Eigen::Index>(v), static_cast<Eigen::Index>(j)) = x;
      sum += x;
    }
    w.row(static_cast<Eigen::Index>(v)) /= sum;
    // The head's share: the lower face to the jaw, the eyeballs to the eyes.
    const double head = w(static_cast<Eigen::Index>(v), kHead);
    if (head > 0) {
      const double jaw = jaw_mask(p, J[kHead]);
      double eye = 0;
      int eye_joint = kLeftEye;
      for (int e : {kLeftEye, kRightEye}) {
        const double d = (p - J[static_cast<size_t>(e)]).norm();
        const double m = 1.0 - smoothstep(0.0122, 0.016, d);
        if (m > eye) eye = m, eye_joint = e;
      }
      w(static_cast<Eigen::Index>(v), kJaw) = head * jaw * (1.0 - eye);
      w(static_cast<Eigen::Index>(v), eye_joint) = head * eye;
      w(static_cast<Eigen::Index>(v), kHead) = head * (1.0 - jaw) * (1.0 - eye);
    }
  }
  const auto nb = vertex_neighbours(n, T);
  for (int it = 0; it < kWeightDiffusion; ++it) {
    Eigen::MatrixXd next = w;
    for (size_t v = 0; v < n; ++v) {
      if (nb[v].empty()) continue;
      Eigen::RowVectorXd mean = Eigen::RowVectorXd::Zero(55);
      for (int u : nb[v]) mean += w.row(u);
      next.row(static_cast<Eigen::Index>(v)) =
          0.5 * w.row(static_cast<Eigen::Index>(v)) + (0.5 / static_cast<double>(nb[v].size())) * mean;
    }
    w.swap(next);
  }
  // At most 8 influences, tiny ones dropped, rows renormalised.
  for (Eigen::Index v = 0; v < w.rows(); ++v) {
    std::array<int, 55> order;
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
              [&](int a, int b) { return w(v, a) != w(v, b) ? w(v, a) > w(v, b) : a < b; });
    for (size_t k = 0; k < 55; ++k)
      if (k >= kMaxInfluences || w(v, order[k]) < 1e-3) w(v, order[k]) = 0;
    w.row(v) /= w.row(v).sum();
  }
  return w;
}

// Expression blend shapes, each a displacement field on the face for coefficient 1, faded out
// before the face label ends (face share of the skinning weights below 0.5 → no motion).
BlendShapes expressions(const Vertices& V, const Eigen::MatrixXd& w, const std::vector<V3>& J) {
  const size_t n = static_cast<size_t>(V.rows());
  BlendShapes b;
  b.names = {"jaw_open", "smile", "brows_raise"};
  b.directions = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(3 * n), 3);
  const V3 h = J[kHead] - V3(0, 1.53, 0.01);
  const V3 pivot = h + V3(0, 1.555, -0.005);  // near the temporomandibular joints
  const double angle = 0.3;                   // about 17°: a clearly open mouth
  const Eigen::Matrix3d open = Eigen::AngleAxisd(angle, V3::UnitX()).toRotationMatrix();
  for (size_t v = 0; v < n; ++v) {
    const Eigen::Index i = static_cast<Eigen::Index>(v);
    const double face = w(i, kHead) + w(i, kJaw) + w(i, kLeftEye) + w(i, kRightEye);
    const double fade = smoothstep(0.5, 0.8, face);
    if (fade == 0) continue;
    const V3 p = V.row(i).transpose();
    const V3 jaw = jaw_mask(p, J[kHead]) * (open * (p - pivot) + pivot - p);
    V3 smile = V3::Zero(), brows = V3::Zero();
    for (double s : {1.0, -1.0}) {
      const V3 corner = h + V3(s * 0.021, 1.509, 0.085);
      smile += std::exp(-(p - corner).squaredNorm() / (2 * 0.01 * 0.01)) * V3(s * 0.003, 0.005, -0.002);
      const V3 brow = h + V3(s * 0.032, 1.598, 0.098);
      const V3 d = (p - brow).cwiseQuotient(V3(0.022, 0.012, 0.015));
      brows += std::exp(-0.5 * d.squaredNorm()) * V3(0, 0.006, 0.0005);
    }
    b.directions.block<3, 1>(3 * i, 0) = fade * jaw;
    b.directions.block<3, 1>(3 * i, 1) = fade * smile;
    b.directions.block<3, 1>(3 * i, 2) = fade * brows;
  }
  return b;
}

// Shape directions: "height" scales the body about the point between the soles (+10 cm of
// stature per unit), "girth" pushes every vertex away from its bones (+10% of the distance per
// unit; the head keeps its size).
BlendShapes shape_directions(const Vertices& V, const Eigen::MatrixXd& w, const std::vector<V3>& J) {
  const std::vector<Segment> bone = bones(J);
  const size_t n = static_cast<size_t>(V.rows());
  const double stature = V.col(1).maxCoeff() - V.col(1).minCoeff();
  BlendShapes b;
  b.names = {"height", "girth"};
  b.directions = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(3 * n), 2);
  for (size_t v = 0; v < n; ++v) {
    const Eigen::Index i = static_cast<Eigen::Index>(v);
    const V3 p = V.row(i).transpose();
    b.directions.block<3, 1>(3 * i, 0) = (0.10 / stature) * p;
    V3 out = V3::Zero();
    for (size_t j = 0; j < 55; ++j) {
      const double wj = w(i, static_cast<Eigen::Index>(j));
      if (wj == 0 || bone[j].ra <= 0 || j == kHead) continue;
      V3 q;
      double r;
      bone[j].nearest(p, q, r);
      out += wj * (p - q);
    }
    b.directions.block<3, 1>(3 * i, 1) = 0.10 * out;
  }
  return b;
}

// Each joint as an affine combination of nearby vertices (the 4 nearest in each of the six axis
// directions), the least-squares-smallest one favouring close vertices, reproducing the rest
// position exactly: joints then follow the shape directions (exactly so for "height").
Eigen::SparseMatrix<double, Eigen::RowMajor> joint_regressor(const Vertices& V, const std::vector<V3>& J) {
  std::vector<Eigen::Triplet<double>> entries;
  const Eigen::Index n = V.rows();
  for (size_t j = 0; j < J.size(); ++j) {
    std::array<std::vector<std::pair<double, Eigen::Index>>, 6> near;
    for (Eigen::Index v = 0; v < n; ++v) {
      const V3 d = V.row(v).transpose() - J[j];
      Eigen::Index axis;
      d.cwiseAbs().maxCoeff(&axis);
      near[static_cast<size_t>(2 * axis + (d(axis) < 0 ? 1 : 0))].push_back({d.squaredNorm(), v});
    }
    std::vector<std::pair<double, Eigen::Index>> picked;
    for (auto& list : near) {
      const size_t k = std::min<size_t>(4, list.size());
      std::partial_sort(list.begin(), list.begin() + static_cast<std::ptrdiff_t>(k), list.end());
      picked.insert(picked.end(), list.begin(), list.begin() + static_cast<std::ptrdiff_t>(k));
    }
    const Eigen::Index k = static_cast<Eigen::Index>(picked.size());
    Eigen::MatrixXd A(4, k);
    Eigen::VectorXd dinv(k);
    for (Eigen::Index i = 0; i < k; ++i) {
      A.col(i) << V.row(picked[static_cast<size_t>(i)].second).transpose(), 1.0;
      dinv(i) = 1.0 / (picked[static_cast<size_t>(i)].first + 1e-6);
    }
    const Eigen::Vector4d target(J[j].x(), J[j].y(), J[j].z(), 1.0);
    const Eigen::Matrix4d M = A * dinv.asDiagonal() * A.transpose();
    const Eigen::VectorXd weights = dinv.asDiagonal() * A.transpose() * M.fullPivLu().solve(target);
    for (Eigen::Index i = 0; i < k; ++i)
      entries.emplace_back(static_cast<int>(j), static_cast<int>(picked[static_cast<size_t>(i)].second),
                           weights(i));
  }
  Eigen::SparseMatrix<double, Eigen::RowMajor> r(static_cast<Eigen::Index>(J.size()), n);
  r.setFromTriplets(entries.begin(), entries.end());
  return r;
}

}  // namespace

SmplxModel make_builtin_body() {
  SmplxModel model = builtin_smplx_skeleton();
  BodyModel& body = model.body;
  body.name = "builtin";
  const Vertices rest = rest_joint_positions(body);
  std::vector<V3> J(55);
  for (size_t j = 0; j < 55; ++j) J[j] = rest.row(static_cast<Eigen::Index>(j)).transpose();

  const BuiltinBodyField field(J);
  IsosurfaceOptions iso;
  // Shifted by an odd fraction of a cell so that no row of grid nodes lies exactly on a flat or
  // axis-aligned part of the surface (the soles are cut at y = 0): nodes on the surface are nudged
  // and leave near-coincident vertices that decimation has to weld.
  iso.lower = field.bounds().min() - V3::Constant(0.37 * kCellSize);
  iso.upper = field.bounds().max();
  iso.cell_size = kCellSize;
  iso.coarse_levels = 3;
  const ScalarField sdf = [&field](const double* xyz, size_t count, double* values) {
    field.evaluate(xyz, count, values);
  };
  IsosurfaceMesh mesh = extract_isosurface(sdf, iso);

  DecimationOptions dec;
  dec.target_vertices = kTargetVertices;
  const double hand_x = 0.5 * (std::abs(J[kLeftWrist].x()) + std::abs(J[kRightWrist].x())) - 0.03;
  const double chin_y = J[kJaw].y() - 0.04;
  dec.importance = [hand_x, chin_y](const V3& p) {
    if (std::abs(p.x()) > hand_x) return 12.0;      // fingers stay round
    if (p.y() > chin_y && p.z() > 0.0) return 6.0;  // the face reads at 800×600
    return 1.0;
  };
  decimate(mesh.vertices, mesh.triangles, dec);
  // Even out the long thin triangles quadric collapse leaves, staying on the surface.
  RelaxationOptions relax;
  relax.field = sdf;
  relax_mesh(mesh.vertices, mesh.triangles, relax);
  body.template_vertices = std::move(mesh.vertices);
  body.triangles = std::move(mesh.triangles);

  const Eigen::MatrixXd w = skinning_weights(body.template_vertices, body.triangles, J);
  body.weights = SkinningWeights::from_dense(w);
  normalise_weights(body.weights);
  body.part_labels = part_labels_from_weights(body);
  body.expression = expressions(body.template_vertices, w, J);
  body.shape = shape_directions(body.template_vertices, w, J);
  body.joint_regressor = joint_regressor(body.template_vertices, J);
  body.validate(1e-9);
  return model;
}

const SmplxModel& builtin_body() {
  static const SmplxModel model = make_builtin_body();  // thread-safe initialisation (C++11 magic statics)
  return model;
}

}  // namespace ctrlavatar::geometry
