#include "geometry/body/pose_io.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "geometry/io/load_error.hpp"
#include "geometry/io/npy.hpp"
#include "geometry/io/npz.hpp"
#include "geometry/body/rotation.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "geometry/io/json_text.hpp"

namespace ctrlavatar::geometry {

namespace {

using Json = nlohmann::json;

// Rows × columns of doubles, checked finite, named for errors by frame and column.
struct Table {
  size_t rows = 0, cols = 0;
  std::vector<double> v;
  const double* row(size_t r) const { return v.data() + (rows == 1 ? 0 : r) * cols; }  // 1 row broadcasts
};

Table table_from_npy(const NpyArray& a) {
  a.require_numeric();
  Table t;
  if (a.ndim() == 1) {
    t.rows = 1;
    t.cols = a.shape[0];
  } else if (a.ndim() == 2) {
    t.rows = a.shape[0];
    t.cols = a.shape[1];
  } else {
    throw LoadError(a.file, a.field,
                    "expected 1 or 2 dimensions (frames × values), got shape " + a.shape_string());
  }
  t.v = a.to_doubles();
  for (size_t i = 0; i < t.v.size(); ++i)
    if (!std::isfinite(t.v[i]))
      throw LoadError(
          a.file, a.field,
          "frame " + std::to_string(i / t.cols) + ", value " + std::to_string(i % t.cols) + " is not finite");
  return t;
}

Table table_from_json(const Json& j, const std::string& file, const std::string& field) {
  Table t;
  auto number = [&](const Json& x, size_t r, size_t c) {
    if (!x.is_number())
      throw LoadError(file, field,
                      "frame " + std::to_string(r) + ", value " + std::to_string(c) + " is " +
                          std::string(x.type_name()) + ", not a number");
    const double d = x.get<double>();
    if (!std::isfinite(d))
      throw LoadError(file, field,
                      "frame " + std::to_string(r) + ", value " + std::to_string(c) + " is not finite");
    return d;
  };
  if (!j.is_array() || j.empty()) throw LoadError(file, field, "expected a non-empty array");
  if (j[0].is_array()) {
    t.rows = j.size();
    t.cols = j[0].size();
    for (size_t r = 0; r < t.rows; ++r) {
      if (!j[r].is_array() || j[r].size() != t.cols)
        throw LoadError(file, field,
                        "frame " + std::to_string(r) + " has " +
                            std::to_string(j[r].is_array() ? j[r].size() : 0) + " values, frame 0 has " +
                            std::to_string(t.cols));
      for (size_t c = 0; c < t.cols; ++c) t.v.push_back(number(j[r][c], r, c));
    }
  } else {
    t.rows = 1;
    t.cols = j.size();
    for (size_t c = 0; c < t.cols; ++c) t.v.push_back(number(j[c], 0, c));
  }
  return t;
}

void require_cols(const Table& t, const std::vector<size_t>& allowed, const std::string& file,
                  const std::string& field) {
  if (std::find(allowed.begin(), allowed.end(), t.cols) != allowed.end()) return;
  std::string list;
  for (size_t a : allowed) list += (list.empty() ? "" : " or ") + std::to_string(a);
  throw LoadError(file, field, std::to_string(t.cols) + " values per frame, expected " + list);
}

// Frame count shared by several tables (1-row tables broadcast).
size_t frame_count(const std::vector<std::pair<std::string, const Table*>>& tables, const std::string& file) {
  size_t n = 1;
  for (const auto& [name, t] : tables)
    if (t && t->rows != 1) {
      if (n != 1 && t->rows != n)
        throw LoadError(file, name,
                        std::to_string(t->rows) + " frames, other keys have " + std::to_string(n));
      n = t->rows;
    }
  return n;
}

UpAxis parse_up(const Json& j, const std::string& file) {
  if (j.is_string() && (j == "Y" || j == "y")) return UpAxis::Y;
  if (j.is_string() && (j == "Z" || j == "z")) return UpAxis::Z;
  throw LoadError(file, "up", "must be \"Y\" or \"Z\"");
}

PoseFrame resolve_frame(std::optional<UpAxis> stated_up, std::optional<double> stated_scale,
                        const MotionReadOptions& o, const std::string& file, const char* what) {
  if (stated_up && o.up && *stated_up != *o.up)
    throw LoadError(file, "up",
                    std::string("the file is ") + up_axis_name(*stated_up) + "-up but the caller says " +
                        up_axis_name(*o.up) + "-up");
  PoseFrame f;
  if (stated_up)
    f.up = *stated_up;
  else if (o.up)
    f.up = *o.up;
  else
    throw LoadError(
        file, "up",
        std::string(what) +
            " does not say whether it is Y-up or Z-up; pass the capture frame (e.g. --motion-up Z)");
  f.metres_per_unit = stated_scale ? *stated_scale : o.metres_per_unit.value_or(1.0);
  return f;
}

// Splits one 165-value (SMPL-X) or 156-value (SMPL-H: no jaw/eyes) row into a pose.
SmplxPose pose_from_row(const double* v, size_t cols) {
  if (cols == 165) return SmplxPose::from_full_pose(v);
  std::vector<double> full(165, 0.0);
  std::copy(v, v + 66, full.begin());             // root + 21 body joints
  std::copy(v + 66, v + 156, full.begin() + 75);  // both hands
  return SmplxPose::from_full_pose(full.data());
}

// Parameters by name (geometry/body/smplx_pose_schema.hpp: the same rules `check` applies) into
// frames; `prefix` names where they stand in the file ("frames[3]." for one frame object).
SmplxMotion motion_from_params(const std::map<std::string, Table>& keys, const std::string& file,
                               const PoseFrame& frame, const std::string& prefix = "") {
  std::map<std::string, size_t> widths;
  for (const auto& [name, t] : keys) widths[name] = t.cols;
  const auto problems = check_smplx_parameters(widths, PoseUse::MotionFrame);
  if (!problems.empty()) throw LoadError(file, prefix + problems[0].field, problems[0].message);
  std::vector<std::pair<std::string, const Table*>> all;
  for (const auto& [name, t] : keys)
    if (name != "betas") all.emplace_back(name, &t);
  const Table* lh = keys.count("left_hand_pose") ? &keys.at("left_hand_pose") : nullptr;
  const Table* rh = keys.count("right_hand_pose") ? &keys.at("right_hand_pose") : nullptr;
  const bool pca = (lh && lh->cols != 45) || (rh && rh->cols != 45);
  const size_t n = frame_count(all, file);
  SmplxMotion m;
  m.source = file;
  for (size_t f = 0; f < n; ++f) {
    SmplxPose p;
    p.frame = frame;
    p.hands_pca = pca;
    auto get = [&](const char* name) -> const double* {
      const auto it = keys.find(name);
      return it == keys.end() ? nullptr : it->second.row(f);
    };
    if (auto v = get("global_orient")) p.global_orient = Eigen::Vector3d(v[0], v[1], v[2]);
    if (auto v = get("body_pose"))
      p.body = Eigen::Map<const Eigen::Matrix<double, 21, 3, Eigen::RowMajor>>(v);
    if (auto v = get("jaw_pose")) p.jaw = Eigen::Vector3d(v[0], v[1], v[2]);
    if (auto v = get("leye_pose")) p.left_eye = Eigen::Vector3d(v[0], v[1], v[2]);
    if (auto v = get("reye_pose")) p.right_eye = Eigen::Vector3d(v[0], v[1], v[2]);
    if (auto v = get("transl")) p.transl = Eigen::Vector3d(v[0], v[1], v[2]);
    if (lh)
      p.left_hand = Eigen::Map<const Eigen::VectorXd>(lh->row(f), static_cast<Eigen::Index>(lh->cols));
    else if (pca)
      p.left_hand = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rh->cols));
    if (rh)
      p.right_hand = Eigen::Map<const Eigen::VectorXd>(rh->row(f), static_cast<Eigen::Index>(rh->cols));
    else if (pca)
      p.right_hand = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(lh->cols));
    if (keys.count("expression"))
      p.expression = Eigen::Map<const Eigen::VectorXd>(get("expression"),
                                                       static_cast<Eigen::Index>(keys.at("expression").cols));
    if (keys.count("betas")) {
      const Table& b = keys.at("betas");
      p.betas =
          Eigen::Map<const Eigen::VectorXd>(b.row(b.rows == 1 ? 0 : f), static_cast<Eigen::Index>(b.cols));
    }
    m.frames.push_back(std::move(p));
  }
  return m;
}

