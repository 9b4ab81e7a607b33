// BVH reading (checked against assimp's BVH importer), BVH → SMPL-X retargeting on a CMU clip,
// and SMPL-X poses driving the MakeHuman rig (A-pose vs T-pose correction).
#include <gtest/gtest.h>

#include <assimp/Importer.hpp>
#include <assimp/scene.h>

#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/bvh.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/joint_map.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/body/rotation.hpp"
#include "geometry/body/smplx_model.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

const char* kCmu = "/usr/share/assimp/models/BVH/01_01.bvh";
const std::vector<int> kSmplxParents = {-1, 0,  0,  0,  1,  2,  3,  4,  5,  6,  7,  8,  9,  9,
                                        9,  12, 13, 14, 16, 17, 18, 19, 15, 15, 15, 20, 25, 26,
                                        20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40,
                                        41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53};

#define REQUIRE_CMU() \
  if (!std::filesystem::exists(kCmu)) GTEST_SKIP() << kCmu << " is absent (apt-get install assimp-testmodels)"

nlohmann::json makehuman_joints() {
  std::ifstream f(test::shared_data("bodies/makehuman-cc0.joints.json"));
  return nlohmann::json::parse(f);
}

// A 55-joint SMPL-X skeleton (no mesh) at the MakeHuman bone heads, in MakeHuman's A-pose, or
// with the arms raised to SMPL-X's T-pose. Test scaffolding: the product never reads these files.
SmplxModel smplx_skeleton_from_makehuman(bool t_pose) {
  const auto doc = makehuman_joints();
  std::map<std::string, Eigen::Vector3d> head;
  for (const auto& j : doc["joints"])
    head[j["name"]] = Eigen::Vector3d(j["head"][0], j["head"][1], j["head"][2]);
  std::vector<Eigen::Vector3d> p(55, Eigen::Vector3d::Zero());
  for (const auto& m : doc["smplx_to_joint"])
    if (!m["joint"].is_null()) p[m["smplx_index"].get<size_t>()] = head.at(m["joint"].get<std::string>());
  p[22] = p[15] + Eigen::Vector3d(0, -0.03, 0.05);    // jaw
  p[23] = p[15] + Eigen::Vector3d(0.03, 0.05, 0.08);  // eyes
  p[24] = p[15] + Eigen::Vector3d(-0.03, 0.05, 0.08);
  if (t_pose) {
    // Raise each arm (shoulder and below) about its shoulder to the horizontal: +50° / −50° about Z.
    const double a = doc["rest_upperarm_angle_below_horizontal_deg"]["left"].get<double>() *
                     3.14159265358979323846 / 180.0;
    std::function<void(int, const Eigen::Vector3d&, const Eigen::Matrix3d&)> raise =
        [&](int j, const Eigen::Vector3d& pivot, const Eigen::Matrix3d& r) {
          p[static_cast<size_t>(j)] = pivot + r * (p[static_cast<size_t>(j)] - pivot);
          for (int c = 0; c < 55; ++c)
            if (kSmplxParents[static_cast<size_t>(c)] == j) raise(c, pivot, r);
        };
    const Eigen::Vector3d ls = p[16], rs = p[17];
    raise(16, ls, Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix());
    raise(17, rs, Eigen::AngleAxisd(-a, Eigen::Vector3d::UnitZ()).toRotationMatrix());
  }
  SmplxModel m;
  BodyModel& b = m.body;
  b.name = t_pose ? "smplx-skeleton-tpose" : "smplx-skeleton-apose";
  b.joints.resize(55);
  for (size_t j = 0; j < 55; ++j) {
    b.joints[j].name = smplx_joint_names()[j];
    b.joints[j].parent = kSmplxParents[j];
    b.joints[j].rest.translation =
        p[j] - (kSmplxParents[j] >= 0 ? p[static_cast<size_t>(kSmplxParents[j])] : Eigen::Vector3d::Zero());
    Eigen::Matrix4d ib = Eigen::Matrix4d::Identity();
    ib.topRightCorner<3, 1>() = -p[j];
    b.joints[j].inverse_bind = ib;
  }
  return m;
}

Eigen::Vector3d position(const Matrices4& w, int j) {
  return w[static_cast<size_t>(j)].topRightCorner<3, 1>();
}

