// The built-in body (geometry/builtin_body): a closed 2-manifold person of 10–25k vertices on the
// SMPL-X skeleton, with separate fingers, MakeHuman proportions, smooth convex skinning weights,
// face-only expressions, shape directions the joints follow, and SMPL-X poses that drive it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "geometry/body/builtin_body.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/body/smplx_pose.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

using V3 = Eigen::Vector3d;

V3 row(const Vertices& v, Eigen::Index i) { return v.row(i).transpose(); }

// The joint carrying most of each vertex's weight.
std::vector<int> dominant_joints(const BodyModel& b) {
  std::vector<int> out(b.vertex_count());
  for (size_t v = 0; v < out.size(); ++v) {
    double best = -1;
    for (uint32_t k = b.weights.offsets[v]; k < b.weights.offsets[v + 1]; ++k)
      if (b.weights.weights[k] > best) best = b.weights.weights[k], out[v] = b.weights.joints[k];
  }
  return out;
}

// The joint carrying most of a triangle's summed vertex weights.
std::vector<int> triangle_dominant_joints(const BodyModel& b) {
  const Eigen::MatrixXd w = b.weights.to_dense(b.joint_count());
  std::vector<int> out(static_cast<size_t>(b.triangles.rows()));
  for (Eigen::Index t = 0; t < b.triangles.rows(); ++t) {
    Eigen::Index j;
    (w.row(b.triangles(t, 0)) + w.row(b.triangles(t, 1)) + w.row(b.triangles(t, 2))).maxCoeff(&j);
    out[static_cast<size_t>(t)] = static_cast<int>(j);
  }
  return out;
}

double cross2(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
}