SmplxMotion motion_from_full_poses(const Table& poses, const Table* transl, const Table* betas,
                                   const Table* expression, const std::string& file,
                                   const std::string& poses_field, const PoseFrame& frame,
                                   const std::string& transl_field = "transl") {
  require_cols(poses, {165, 156}, file, poses_field);
  if (transl) {
    require_cols(*transl, {3}, file, transl_field);
    if (transl->rows != 1 && transl->rows != poses.rows)
      throw LoadError(
          file, transl_field,
          std::to_string(transl->rows) + " frames, " + poses_field + " has " + std::to_string(poses.rows));
  }
  SmplxMotion m;
  m.source = file;
  for (size_t f = 0; f < poses.rows; ++f) {
    SmplxPose p = pose_from_row(poses.row(f), poses.cols);
    p.frame = frame;
    if (transl) p.transl = Eigen::Vector3d(transl->row(f)[0], transl->row(f)[1], transl->row(f)[2]);
    if (betas)
      p.betas = Eigen::Map<const Eigen::VectorXd>(betas->row(0), static_cast<Eigen::Index>(betas->cols));
    if (expression)
      p.expression =
          Eigen::Map<const Eigen::VectorXd>(expression->row(f), static_cast<Eigen::Index>(expression->cols));
    m.frames.push_back(std::move(p));
  }
  return m;
}