Eigen::Matrix4d to_eigen(const aiMatrix4x4& a) {
  Eigen::Matrix4d m;
  m << a.a1, a.a2, a.a3, a.a4, a.b1, a.b2, a.b3, a.b4, a.c1, a.c2, a.c3, a.c4, a.d1, a.d2, a.d3, a.d4;
  return m;
}

std::string read_text(const char* path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::filesystem::path write(const std::string& name, const std::string& text) {
  static const auto dir = test::temp_dir("bvh");
  const auto p = dir / name;
  std::ofstream(p) << text;
  return p;
}

// The hierarchy and the first `frames` frames of the CMU clip.
std::string cmu_head(size_t frames) {
  const std::string text = read_text(kCmu);
  const size_t motion = text.find("MOTION");
  std::istringstream rest(text.substr(motion));
  std::string line,
      out = text.substr(0, motion) + "MOTION\nFrames: " + std::to_string(frames) + "\nFrame Time: .0083333\n";
  for (int skip = 0; skip < 3; ++skip) std::getline(rest, line);
  for (size_t f = 0; f < frames && std::getline(rest, line); ++f) out += line + "\n";
  return out;
}

}  // namespace

TEST(Bvh, CmuClipMatchesAssimp) {
  REQUIRE_CMU();
  const BvhMotion m = read_bvh(kCmu);
  EXPECT_EQ(m.frame_count, 2752u);
  EXPECT_NEAR(m.frame_time, 1.0 / 120.0, 1e-6);
  EXPECT_EQ(m.channel_count, 96u);  // Hips 6 + 30 joints × 3
  size_t joints = 0;
  for (const auto& j : m.joints) joints += j.end_site ? 0 : 1;
  EXPECT_EQ(joints, 31u);
  EXPECT_EQ(m.joints[0].name, "Hips");
  EXPECT_EQ(m.joints[m.find_joint("LeftUpLeg")].offset, Eigen::Vector3d(1.36306, -1.79463, 0.83929));
  EXPECT_LT((position(m.world_matrices(0), 0) - Eigen::Vector3d(9.3722, 17.8693, -17.3198)).norm(), 1e-12);

  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(kCmu, 0);
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  ASSERT_EQ(scene->mNumAnimations, 1u);
  const aiAnimation* a = scene->mAnimations[0];
  std::map<std::string, const aiNodeAnim*> channel_of;
  for (unsigned c = 0; c < a->mNumChannels; ++c)
    channel_of[a->mChannels[c]->mNodeName.C_Str()] = a->mChannels[c];
  // assimp's BVH keys sit at tick = frame index.
  std::function<Eigen::Matrix4d(const aiNode*, unsigned)> world = [&](const aiNode* n,
                                                                      unsigned f) -> Eigen::Matrix4d {
    Eigen::Matrix4d local = to_eigen(n->mTransformation);
    const auto it = channel_of.find(n->mName.C_Str());
    if (it != channel_of.end()) {
      const aiNodeAnim* na = it->second;
      const aiVector3D pos =
          na->mNumPositionKeys > f ? na->mPositionKeys[f].mValue : na->mPositionKeys[0].mValue;
      const aiQuaternion rot =
          na->mNumRotationKeys > f ? na->mRotationKeys[f].mValue : na->mRotationKeys[0].mValue;
      local = to_eigen(aiMatrix4x4(aiVector3D(1, 1, 1), rot, pos));
    }
    return n->mParent ? Eigen::Matrix4d(world(n->mParent, f) * local) : local;
  };
  double worst = 0;
  for (unsigned f : {0u, 1u, 500u, 1377u, 2751u}) {
    const Matrices4 ours = m.world_matrices(f);
    for (size_t j = 0; j < m.joints.size(); ++j) {
      if (m.joints[j].end_site) continue;
      const aiNode* n = scene->mRootNode->FindNode(m.joints[j].name.c_str());
      ASSERT_NE(n, nullptr) << m.joints[j].name;
      worst = std::max(worst, (ours[j] - world(n, f)).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_LT(worst, 1e-3);  // assimp keeps single-precision floats; positions are ~20 units
}

TEST(Bvh, BrokenFilesNameFileAndField) {
  REQUIRE_CMU();
  const std::string good = cmu_head(5);
  ASSERT_EQ(read_bvh(write("good.bvh", good)).frame_count, 5u);
  auto replace_first = [&](std::string s, const std::string& from, const std::string& to) {
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  const std::string lhip =
      "JOINT LHipJoint\n\t{\n\t\tOFFSET 0 0 0\n\t\tCHANNELS 3 Zrotation Yrotation Xrotation";
  ASSERT_NE(good.find(lhip), std::string::npos);
  test::expect_load_error(
      [&] {
        read_bvh(write(
            "a.bvh",
            replace_first(good, lhip,
                          "JOINT LHipJoint\n\t{\n\t\tOFFSET 0 0 0\n\t\tCHANNELS 3 Zrotation Yrotation")));
      },
      "a.bvh", "joint LHipJoint (line 9)", "lists only 2 channels (a channel is missing)");
  test::expect_load_error(
      [&] {
        read_bvh(write(
            "b.bvh",
            replace_first(good, lhip,
                          "JOINT LHipJoint\n\t{\n\t\tOFFSET 0 0 0\n\t\tCHANNELS 2 Zrotation Yrotation")));
      },
      "b.bvh", "frame 0", "96 values, the hierarchy declares 95 channels (a missing or extra channel?)");
  test::expect_load_error([&] { read_bvh(write("c.bvh", replace_first(good, "Xrotation", "Wrotation"))); },
                          "c.bvh", "joint Hips (line 5)", "unknown channel 'Wrotation'");
  test::expect_load_error([&] { read_bvh(write("d.bvh", replace_first(good, "Frames: 5", "Frames: 9"))); },
                          "d.bvh", "frame 5", "the file ends after 5 of 9 frames (truncated)");
  test::expect_load_error([&] { read_bvh(write("e.bvh", replace_first(good, "9.3722", "9.3x22"))); }, "e.bvh",
                          "frame 0", "value 0 is not a finite number");
  test::expect_load_error(
      [&] { read_bvh(write("f.bvh", replace_first(good, "OFFSET 1.36306", "OFFSET nan"))); }, "f.bvh",
      "line 12", "OFFSET of LeftUpLeg: 'nan' is not a finite number");
  test::expect_load_error([&] { read_bvh(write("g.bvh", good.substr(0, good.find("JOINT LeftLeg")))); },
                          "g.bvh", "line 13", "unexpected end of file");
  test::expect_load_error(
      [&] { read_bvh(write("h.bvh", replace_first(good, "Frame Time: .0083333", "Frame Time: 0"))); },
      "h.bvh", "Frame Time", "positive time");
}

TEST(Retarget, CmuBvhToSmplxBonesAndFeet) {
  REQUIRE_CMU();
  REQUIRE_SHARED("bodies/makehuman-cc0.joints.json");
  const BvhMotion bvh = read_bvh(kCmu);
  const SmplxModel skel = smplx_skeleton_from_makehuman(true);
  const SmplxMotion motion = retarget_bvh_to_smplx(bvh, skel.body);
  ASSERT_EQ(motion.frames.size(), bvh.frame_count);
  EXPECT_NEAR(motion.fps, 120.0, 0.01);

  // The source skeleton as the retargeter sees it: BVH FK in metres (Y-up both).
  const double metres = BvhRetargetOptions{}.metres_per_unit;
  std::vector<std::pair<int, int>> map;  // SMPL-X joint, BVH joint
  for (const auto& [s, b] : smplx_from_cmu_bvh())
    map.emplace_back(skel.body.find_joint(s), bvh.find_joint(b));
  auto source_of = [&](int j) {
    for (const auto& [s, b] : map)
      if (s == j) return b;
    return -1;
  };
  const Matrices4 rest = forward_kinematics(skel.body, local_matrices(skel.body, SkeletonPose{}));
  const double rest_foot = std::min(position(rest, 10).y(), position(rest, 11).y());
  // The BVH's floor: the 5th percentile of the lower foot's height over the clip.
  std::vector<double> low;
  for (size_t f = 0; f < bvh.frame_count; ++f) {
    const Matrices4 w = bvh.world_matrices(f);
    low.push_back(metres * std::min(position(w, source_of(10)).y(), position(w, source_of(11)).y()));
  }
  std::nth_element(low.begin(), low.begin() + static_cast<long>(low.size() / 20), low.end());
  const double bvh_floor = low[low.size() / 20];
  // Rest-pose agreement of the pelvis → hip offsets (BVH with every channel at zero).
  std::vector<double> rest_cos(3, 1.0);
  {
    BvhMotion zero = bvh;
    zero.frame_count = 1;
    zero.values.assign(bvh.channel_count, 0.0);
    const Matrices4 src_rest = zero.world_matrices(0);
    for (int j : {1, 2})
      rest_cos[static_cast<size_t>(j)] = (position(src_rest, source_of(j)) - position(src_rest, source_of(0)))
                                             .normalized()
                                             .dot((position(rest, j) - position(rest, 0)).normalized());
  }
  double worst_hip_change = 0.0;
  double worst_cos = 1.0;
  size_t stance_checks = 0;
  double worst_foot = 0.0;
  for (size_t f = 1; f < bvh.frame_count; f += 7) {
    const SkeletonPose sp = smplx_skeleton_pose(skel, skel.body, motion.frames[f], SmplxPoseOptions{true});
    const Matrices4 ours = forward_kinematics(skel.body, local_matrices(skel.body, sp));
    const Matrices4 src = bvh.world_matrices(f), src_prev = bvh.world_matrices(f - 1);
    for (const auto& [j, b] : map) {
      const int parent = skel.body.joints[static_cast<size_t>(j)].parent;
      const int bp = source_of(parent);
      if (parent < 0 || bp < 0) continue;
      const Eigen::Vector3d want = position(src, b) - position(src, bp);
      const Eigen::Vector3d got = position(ours, j) - position(ours, parent);
      if (want.norm() < 1e-6 || got.norm() < 1e-6) continue;
      const double cosine = want.normalized().dot(got.normalized());
      if (parent == 0 && (j == 1 || j == 2)) {
        // Pelvis → hip is a fixed offset inside the pelvis whose rest direction differs between
        // the rigs (CMU puts the hip joints low and forward): it may not get worse under motion.
        worst_hip_change = std::max(worst_hip_change, rest_cos[static_cast<size_t>(j)] - cosine);
        continue;
      }
      worst_cos = std::min(worst_cos, cosine);
    }
    // Stance: a BVH foot within 1 cm of the floor and moving slower than 0.2 m/s.
    for (int foot : {10, 11}) {
      const Eigen::Vector3d p = metres * position(src, source_of(foot)),
                            q = metres * position(src_prev, source_of(foot));
      if (std::abs(p.y() - bvh_floor) > 0.01 || (p - q).norm() * 120.0 > 0.2) continue;
      ++stance_checks;
      worst_foot = std::max(worst_foot, std::abs(position(ours, foot).y() - rest_foot));
    }
  }
  EXPECT_GE(worst_cos, 0.95);
  EXPECT_LT(worst_hip_change, 0.01);
  EXPECT_GT(stance_checks, 50u);
  EXPECT_LT(worst_foot, 0.03) << "over " << stance_checks << " stance samples";
  RecordProperty("worst_bone_cosine", std::to_string(worst_cos));
  RecordProperty("worst_stance_foot_error_m", std::to_string(worst_foot));

  // Resampled to 30 fps: every 4th frame of the 120 fps clip, exactly.
  SmplxMotion exact = motion;
  exact.fps = 120.0;  // the file says 0.0083333 s per frame
  const SmplxMotion at30 = resample(exact, 30.0);
  EXPECT_EQ(at30.frames.size(), 688u);
  EXPECT_EQ(at30.fps, 30.0);
  for (size_t k : {0u, 1u, 100u, 687u}) {
    EXPECT_LT((at30.frames[k].global_orient - motion.frames[4 * k].global_orient).norm(), 1e-9);
    EXPECT_LT((at30.frames[k].transl - motion.frames[4 * k].transl).norm(), 1e-12);
  }
  // And halfway between two frames, halfway between them.
  const SmplxMotion at240 = resample(exact, 240.0);
  const Eigen::Vector3d mid = 0.5 * (motion.frames[10].transl + motion.frames[11].transl);
  EXPECT_LT((at240.frames[21].transl - mid).norm(), 1e-12);
}

TEST(Retarget, SmplxPosesDriveMakeHumanWithRestCorrection) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const auto doc = makehuman_joints();
  const GltfSkinnedModel mh = load_gltf_skin(test::shared_data("bodies/makehuman-cc0.glb"));
  const SmplxModel smplx = smplx_skeleton_from_makehuman(true);  // T-pose source, A-pose target
  const auto rig_from_smplx = read_smplx_joint_map(test::shared_data("bodies/makehuman-cc0.joints.json"));
  EXPECT_EQ(rig_from_smplx.size(), 52u);  // jaw and eyes have no counterpart

  // The SMPL-X rest pose (T) puts the rig's arms horizontal, away from its own A-pose.
  const SkeletonPose rest = smplx_pose_to_rig(smplx, SmplxPose{}, mh.body, rig_from_smplx);
  const Matrices4 w = forward_kinematics(mh.body, local_matrices(mh.body, rest));
  const int lu = mh.body.find_joint("upperarm_l"), ll = mh.body.find_joint("lowerarm_l");
  const Eigen::Vector3d arm = (position(w, ll) - position(w, lu)).normalized();
  EXPECT_GT(arm.x(), 0.99);
  EXPECT_LT(std::abs(arm.y()), 0.1);

  // Every example pose: each mapped rig bone points along its SMPL-X bone.
  MotionReadOptions z;
  z.up = UpAxis::Z;
  const SmplxMotion poses = read_smplx_motion(test::shared_data("poses/example_smplx_poses.npy"), z);
  double worst = 1.0;
  for (const SmplxPose& pose : poses.frames) {
    const SkeletonPose sp = smplx_pose_to_rig(smplx, pose, mh.body, rig_from_smplx, SmplxPoseOptions{true});
    const Matrices4 rig = forward_kinematics(mh.body, local_matrices(mh.body, sp));
    const SkeletonPose xp = smplx_skeleton_pose(smplx, smplx.body, pose, SmplxPoseOptions{true});
    Matrices4 src = forward_kinematics(smplx.body, local_matrices(smplx.body, xp));
    for (auto& m : src) m = xp.world * m;  // into the Y-up model frame
    for (const auto& [s, r] : rig_from_smplx) {
      const int sj = smplx.body.find_joint(s), rj = mh.body.find_joint(r);
      const int sp_parent = smplx.body.joints[static_cast<size_t>(sj)].parent;
      if (sp_parent < 0) continue;
      const auto it = std::find_if(rig_from_smplx.begin(), rig_from_smplx.end(), [&](const auto& e) {
        return e.first == smplx_joint_names()[static_cast<size_t>(sp_parent)];
      });
      if (it == rig_from_smplx.end()) continue;
      const int rp = mh.body.find_joint(it->second);
      const Eigen::Vector3d a = position(src, sj) - position(src, sp_parent),
                            b = position(rig, rj) - position(rig, rp);
      if (a.norm() < 1e-6 || b.norm() < 1e-6) continue;
      worst = std::min(worst, a.normalized().dot(b.normalized()));
    }
    // Upright after the Z-up → Y-up frame change: the head is above the pelvis.
    EXPECT_GT(position(rig, mh.body.find_joint("head")).y(),
              position(rig, mh.body.find_joint("pelvis")).y() + 0.3);
  }
  EXPECT_GE(worst, 0.95);
  RecordProperty("worst_bone_cosine", std::to_string(worst));
}

TEST(JointMap, FormsAndErrors) {
  const auto dir = test::temp_dir("joint-map");
  auto write_map = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
  };
  const auto plain = read_smplx_joint_map(
      write_map("plain.json", R"({"pelvis": "Hips", "jaw": null, "left_hip": "LeftUpLeg"})"));
  ASSERT_EQ(plain.size(), 2u);
  EXPECT_EQ(plain[0],
            (std::pair<std::string, std::string>("left_hip", "LeftUpLeg")));  // JSON objects iterate sorted
  test::expect_load_error([&] { read_smplx_joint_map(write_map("a.json", R"({"pelvic": "Hips"})")); },
                          "a.json", "pelvic", "not a SMPL-X joint name");
  test::expect_load_error(
      [&] {
        read_smplx_joint_map(write_map(
            "b.json",
            R"({"smplx_to_joint": [{"smplx_name": "head", "joint": "h"}, {"smplx_name": "head", "joint": "h2"}]})"));
      },
      "b.json", "smplx_to_joint[1]", "mapped twice");
  test::expect_load_error(
      [&] { read_smplx_joint_map(write_map("c.json", R"({"smplx_to_joint": [{"joint": "h"}]})")); }, "c.json",
      "smplx_to_joint[0]", "expected");
  test::expect_load_error([&] { read_smplx_joint_map(write_map("d.json", R"({"jaw": null})")); }, "d.json",
                          "", "maps no joint");
  test::expect_load_error([&] { read_smplx_joint_map(write_map("e.json", R"({"head": 3})")); }, "e.json",
                          "head", "a name or null");
}

TEST(BuiltinSkeleton, SmplxLayoutTPoseAndMakeHumanProportions) {
  const SmplxModel s = builtin_smplx_skeleton();
  ASSERT_EQ(s.body.joint_count(), 55u);
  for (size_t j = 0; j < 55; ++j) {
    EXPECT_EQ(s.body.joints[j].name, smplx_joint_names()[j]);
    EXPECT_EQ(s.body.joints[j].parent, kSmplxParents[j]);
  }
  const Matrices4 w = forward_kinematics(s.body, local_matrices(s.body, SkeletonPose{}));
  for (size_t j = 0; j < 55; ++j) {
    EXPECT_TRUE((w[j] * s.body.joints[j].inverse_bind).isIdentity(1e-12));  // T_j = I at rest
    EXPECT_GT(w[j](1, 3), 0.0);                                             // above the floor
  }
  // Mirror symmetric, arms horizontal (T-pose).
  for (size_t j = 0; j < 55; ++j) {
    const std::string n = smplx_joint_names()[j];
    if (n.rfind("left_", 0) != 0) continue;
    const int r = s.body.find_joint("right_" + n.substr(5));
    EXPECT_LT(
        (position(w, static_cast<int>(j)) - Eigen::Vector3d(-1, 1, 1).asDiagonal() * position(w, r)).norm(),
        1e-12)
        << n;
  }
  EXPECT_NEAR(position(w, 18).y(), position(w, 16).y(), 0.011);
  EXPECT_NEAR(position(w, 20).y(), position(w, 16).y(), 0.011);
  // Segment lengths within 15% of the MakeHuman body's (its joints.json heads, mapped to SMPL-X).
  REQUIRE_SHARED("bodies/makehuman-cc0.joints.json");
  const SmplxModel mh = smplx_skeleton_from_makehuman(false);
  const Matrices4 m = forward_kinematics(mh.body, local_matrices(mh.body, SkeletonPose{}));
  const std::pair<int, int> segments[] = {{1, 4}, {4, 7},   {7, 10}, {16, 18}, {18, 20},
                                          {1, 2}, {16, 17}, {0, 12}, {12, 15}, {20, 28}};
  for (const auto& [a, b] : segments) {
    const double ours = (position(w, a) - position(w, b)).norm(),
                 theirs = (position(m, a) - position(m, b)).norm();
    EXPECT_NEAR(ours / theirs, 1.0, 0.15) << smplx_joint_names()[static_cast<size_t>(a)] << " → "
                                          << smplx_joint_names()[static_cast<size_t>(b)];
  }
}

TEST(BuiltinSkeleton, CmuBvhRetargetsOntoIt) {
  REQUIRE_CMU();
  const BvhMotion bvh = read_bvh(kCmu);
  const SmplxModel s = builtin_smplx_skeleton();
  const SmplxMotion motion = retarget_bvh_to_smplx(bvh, s.body);
  std::vector<std::pair<int, int>> map;
  for (const auto& [sx, b] : smplx_from_cmu_bvh()) map.emplace_back(s.body.find_joint(sx), bvh.find_joint(b));
  double worst = 1.0;
  for (size_t f = 0; f < bvh.frame_count; f += 50) {
    const Matrices4 ours = forward_kinematics(
        s.body,
        local_matrices(s.body, smplx_skeleton_pose(s, s.body, motion.frames[f], SmplxPoseOptions{true})));
    const Matrices4 src = bvh.world_matrices(f);
    for (const auto& [j, b] : map) {
      const int parent = s.body.joints[static_cast<size_t>(j)].parent;
      if (parent <= 0) continue;  // the pelvis offsets differ between the rigs (see above)
      const auto it = std::find_if(map.begin(), map.end(), [&](const auto& e) { return e.first == parent; });
      const Eigen::Vector3d want = position(src, b) - position(src, it->second),
                            got = position(ours, j) - position(ours, parent);
      if (want.norm() < 1e-6) continue;
      worst = std::min(worst, want.normalized().dot(got.normalized()));
    }
    // Upright: the head above the pelvis.
    EXPECT_GT(position(ours, 15).y(), position(ours, 0).y() + 0.4);
  }
  EXPECT_GE(worst, 0.95);
}