// Perimeter of the convex hull (Andrew's monotone chain): what a tape measure reads.
double hull_perimeter(std::vector<Eigen::Vector2d> p) {
  std::sort(p.begin(), p.end(),
            [](const auto& a, const auto& b) { return a.x() != b.x() ? a.x() < b.x() : a.y() < b.y(); });
  if (p.size() < 3) return 0;
  std::vector<Eigen::Vector2d> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross2(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross2(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  double perimeter = 0;
  for (size_t i = 0; i + 1 < k; ++i) perimeter += (h[i + 1] - h[i]).norm();
  return perimeter;
}

// Girth: the tape-measure length around the section by the plane (centre, normal) of the
// triangles with a vertex skinned mostly to one of `joints` (so other limbs stay out).
double girth(const BodyModel& b, const Vertices& v, const std::vector<int>& dominant,
             const std::set<int>& joints, const V3& centre, V3 normal) {
  normal.normalize();
  const V3 u = normal.cross(std::abs(normal.z()) < 0.9 ? V3::UnitZ() : V3::UnitX()).normalized(),
           w = normal.cross(u);
  std::vector<Eigen::Vector2d> points;
  for (Eigen::Index t = 0; t < b.triangles.rows(); ++t) {
    bool mine = false;
    for (int c = 0; c < 3; ++c)
      mine = mine || joints.count(dominant[static_cast<size_t>(b.triangles(t, c))]) > 0;
    if (!mine) continue;
    for (int c = 0; c < 3; ++c) {
      const V3 p = row(v, b.triangles(t, c)), q = row(v, b.triangles(t, (c + 1) % 3));
      const double dp = (p - centre).dot(normal), dq = (q - centre).dot(normal);
      if ((dp < 0) == (dq < 0)) continue;
      const V3 x = p + dp / (dp - dq) * (q - p) - centre;
      points.emplace_back(x.dot(u), x.dot(w));
    }
  }
  return hull_perimeter(points);
}

// The joints measured, by name in each rig.
struct Rig {
  int pelvis, left_hip, right_hip, left_knee, left_ankle, left_shoulder, right_shoulder, left_elbow,
      left_wrist, neck;
  std::set<int> trunk;
};
Rig find_rig(const BodyModel& b, const std::vector<std::string>& names) {
  std::vector<int> j;
  for (const auto& n : names) {
    j.push_back(b.find_joint(n));
    EXPECT_GE(j.back(), 0) << n;
  }
  Rig r{j[0], j[1], j[2], j[3], j[4], j[5], j[6], j[7], j[8], j[9], {}};
  for (size_t k = 10; k < j.size(); ++k) r.trunk.insert(j[k]);
  r.trunk.insert(j[0]);
  r.trunk.insert(j[9]);
  return r;
}

struct Measures {
  std::vector<std::pair<std::string, double>> values;
  double get(const std::string& n) const {
    for (const auto& [k, v] : values)
      if (k == n) return v;
    return NAN;
  }
};

// The same measurements on any body at rest: lengths from joints, girths from mesh sections.
Measures measure(const BodyModel& b, const Rig& r) {
  const Vertices joints = rest_joint_positions(b);
  const Vertices& v = b.template_vertices;
  const std::vector<int> dom = dominant_joints(b);
  auto J = [&](int i) { return row(joints, i); };
  auto mid_girth = [&](int a, int c) { return girth(b, v, dom, {a}, 0.5 * (J(a) + J(c)), J(c) - J(a)); };
  auto trunk_girth = [&](double f) {
    const V3 centre = J(r.pelvis) + f * (J(r.neck) - J(r.pelvis));
    return girth(b, v, dom, r.trunk, centre, V3::UnitY());
  };
  Measures m;
  m.values = {{"stature", v.col(1).maxCoeff() - v.col(1).minCoeff()},
              {"thigh length", (J(r.left_hip) - J(r.left_knee)).norm()},
              {"shank length", (J(r.left_knee) - J(r.left_ankle)).norm()},
              {"upper arm length", (J(r.left_shoulder) - J(r.left_elbow)).norm()},
              {"forearm length", (J(r.left_elbow) - J(r.left_wrist)).norm()},
              {"hip width", (J(r.left_hip) - J(r.right_hip)).norm()},
              {"shoulder width", (J(r.left_shoulder) - J(r.right_shoulder)).norm()},
              {"mid-thigh girth", mid_girth(r.left_hip, r.left_knee)},
              {"mid-shank girth", mid_girth(r.left_knee, r.left_ankle)},
              {"mid-upper-arm girth", mid_girth(r.left_shoulder, r.left_elbow)},
              {"mid-forearm girth", mid_girth(r.left_elbow, r.left_wrist)},
              {"hip girth", trunk_girth(0.1)},
              {"waist girth", trunk_girth(0.35)},
              {"chest girth", trunk_girth(0.75)}};
  return m;
}

const std::vector<std::string> kSmplxRig = {"pelvis",     "left_hip",      "right_hip",      "left_knee",
                                            "left_ankle", "left_shoulder", "right_shoulder", "left_elbow",
                                            "left_wrist", "neck",          "spine1",         "spine2",
                                            "spine3",     "left_collar",   "right_collar"};
const std::vector<std::string> kMakeHumanRig = {
    "pelvis", "thigh_l", "thigh_r",  "calf_l",   "foot_l",   "upperarm_l", "upperarm_r", "lowerarm_l",
    "hand_l", "neck_01", "spine_01", "spine_02", "spine_03", "clavicle_l", "clavicle_r"};

}  // namespace

TEST(BuiltinBody, ClosedManifoldPersonOfTheRightSize) {
  const BodyModel& b = builtin_body().body;
  EXPECT_EQ(b.name, "builtin");
  EXPECT_TRUE(b.source.empty());
  ASSERT_EQ(b.joint_count(), 55u);
  const SmplxModel skeleton = builtin_smplx_skeleton();
  for (size_t j = 0; j < 55; ++j) {
    EXPECT_EQ(b.joints[j].name, smplx_joint_names()[j]);
    EXPECT_EQ(b.joints[j].parent, skeleton.body.joints[j].parent);
  }
  EXPECT_GE(b.vertex_count(), 10000u);
  EXPECT_LE(b.vertex_count(), 25000u);
  const MeshTopology t = mesh_topology(b.triangles);
  EXPECT_TRUE(t.closed_manifold()) << t.boundary_edges << " boundary, " << t.non_manifold_edges
                                   << " non-manifold edges, " << t.non_manifold_vertices
                                   << " non-manifold vertices";
  EXPECT_EQ(t.euler_characteristic(), 2);
  EXPECT_EQ(t.components, 1u);
  EXPECT_EQ(t.vertices, b.vertex_count());  // no unused vertex
  EXPECT_EQ(count_self_intersections(b.template_vertices, b.triangles), 0u);
  // Standing on y = 0, facing +Z (the nose is the front-most point of the head), 1.6–1.8 m.
  EXPECT_NEAR(b.template_vertices.col(1).minCoeff(), 0.0, 2e-3);
  const double stature = b.template_vertices.col(1).maxCoeff();
  EXPECT_GT(stature, 1.6);
  EXPECT_LT(stature, 1.8);
  // Outward normals: the enclosed volume (divergence theorem) is positive and about a person's.
  double volume = 0;
  for (Eigen::Index f = 0; f < b.triangles.rows(); ++f)
    volume += row(b.template_vertices, b.triangles(f, 0))
                  .dot(row(b.template_vertices, b.triangles(f, 1))
                           .cross(row(b.template_vertices, b.triangles(f, 2)))) /
              6.0;
  EXPECT_GT(volume, 0.045);  // m³: 45–90 litres
  EXPECT_LT(volume, 0.09);
  RecordProperty("vertices", static_cast<int>(b.vertex_count()));
  RecordProperty("volume_litres", std::to_string(volume * 1000));
  EXPECT_NO_THROW(b.validate(1e-9));
}

TEST(BuiltinBody, FiveSeparateFingersPerHand) {
  const BodyModel& b = builtin_body().body;
  const std::vector<int> dom = triangle_dominant_joints(b);
  for (int side = 0; side < 2; ++side) {
    // Cut at the palm: keep the triangles skinned mostly to the middle and end joints of a
    // finger (2 and 3; the thumb's 2 is its first free joint). Each finger must be one piece of
    // its own: five components, none shared between fingers.
    std::vector<bool> keep(dom.size(), false);
    std::vector<int> finger_of(dom.size(), -1);
    for (size_t t = 0; t < dom.size(); ++t) {
      const int j = dom[t] - 25 - 15 * side;
      if (j >= 0 && j < 15 && j % 3 != 0) keep[t] = true, finger_of[t] = j / 3;
    }
    int count = 0;
    const std::vector<int> component = triangle_components(b.triangles, keep, count);
    EXPECT_EQ(count, 5) << (side == 0 ? "left" : "right") << " hand";
    std::vector<std::set<int>> components_of_finger(5);
    std::set<int> fingers_of_component[16];
    for (size_t t = 0; t < dom.size(); ++t) {
      if (!keep[t]) continue;
      components_of_finger[static_cast<size_t>(finger_of[t])].insert(component[t]);
      if (component[t] < 16) fingers_of_component[component[t]].insert(finger_of[t]);
    }
    for (int f = 0; f < 5; ++f)
      EXPECT_EQ(components_of_finger[static_cast<size_t>(f)].size(), 1u) << "finger " << f;
    for (int c = 0; c < std::min(count, 16); ++c)
      EXPECT_EQ(fingers_of_component[c].size(), 1u) << "component " << c;
  }
}

TEST(BuiltinBody, ProportionsWithinFifteenPercentOfMakeHuman) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const BodyModel mh = load_gltf_skin(test::shared_data("bodies/makehuman-cc0.glb")).body;
  const BodyModel& ours = builtin_body().body;
  const Measures a = measure(ours, find_rig(ours, kSmplxRig)), m = measure(mh, find_rig(mh, kMakeHumanRig));
  for (const auto& [name, value] : a.values) {
    const double theirs = m.get(name);
    ASSERT_GT(theirs, 0) << name;
    EXPECT_NEAR(value / theirs, 1.0, 0.15)
        << name << ": ours " << value << " m, MakeHuman " << theirs << " m";
    RecordProperty(name, std::to_string(value) + " / " + std::to_string(theirs) + " = " +
                             std::to_string(value / theirs));
  }
}