double scalar(const NpyArray& a) {
  a.require_numeric();
  if (a.size() != 1)
    throw LoadError(a.file, a.field, "expected a single number, got shape " + a.shape_string());
  const double v = a.flat(0);
  if (!std::isfinite(v) || v <= 0)
    throw LoadError(a.file, a.field, "must be a positive number, got " + std::to_string(v));
  return v;
}

SmplxMotion read_npz(const std::filesystem::path& path, const MotionReadOptions& o) {
  const NpzArchive npz(path);
  const std::string file = npz.path();
  if (npz.has("poses")) {
    // AMASS: Z-up by convention (its README and every loader rotate −90° about X for Y-up).
    const PoseFrame frame = resolve_frame(UpAxis::Z, std::nullopt, o, file, "");
    const Table poses = table_from_npy(npz.read("poses"));
    std::optional<Table> trans, betas;
    if (npz.has("trans")) trans = table_from_npy(npz.read("trans"));
    if (npz.has("betas")) betas = table_from_npy(npz.read("betas"));
    if (betas && betas->rows != 1)
      throw LoadError(file, "betas",
                      "expected one shape vector, got " + std::to_string(betas->rows) + " rows");
    SmplxMotion m = motion_from_full_poses(poses, trans ? &*trans : nullptr, betas ? &*betas : nullptr,
                                           nullptr, file, "poses", frame, "trans");
    for (const char* key : {"mocap_framerate", "mocap_frame_rate"})
      if (npz.has(key)) m.fps = scalar(npz.read(key));
    return m;
  }
  std::map<std::string, Table> keys;
  for (const auto& k : smplx_parameters())
    if (npz.has(k.name)) keys.emplace(k.name, table_from_npy(npz.read(k.name)));
  return motion_from_params(keys, file,
                            resolve_frame(std::nullopt, std::nullopt, o, file, "an SMPL-X parameter .npz"));
}

