#include "geometry/body/smplx_model.hpp"

#include <cmath>

#include "geometry/body/kinematics.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/npz.hpp"
#include "geometry/body/part_labels.hpp"

namespace ctrlavatar::geometry {

const std::vector<std::string>& smplx_joint_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n = {
        "pelvis",     "left_hip",    "right_hip",    "spine1",      "left_knee",     "right_knee",
        "spine2",     "left_ankle",  "right_ankle",  "spine3",      "left_foot",     "right_foot",
        "neck",       "left_collar", "right_collar", "head",        "left_shoulder", "right_shoulder",
        "left_elbow", "right_elbow", "left_wrist",   "right_wrist", "jaw",           "left_eye",
        "right_eye"};
    for (const char* side : {"left", "right"})
      for (const char* finger : {"index", "middle", "pinky", "ring", "thumb"})
        for (int k = 1; k <= 3; ++k) n.push_back(std::string(side) + "_" + finger + std::to_string(k));
    return n;
  }();
  return names;
}

namespace {

NpyArray read_float(const NpzArchive& npz, const std::string& key, const std::vector<long>& shape) {
  NpyArray a = npz.read(key);
  a.require_numeric();
  if (a.kind != NpyKind::Float)
    throw LoadError(npz.path(), key, "expected float32 or float64, got dtype '" + a.descr + "'");
  a.require_shape(shape);
  a.require_finite();
  return a;
}

NpyArray read_integer(const NpzArchive& npz, const std::string& key, const std::vector<long>& shape) {
  NpyArray a = npz.read(key);
  a.require_numeric();
  if (a.kind != NpyKind::SignedInt && a.kind != NpyKind::UnsignedInt)
    throw LoadError(npz.path(), key, "expected an integer dtype, got '" + a.descr + "'");
  a.require_shape(shape);
  return a;
}

// Columns [first, first + count) of a (V, 3, K) array as a (3V) × count blend-shape matrix.
Eigen::MatrixXd blend_columns(const NpyArray& a, size_t first, size_t count) {
  const size_t v = a.shape[0], k = a.shape[2];
  Eigen::MatrixXd m(static_cast<Eigen::Index>(3 * v), static_cast<Eigen::Index>(count));
  for (size_t i = 0; i < 3 * v; ++i)
    for (size_t c = 0; c < count; ++c)
      m(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(c)) = a.flat(i * k + first + c);
  return m;
}

HandPca read_hand(const NpzArchive& npz, const char* side) {
  HandPca h;
  const std::string comp = std::string("hands_components") + side, mean = std::string("hands_mean") + side;
  if (!npz.has(comp) && !npz.has(mean)) return h;  // PCA hand poses are then refused at posing time
  const NpyArray c = read_float(npz, comp, {-1, 45});
  const NpyArray m = read_float(npz, mean, {45});
  h.components.resize(static_cast<Eigen::Index>(c.shape[0]), 45);
  for (size_t i = 0; i < c.size(); ++i)
    h.components(static_cast<Eigen::Index>(i / 45), static_cast<Eigen::Index>(i % 45)) = c.flat(i);
  h.mean.resize(45);
  for (size_t i = 0; i < 45; ++i) h.mean(static_cast<Eigen::Index>(i)) = m.flat(i);
  return h;
}

}  // namespace