TEST(BuiltinBody, SkinningWeightsConvexAndSmooth) {
  const BodyModel& b = builtin_body().body;
  const SkinningWeights& w = b.weights;
  ASSERT_EQ(w.vertex_count(), b.vertex_count());
  EXPECT_LE(w.max_influences(), 8u);
  for (size_t v = 0; v < w.vertex_count(); ++v) {
    double sum = 0;
    for (uint32_t k = w.offsets[v]; k < w.offsets[v + 1]; ++k) {
      EXPECT_GE(w.weights[k], 0.0);
      sum += w.weights[k];
    }
    ASSERT_NEAR(sum, 1.0, 1e-12) << "vertex " << v;
  }
  // Smooth: across every edge, no joint's weight changes by more than kMaxSlope per metre times
  // the edge's length (at least 1 mm: decimation leaves a few shorter edges) — the tightest
  // transitions, between finger phalanges, at the mouth line and around the eyeballs, need about
  // that — and away from the joints (edge midpoints farther than 6 cm from every joint, body part
  // only: trunk, limbs) by more than kFarSlope per metre.
  const double kMaxSlope = 200.0, kFarSlope = 40.0;
  const Eigen::MatrixXd dense = w.to_dense(b.joint_count());
  const Vertices joints = rest_joint_positions(b);
  double worst = 0, worst_far = 0;
  for (Eigen::Index t = 0; t < b.triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c) {
      const int i = b.triangles(t, c), k = b.triangles(t, (c + 1) % 3);
      const double change = (dense.row(i) - dense.row(k)).cwiseAbs().maxCoeff();
      const double length = (row(b.template_vertices, i) - row(b.template_vertices, k)).norm();
      worst = std::max(worst, change / std::max(length, 1e-3));
      if (length < 1e-3) continue;
      const V3 mid = 0.5 * (row(b.template_vertices, i) + row(b.template_vertices, k));
      bool far = b.part_labels[static_cast<size_t>(i)] == BodyPart::Body &&
                 b.part_labels[static_cast<size_t>(k)] == BodyPart::Body;
      for (Eigen::Index j = 0; j < joints.rows() && far; ++j) far = (mid - row(joints, j)).norm() > 0.06;
      if (far) worst_far = std::max(worst_far, change / length);
    }
  EXPECT_LE(worst, kMaxSlope);
  EXPECT_LE(worst_far, kFarSlope);
  RecordProperty("max_weight_slope_per_m", std::to_string(worst));
  RecordProperty("max_weight_slope_per_m_away_from_joints", std::to_string(worst_far));
  // Where the weights go: the hands to the hand joints, the chin to the jaw, the eyeballs to the eyes.
  const std::vector<int> dom = dominant_joints(b);
  size_t left = 0, right = 0, jaw = 0, eyes = 0;
  for (size_t v = 0; v < dom.size(); ++v) {
    left += b.part_labels[v] == BodyPart::LeftHand;
    right += b.part_labels[v] == BodyPart::RightHand;
    jaw += dom[v] == 22;
    eyes += dom[v] == 23 || dom[v] == 24;
  }
  EXPECT_GT(left, 500u);
  EXPECT_GT(right, 500u);
  EXPECT_GT(jaw, 50u);
  EXPECT_GT(eyes, 10u);
  const Vertices joints_at_rest = rest_joint_positions(b);
  Eigen::Index chin = -1;  // the lowest face vertex in front of the jaw joint
  for (Eigen::Index v = 0; v < b.template_vertices.rows(); ++v)
    if (b.part_labels[static_cast<size_t>(v)] == BodyPart::Face &&
        b.template_vertices(v, 2) > joints_at_rest(22, 2) &&
        (chin < 0 || b.template_vertices(v, 1) < b.template_vertices(chin, 1)))
      chin = v;
  ASSERT_GE(chin, 0);
  EXPECT_EQ(dom[static_cast<size_t>(chin)], 22) << "the chin follows the jaw";
}