SmplxMotion read_json(const std::filesystem::path& path, const MotionReadOptions& o) {
  const std::string file = path.string();
  std::ifstream in(path);
  if (!in) throw LoadError(file, "", "cannot open file");
  Json doc;
  try {
    doc = Json::parse(read_json_text(in, file));
  } catch (const Json::exception& e) {
    throw LoadError(file, "", std::string("invalid JSON: ") + e.what());
  }
  if (!doc.is_object()) throw LoadError(file, "", "expected a JSON object with \"poses\" or \"frames\"");
  std::optional<UpAxis> up;
  if (doc.contains("up")) up = parse_up(doc["up"], file);
  std::optional<double> scale;
  if (doc.contains("metres_per_unit")) {
    if (!doc["metres_per_unit"].is_number() || doc["metres_per_unit"].get<double>() <= 0)
      throw LoadError(file, "metres_per_unit", "must be a positive number");
    scale = doc["metres_per_unit"].get<double>();
  }
  const PoseFrame frame = resolve_frame(up, scale, o, file, "this JSON (no \"up\" key)");
  SmplxMotion m;
  if (doc.contains("poses")) {
    const Table poses = table_from_json(doc["poses"], file, "poses");
    std::optional<Table> transl, betas, expression;
    if (doc.contains("transl")) transl = table_from_json(doc["transl"], file, "transl");
    if (doc.contains("betas")) betas = table_from_json(doc["betas"], file, "betas");
    if (doc.contains("expression")) expression = table_from_json(doc["expression"], file, "expression");
    if (doc.contains("layout")) {
      // Named column ranges, e.g. {"body_pose": [3, 66]}: split into parameter tables.
      const Json& layout = doc["layout"];
      if (!layout.is_object()) throw LoadError(file, "layout", "expected an object of [begin, end] ranges");
      std::map<std::string, Table> keys;
      for (const auto& [name, range] : layout.items()) {
        if (!range.is_array() || range.size() != 2 || !range[0].is_number_unsigned() ||
            !range[1].is_number_unsigned())
          throw LoadError(file, "layout." + name, "expected [begin, end]");
        const size_t b = range[0].get<size_t>(), e = range[1].get<size_t>();
        if (b >= e || e > poses.cols)
          throw LoadError(file, "layout." + name,
                          "range [" + std::to_string(b) + ", " + std::to_string(e) + ") outside the " +
                              std::to_string(poses.cols) + " values per frame");
        Table t;
        t.rows = poses.rows;
        t.cols = e - b;
        for (size_t r = 0; r < poses.rows; ++r) t.v.insert(t.v.end(), poses.row(r) + b, poses.row(r) + e);
        keys.emplace(name, std::move(t));
      }
      if (transl) keys["transl"] = *transl;
      if (betas) keys["betas"] = *betas;
      if (expression) keys["expression"] = *expression;
      m = motion_from_params(keys, file, frame);
    } else {
      m = motion_from_full_poses(poses, transl ? &*transl : nullptr, betas ? &*betas : nullptr,
                                 expression ? &*expression : nullptr, file, "poses", frame);
    }
  } else if (doc.contains("frames")) {
    const Json& frames = doc["frames"];
    if (!frames.is_array() || frames.empty())
      throw LoadError(file, "frames", "expected a non-empty array of objects");
    for (size_t f = 0; f < frames.size(); ++f) {
      if (!frames[f].is_object())
        throw LoadError(file, "frames[" + std::to_string(f) + "]", "expected an object");
      std::map<std::string, Table> keys;
      for (const auto& item : frames[f].items()) {
        // Named copies, not a structured binding: lambdas cannot capture bindings before C++20.
        const std::string name = item.key();
        const std::string field = "frames[" + std::to_string(f) + "]." + name;
        if (is_pose_metadata_key(name))
          throw LoadError(file, field, "belongs at the top level of the file, not in a frame");
        keys.emplace(name, table_from_json(item.value(), file, field));
      }
      SmplxMotion one = motion_from_params(keys, file, frame, "frames[" + std::to_string(f) + "].");
      if (one.frames.size() != 1)
        throw LoadError(file, "frames[" + std::to_string(f) + "]", "each frame object holds one frame");
      m.frames.push_back(std::move(one.frames[0]));
    }
  } else if (std::any_of(doc.items().begin(), doc.items().end(),
                         [](const auto& item) { return !is_pose_metadata_key(item.key()); })) {
    // One pose (a subject's poses/fNNNN.json, as `synth` writes it): a one-frame motion. Nested
    // lists flatten (body_pose as 21 × 3 is the same 63 values), as `check` reads them.
    std::map<std::string, Table> keys;
    for (const auto& item : doc.items()) {
      if (is_pose_metadata_key(item.key())) continue;
      Table t;
      if (!flatten_pose_values(item.value(), t.v))
        throw LoadError(file, item.key(), "must be a list of numbers (or of lists of numbers)");
      for (size_t i = 0; i < t.v.size(); ++i)
        if (!std::isfinite(t.v[i]))
          throw LoadError(file, item.key(), "value " + std::to_string(i) + " is not finite");
      t.rows = 1;
      t.cols = t.v.size();
      keys.emplace(item.key(), std::move(t));
    }
    m = motion_from_params(keys, file, frame);
  } else {
    throw LoadError(file, "poses",
                    "missing key (expected \"poses\", \"frames\" or the SMPL-X parameters of one pose)");
  }
  m.source = file;
  if (doc.contains("fps")) {
    if (!doc["fps"].is_number() || doc["fps"].get<double>() <= 0)
      throw LoadError(file, "fps", "must be a positive number");
    m.fps = doc["fps"].get<double>();
  }
  return m;
}

}  // namespace