SmplxModel load_smplx(const std::filesystem::path& path, const SmplxLoadOptions& options) {
  const NpzArchive npz(path);
  const std::string file = npz.path();

  const NpyArray v_template = read_float(npz, "v_template", {-1, 3});
  const long nv = static_cast<long>(v_template.shape[0]);
  const NpyArray kintree = read_integer(npz, "kintree_table", {2, -1});
  const long nj = static_cast<long>(kintree.shape[1]);
  const NpyArray faces = read_integer(npz, "f", {-1, 3});
  const NpyArray shapedirs = read_float(npz, "shapedirs", {nv, 3, -1});
  const NpyArray posedirs = read_float(npz, "posedirs", {nv, 3, 9 * (nj - 1)});
  const NpyArray regressor = read_float(npz, "J_regressor", {nj, nv});
  const NpyArray weights = read_float(npz, "weights", {nv, nj});

  SmplxModel out;
  BodyModel& b = out.body;
  b.source = file;
  b.name = "smplx-" + path.stem().string();
  b.up = UpAxis::Y;
  b.metres_per_unit = 1.0;

  b.joints.resize(static_cast<size_t>(nj));
  for (long j = 0; j < nj; ++j) {
    Joint& jt = b.joints[static_cast<size_t>(j)];
    jt.name =
        nj == kSmplxJointCount ? smplx_joint_names()[static_cast<size_t>(j)] : "joint_" + std::to_string(j);
    const double p = kintree.flat(static_cast<size_t>(j));  // row 0: parents
    if (j == 0) {
      jt.parent = -1;  // stored as -1 or as the unsigned wrap-around 4294967295
    } else if (p < 0 || p >= static_cast<double>(nj) || p == static_cast<double>(j)) {
      throw LoadError(file, "kintree_table",
                      "joint " + std::to_string(j) + " has parent " +
                          std::to_string(static_cast<long long>(p)) + ", out of range [0, " +
                          std::to_string(nj) + ")");
    } else {
      jt.parent = static_cast<int>(p);
    }
  }

  b.template_vertices.resize(nv, 3);
  for (size_t i = 0; i < v_template.size(); ++i)
    b.template_vertices(static_cast<Eigen::Index>(i / 3), static_cast<Eigen::Index>(i % 3)) =
        v_template.flat(i);

  b.triangles.resize(static_cast<Eigen::Index>(faces.shape[0]), 3);
  for (size_t i = 0; i < faces.size(); ++i) {
    const double idx = faces.flat(i);
    if (idx < 0 || idx >= static_cast<double>(nv))
      throw LoadError(file, "f",
                      "face " + std::to_string(i / 3) + " uses vertex " +
                          std::to_string(static_cast<long long>(idx)) + ", out of range [0, " +
                          std::to_string(nv) + ")");
    b.triangles(static_cast<Eigen::Index>(i / 3), static_cast<Eigen::Index>(i % 3)) =
        static_cast<int32_t>(idx);
  }

  // Shape then expression columns: expressions start at 300 in v1.1 files (400 columns), right
  // after the first 10 shape columns in older files with fewer.
  const size_t k = shapedirs.shape[2];
  const size_t n_shape =
      std::min<size_t>(static_cast<size_t>(std::max(0, options.shape_count)), std::min<size_t>(k, 300));
  const size_t expr_start = k > 300 ? 300 : 10;
  const size_t n_expr =
      k > expr_start
          ? std::min<size_t>(static_cast<size_t>(std::max(0, options.expression_count)), k - expr_start)
          : 0;
  b.shape.directions = blend_columns(shapedirs, 0, n_shape);
  b.expression.directions = blend_columns(shapedirs, expr_start, n_expr);
  b.pose_correctives.directions = blend_columns(posedirs, 0, posedirs.shape[2]);

  Eigen::MatrixXd dense_w(nv, nj);
  for (size_t i = 0; i < weights.size(); ++i)
    dense_w(static_cast<Eigen::Index>(i / static_cast<size_t>(nj)),
            static_cast<Eigen::Index>(i % static_cast<size_t>(nj))) = weights.flat(i);
  b.weights = SkinningWeights::from_dense(dense_w);

  std::vector<Eigen::Triplet<double>> trip;
  for (size_t i = 0; i < regressor.size(); ++i) {
    const double x = regressor.flat(i);
    if (x != 0.0)
      trip.emplace_back(static_cast<int>(i / static_cast<size_t>(nv)),
                        static_cast<int>(i % static_cast<size_t>(nv)), x);
  }
  b.joint_regressor.resize(nj, nv);
  b.joint_regressor.setFromTriplets(trip.begin(), trip.end());

  out.left_hand = read_hand(npz, "l");
  out.right_hand = read_hand(npz, "r");

  b.validate(1e-4);              // float32 weights sum to 1 within ~1e-6
  normalise_weights(b.weights);  // exactly 1 in double, so rigid motions stay rigid
  // Fill rest translations and inverse binds from the regressed joints at mean shape.
  b = shaped_model(b, Eigen::VectorXd(), Eigen::VectorXd());
  b.part_labels = part_labels_from_weights(b);
  return out;
}

}  // namespace ctrlavatar::geometry