TEST(BuiltinBody, ExpressionsMoveOnlyTheFace) {
  const BodyModel& b = builtin_body().body;
  ASSERT_GE(b.expression.count(), 3u);
  EXPECT_EQ(b.expression.names, (std::vector<std::string>{"jaw_open", "smile", "brows_raise"}));
  for (size_t k = 0; k < b.expression.count(); ++k) {
    double moved = 0;
    for (size_t v = 0; v < b.vertex_count(); ++v) {
      const double d =
          b.expression.directions.block<3, 1>(static_cast<Eigen::Index>(3 * v), static_cast<Eigen::Index>(k))
              .norm();
      if (b.part_labels[v] != BodyPart::Face) {
        ASSERT_EQ(d, 0.0) << b.expression.names[k] << " moves vertex " << v;
      }
      moved = std::max(moved, d);
    }
    EXPECT_GT(moved, 0.003) << b.expression.names[k];  // millimetres that show
    EXPECT_LT(moved, 0.05) << b.expression.names[k];
  }
  // Jaw open: the lowest point of the face goes down; smile: the mouth corners go up; brows up.
  const Vertices open = apply_blend_shapes(b.template_vertices, b.expression, Eigen::Vector3d(1, 0, 0));
  const Vertices smile = apply_blend_shapes(b.template_vertices, b.expression, Eigen::Vector3d(0, 1, 0));
  const Vertices brows = apply_blend_shapes(b.template_vertices, b.expression, Eigen::Vector3d(0, 0, 1));
  double face_bottom = 1e9, open_bottom = 1e9;
  for (size_t v = 0; v < b.vertex_count(); ++v)
    if (b.part_labels[v] == BodyPart::Face) {
      face_bottom = std::min(face_bottom, b.template_vertices(static_cast<Eigen::Index>(v), 1));
      open_bottom = std::min(open_bottom, open(static_cast<Eigen::Index>(v), 1));
    }
  EXPECT_LT(open_bottom, face_bottom - 0.008);
  EXPECT_GT((smile - b.template_vertices).col(1).maxCoeff(), 0.003);
  EXPECT_GT((brows - b.template_vertices).col(1).maxCoeff(), 0.004);
  EXPECT_GE((brows - b.template_vertices).col(1).minCoeff(), 0.0);
}