SmplxMotion read_smplx_motion(const std::filesystem::path& path, const MotionReadOptions& options) {
  const std::string ext = path.extension().string();
  if (ext == ".npz") return read_npz(path, options);
  if (ext == ".json") return read_json(path, options);
  if (ext == ".npy") {
    const NpyArray a = read_npy(path);
    const PoseFrame frame = resolve_frame(std::nullopt, std::nullopt, options, path.string(), "an .npy file");
    return motion_from_full_poses(table_from_npy(a), nullptr, nullptr, nullptr, path.string(), a.field,
                                  frame);
  }
  throw LoadError(path.string(), "", "unknown pose file type '" + ext + "' (expected .npy, .npz or .json)");
}

GenericPose read_generic_pose_json(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::ifstream in(path);
  if (!in) throw LoadError(file, "", "cannot open file");
  Json doc;
  try {
    doc = Json::parse(read_json_text(in, file));
  } catch (const Json::exception& e) {
    throw LoadError(file, "", std::string("invalid JSON: ") + e.what());
  }
  GenericPose p;
  if (!doc.is_object() || !doc.contains("up"))
    throw LoadError(file, "up", "missing key (the pose's frame must be stated)");
  p.frame.up = parse_up(doc["up"], file);
  if (doc.contains("metres_per_unit")) p.frame.metres_per_unit = doc["metres_per_unit"].get<double>();
  if (!doc.contains("joints") || !doc["joints"].is_object())
    throw LoadError(file, "joints", "missing key (an object of joint name → pose)");
  for (const auto& item : doc["joints"].items()) {
    const std::string name = item.key();  // not a structured binding: the lambda below captures it
    const Json& j = item.value();
    const std::string field = "joints." + name;
    auto vec = [&](const char* key, size_t n) {
      const Json& a = j[key];
      if (!a.is_array() || a.size() != n)
        throw LoadError(file, field + "." + key, "expected " + std::to_string(n) + " numbers");
      Eigen::VectorXd v(static_cast<Eigen::Index>(n));
      for (size_t i = 0; i < n; ++i) {
        if (!a[i].is_number() || !std::isfinite(a[i].get<double>()))
          throw LoadError(file, field + "." + key, "value " + std::to_string(i) + " is not a finite number");
        v(static_cast<Eigen::Index>(i)) = a[i].get<double>();
      }
      return v;
    };
    NamedJointPose jp;
    if (j.contains("rotation") && j.contains("axis_angle"))
      throw LoadError(file, field, "give rotation or axis_angle, not both");
    if (j.contains("rotation")) {
      const Eigen::VectorXd q = vec("rotation", 4);
      if (q.norm() < 1e-9) throw LoadError(file, field + ".rotation", "quaternion has zero length");
      jp.rotation = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized();
    } else if (j.contains("axis_angle")) {
      jp.rotation = Eigen::Quaterniond(rodrigues(vec("axis_angle", 3)));
    }
    if (j.contains("translation")) jp.translation = Eigen::Vector3d(vec("translation", 3));
    p.joints.emplace(name, jp);
  }
  return p;
}

SkeletonPose to_skeleton_pose(const GenericPose& pose, const BodyModel& model, const std::string& source) {
  SkeletonPose sp = SkeletonPose::rest(model.joint_count());
  for (const auto& [name, jp] : pose.joints) {
    const int j = model.find_joint(name);
    if (j < 0)
      throw LoadError(source, "joints." + name, "the model '" + model.name + "' has no joint of that name");
    sp.rotation[static_cast<size_t>(j)] = jp.rotation.toRotationMatrix();
    if (jp.translation)
      sp.translation[static_cast<size_t>(j)] =
          *jp.translation * (pose.frame.metres_per_unit / model.metres_per_unit);
  }
  sp.world.topLeftCorner<3, 3>() = up_axis_change(pose.frame.up, model.up);
  return sp;
}

}  // namespace ctrlavatar::geometry