TEST(BuiltinBody, ShapeDirectionsChangeTheirMeasureAndJointsFollow) {
  const BodyModel& b = builtin_body().body;
  ASSERT_EQ(b.shape.names, (std::vector<std::string>{"height", "girth"}));
  const Rig rig = find_rig(b, kSmplxRig);
  const Measures rest = measure(b, rig);
  const BodyModel taller = shaped_model(b, Eigen::Vector2d(1, 0));
  const BodyModel wider = shaped_model(b, Eigen::Vector2d(0, 1));
  const Measures t = measure(taller, rig), w = measure(wider, rig);
  EXPECT_NEAR(t.get("stature") - rest.get("stature"), 0.10, 1e-3);  // +10 cm per unit
  EXPECT_GT(w.get("waist girth"), rest.get("waist girth") * 1.05);
  EXPECT_GT(w.get("mid-thigh girth"), rest.get("mid-thigh girth") * 1.05);
  EXPECT_NEAR(w.get("stature"), rest.get("stature"), 0.02);  // girth is not height
  // Joints follow the regressor: exactly the skeleton at rest, scaled with the height direction,
  // and (nearly) staying on the bone axes when the girth grows.
  const Vertices j0 = rest_joint_positions(b);
  const Vertices skeleton = rest_joint_positions(builtin_smplx_skeleton().body);
  EXPECT_LT((j0 - skeleton).cwiseAbs().maxCoeff(), 1e-9);
  const Vertices jt = rest_joint_positions(taller), jw = rest_joint_positions(wider);
  const double scale = t.get("stature") / rest.get("stature");
  EXPECT_LT((jt - scale * j0).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((jw - j0).rowwise().norm().maxCoeff(), 0.02);
  // The shaped model's rest transforms put the joints where the regressor says.
  const Matrices4 world = forward_kinematics(taller, local_matrices(taller, SkeletonPose{}));
  for (size_t j = 0; j < 55; ++j)
    EXPECT_LT((world[j].topRightCorner<3, 1>() - row(jt, static_cast<Eigen::Index>(j))).norm(), 1e-9);
}

TEST(BuiltinBody, SmplxPoseDrivesIt) {
  REQUIRE_SHARED("poses/example_smplx_poses.npy");
  const SmplxModel& model = builtin_body();
  MotionReadOptions read;
  read.up = UpAxis::Z;
  const SmplxMotion motion = read_smplx_motion(test::shared_data("poses/example_smplx_poses.npy"), read);
  ASSERT_GT(motion.frames.size(), 3u);
  SmplxPoseOptions options;
  options.flat_hand_mean = true;
  const PosedBody posed = pose_smplx(model, motion.frames[3], options);
  ASSERT_EQ(static_cast<size_t>(posed.vertices.rows()), model.body.vertex_count());
  EXPECT_TRUE(posed.vertices.allFinite());
  // The skin around each wrist (the regressor's wrist) is where forward kinematics puts it.
  const Vertices regressed = model.body.joint_regressor * posed.vertices;
  for (int wrist : {20, 21}) {
    const V3 fk = posed.joint_world[static_cast<size_t>(wrist)].topRightCorner<3, 1>();
    EXPECT_LT((row(regressed, wrist) - fk).norm(), 0.01) << smplx_joint_names()[static_cast<size_t>(wrist)];
  }
  // The pose moved the body (it is not the T-pose).
  EXPECT_GT((posed.vertices - model.body.template_vertices).rowwise().norm().maxCoeff(), 0.1);
}

TEST(BuiltinBody, Deterministic) {
  const SmplxModel again = make_builtin_body();
  const BodyModel& b = builtin_body().body;
  EXPECT_EQ(again.body.template_vertices, b.template_vertices);
  EXPECT_EQ(again.body.triangles, b.triangles);
  EXPECT_EQ(again.body.weights.weights, b.weights.weights);
  EXPECT_EQ(again.body.weights.joints, b.weights.joints);
  EXPECT_EQ(again.body.expression.directions, b.expression.directions);
  EXPECT_EQ(again.body.shape.directions, b.shape.directions);
}
