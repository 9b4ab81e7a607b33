#include "geometry/body/gltf_skin.hpp"

#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include "geometry/io/gltf_model.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/body/part_labels.hpp"

namespace ctrlavatar::geometry {

namespace {

using gltf::AccessorReader;
using gltf::node_forest;
using gltf::node_transform;
using gltf::NodeForest;
using gltf::read_model;

const std::vector<int> kFloat = {TINYGLTF_COMPONENT_TYPE_FLOAT};
const std::vector<int> kIndexTypes = {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                      TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                                      TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT};
const std::vector<int> kJointTypes = {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                      TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT};
const std::vector<int> kWeightTypes = {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                       TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT};

}  // namespace

GltfSkinnedModel load_gltf_skin(const std::filesystem::path& path, const GltfLoadOptions& options) {
  const std::string file = path.string();
  const tinygltf::Model m = read_model(path);
  const AccessorReader acc(m, file);

  GltfSkinnedModel out;
  for (size_t s = 0; s < m.skins.size(); ++s)
    out.skin_names.push_back(m.skins[s].name.empty() ? "skin" + std::to_string(s) : m.skins[s].name);
  if (m.skins.empty()) throw LoadError(file, "skins", "the file has no skin (not a skinned mesh)");
  size_t skin_index = 0;
  if (!options.skin.empty()) {
    const auto it = std::find(out.skin_names.begin(), out.skin_names.end(), options.skin);
    if (it == out.skin_names.end()) {
      std::string list;
      for (const auto& n : out.skin_names) list += (list.empty() ? "" : ", ") + ("'" + n + "'");
      throw LoadError(file, "skins", "no skin named '" + options.skin + "'; the file has " + list);
    }
    skin_index = static_cast<size_t>(it - out.skin_names.begin());
  }
  const tinygltf::Skin& skin = m.skins[skin_index];
  const std::string skin_field =
      "skins[" + std::to_string(skin_index) + "] (" + out.skin_names[skin_index] + ")";

  // Scene graph: parents and rest world matrices of every node.
  const size_t n_nodes = m.nodes.size();
  const NodeForest forest = node_forest(m, file);  // refuses cycles, two parents and excess depth
  const std::vector<int>& parent = forest.parent;
  std::vector<RestTransform> node_rest(n_nodes);
  for (size_t i = 0; i < n_nodes; ++i)
    node_rest[i] =
        node_transform(m.nodes[i], file, "nodes[" + std::to_string(i) + "] (" + m.nodes[i].name + ")");
  std::vector<Eigen::Matrix4d> node_world(n_nodes);
  for (int i : forest.parents_first) {
    const size_t u = static_cast<size_t>(i);
    node_world[u] = parent[u] < 0
                        ? node_rest[u].matrix()
                        : Eigen::Matrix4d(node_world[static_cast<size_t>(parent[u])] * node_rest[u].matrix());
  }

  // The mesh node(s) bound to this skin: the first one defines the model frame.
  int mesh_node = -1;
  for (size_t i = 0; i < n_nodes; ++i)
    if (m.nodes[i].skin == static_cast<int>(skin_index) && m.nodes[i].mesh >= 0) {
      mesh_node = static_cast<int>(i);
      break;
    }
  if (mesh_node < 0) throw LoadError(file, skin_field, "no node uses this skin with a mesh");
  const Eigen::Matrix4d mesh_world = node_world[static_cast<size_t>(mesh_node)];
  const Eigen::Matrix4d scene_to_model = mesh_world.inverse();

  BodyModel& b = out.body;
  b.source = file;
  b.name = out.skin_names[skin_index];
  b.model_to_scene = mesh_world;
  b.metres_per_unit = 1.0;  // glTF is in metres
  // Up axis in the model frame: the model axis that the scene's +Y (glTF up) comes from.
  {
    const Eigen::Matrix3d r = mesh_world.topLeftCorner<3, 3>();
    const Eigen::Vector3d from_up = r.transpose() * Eigen::Vector3d::UnitY();
    Eigen::Index axis;
    from_up.cwiseAbs().maxCoeff(&axis);
    b.up = axis == 2 ? UpAxis::Z : UpAxis::Y;
  }

  // Joints.
  const size_t nj = skin.joints.size();
  if (nj == 0) throw LoadError(file, skin_field, "the skin has no joints");
  std::map<int, int> joint_of_node;
  for (size_t j = 0; j < nj; ++j) {
    const int node = skin.joints[j];
    if (node < 0 || static_cast<size_t>(node) >= n_nodes)
      throw LoadError(file, skin_field,
                      "joint " + std::to_string(j) + " is node " + std::to_string(node) + ", out of range");
    if (!joint_of_node.emplace(node, static_cast<int>(j)).second)
      throw LoadError(file, skin_field, "node " + std::to_string(node) + " is listed twice");
  }
  b.joints.resize(nj);
  for (size_t j = 0; j < nj; ++j) {
    const int node = skin.joints[j];
    Joint& jt = b.joints[j];
    jt.name = m.nodes[static_cast<size_t>(node)].name.empty() ? "node" + std::to_string(node)
                                                              : m.nodes[static_cast<size_t>(node)].name;
    jt.rest = node_rest[static_cast<size_t>(node)];
    const int p = parent[static_cast<size_t>(node)];
    if (p >= 0 && joint_of_node.count(p)) {
      jt.parent = joint_of_node[p];
    } else {
      for (int a = p; a >= 0; a = parent[static_cast<size_t>(a)])
        if (joint_of_node.count(a))
          throw LoadError(file, skin_field,
                          "joint '" + jt.name + "' hangs below joint '" +
                              m.nodes[static_cast<size_t>(a)].name +
                              "' through a node that is not a joint, which is not supported");
      jt.parent = -1;
      jt.root_frame =
          p >= 0 ? Eigen::Matrix4d(scene_to_model * node_world[static_cast<size_t>(p)]) : scene_to_model;
    }
  }
  if (skin.inverseBindMatrices >= 0) {
    const auto ibm = acc.read(skin.inverseBindMatrices, TINYGLTF_TYPE_MAT4, kFloat, "inverseBindMatrices");
    if (ibm.size() != 16 * nj)
      throw LoadError(file, "inverseBindMatrices",
                      std::to_string(ibm.size() / 16) + " matrices for " + std::to_string(nj) + " joints");
    for (size_t j = 0; j < nj; ++j)
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r)
          b.joints[j].inverse_bind(r, c) = ibm[16 * j + static_cast<size_t>(4 * c + r)];
  }
  // The model frame is the mesh node's: inverse(mesh world) · joint world · IBM. Folding the
  // mesh world into the roots' frames (above) does the first factor; nothing else changes.

  // Mesh: every triangle primitive, vertices appended.
  const tinygltf::Mesh& mesh = m.meshes.at(static_cast<size_t>(m.nodes[static_cast<size_t>(mesh_node)].mesh));
  std::vector<double> positions;
  std::vector<int32_t> tris;
  std::vector<std::vector<std::pair<int32_t, double>>> influences;
  std::vector<std::vector<double>> targets;  // per target: 3·V deltas
  size_t n_targets = 0;
  double weight_tolerance = 2e-3;
  for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
    const tinygltf::Primitive& prim = mesh.primitives[pi];
    const std::string pf = "meshes[" + std::to_string(m.nodes[static_cast<size_t>(mesh_node)].mesh) +
                           "].primitives[" + std::to_string(pi) + "]";
    if (prim.mode != -1 && prim.mode != TINYGLTF_MODE_TRIANGLES)
      throw LoadError(
          file, pf,
          "mode " + std::to_string(prim.mode) + " is not TRIANGLES (4); strips and fans are not supported");
    const auto pos_it = prim.attributes.find("POSITION");
    if (pos_it == prim.attributes.end()) throw LoadError(file, pf + ".POSITION", "missing attribute");
    const auto pos = acc.read(pos_it->second, TINYGLTF_TYPE_VEC3, kFloat, pf + ".POSITION");
    const size_t base = positions.size() / 3, nv = pos.size() / 3;
    positions.insert(positions.end(), pos.begin(), pos.end());

    if (prim.indices >= 0) {
      const auto idx = acc.read(prim.indices, TINYGLTF_TYPE_SCALAR, kIndexTypes, pf + ".indices");
      if (idx.size() % 3)
        throw LoadError(file, pf + ".indices",
                        std::to_string(idx.size()) + " indices is not a multiple of 3");
      for (double i : idx) {
        if (i >= static_cast<double>(nv))
          throw LoadError(file, pf + ".indices",
                          "index " + std::to_string(static_cast<long long>(i)) + " out of range [0, " +
                              std::to_string(nv) + ")");
        tris.push_back(static_cast<int32_t>(base + static_cast<size_t>(i)));
      }
    } else {
      if (nv % 3) throw LoadError(file, pf, "non-indexed triangles need a multiple of 3 vertices");
      for (size_t i = 0; i < nv; ++i) tris.push_back(static_cast<int32_t>(base + i));
    }

    influences.resize(base + nv);
    for (int set = 0;; ++set) {
      const auto jit = prim.attributes.find("JOINTS_" + std::to_string(set));
      const auto wit = prim.attributes.find("WEIGHTS_" + std::to_string(set));
      if (jit == prim.attributes.end() && wit == prim.attributes.end()) {
        if (set == 0) throw LoadError(file, pf + ".JOINTS_0", "missing attribute (the mesh is not skinned)");
        break;
      }
      const std::string jf = pf + ".JOINTS_" + std::to_string(set),
                        wf = pf + ".WEIGHTS_" + std::to_string(set);
      if (jit == prim.attributes.end())
        throw LoadError(file, jf, "missing attribute (WEIGHTS_" + std::to_string(set) + " has no partner)");
      if (wit == prim.attributes.end())
        throw LoadError(file, wf, "missing attribute (JOINTS_" + std::to_string(set) + " has no partner)");
      const auto js = acc.read(jit->second, TINYGLTF_TYPE_VEC4, kJointTypes, jf);
      const auto ws = acc.read(wit->second, TINYGLTF_TYPE_VEC4, kWeightTypes, wf, true);
      if (js.size() != 4 * nv)
        throw LoadError(file, jf,
                        std::to_string(js.size() / 4) + " entries for " + std::to_string(nv) + " vertices");
      if (ws.size() != 4 * nv)
        throw LoadError(file, wf,
                        std::to_string(ws.size() / 4) + " entries for " + std::to_string(nv) + " vertices");
      // Quantised weights cannot sum to exactly 1: allow half a step per influence.
      const int ct = m.accessors[static_cast<size_t>(wit->second)].componentType;
      if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) weight_tolerance += 4 * 0.5 / 255.0;
      if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) weight_tolerance += 4 * 0.5 / 65535.0;
      for (size_t v = 0; v < nv; ++v)
        for (size_t k = 0; k < 4; ++k) {
          const double w = ws[4 * v + k];
          if (w == 0.0) continue;  // unused slots (often joint 0) carry nothing
          const double jd = js[4 * v + k];
          if (jd >= static_cast<double>(nj))
            throw LoadError(file, jf,
                            "vertex " + std::to_string(v) + " uses joint " +
                                std::to_string(static_cast<long long>(jd)) + ", the skin has " +
                                std::to_string(nj) + " joints");
          if (w < 0.0)
            throw LoadError(file, wf,
                            "vertex " + std::to_string(v) + " has negative weight " + std::to_string(w));
          auto& list = influences[base + v];
          const auto j = static_cast<int32_t>(jd);
          auto same = std::find_if(list.begin(), list.end(), [j](const auto& e) { return e.first == j; });
          if (same != list.end())
            same->second += w;  // a joint listed twice: one influence
          else
            list.emplace_back(j, w);
        }
    }
    for (size_t v = 0; v < nv; ++v) {
      double sum = 0.0;
      for (const auto& e : influences[base + v]) sum += e.second;
      if (std::abs(sum - 1.0) > weight_tolerance)
        throw LoadError(
            file, pf + ".WEIGHTS_0",
            "weights of vertex " + std::to_string(v) + " sum to " + std::to_string(sum) + ", not 1");
    }

    if (pi == 0) n_targets = prim.targets.size();
    if (prim.targets.size() != n_targets)
      throw LoadError(file, pf + ".targets", "primitives have different numbers of morph targets");
    targets.resize(n_targets);
    for (size_t t = 0; t < n_targets; ++t) {
      const auto it = prim.targets[t].find("POSITION");
      if (it == prim.targets[t].end()) {
        targets[t].resize(positions.size(), 0.0);  // a target that moves only normals
        continue;
      }
      const auto d = acc.read(it->second, TINYGLTF_TYPE_VEC3, kFloat,
                              pf + ".targets[" + std::to_string(t) + "].POSITION");
      if (d.size() != 3 * nv)
        throw LoadError(file, pf + ".targets[" + std::to_string(t) + "].POSITION",
                        "count differs from POSITION");
      targets[t].resize(3 * base, 0.0);
      targets[t].insert(targets[t].end(), d.begin(), d.end());
    }
  }

  const Eigen::Index nv = static_cast<Eigen::Index>(positions.size() / 3);
  b.template_vertices = Eigen::Map<const Vertices>(positions.data(), nv, 3);
  b.triangles = Eigen::Map<const Triangles>(tris.data(), static_cast<Eigen::Index>(tris.size() / 3), 3);
  b.weights = SkinningWeights{};
  b.weights.offsets.clear();
  b.weights.offsets.push_back(0);
  for (const auto& list : influences) {
    for (const auto& [j, w] : list) {
      b.weights.joints.push_back(j);
      b.weights.weights.push_back(w);
    }
    b.weights.offsets.push_back(static_cast<uint32_t>(b.weights.joints.size()));
  }
  b.shape.directions.resize(3 * nv, static_cast<Eigen::Index>(n_targets));
  for (size_t t = 0; t < n_targets; ++t)
    b.shape.directions.col(static_cast<Eigen::Index>(t)) =
        Eigen::Map<const Eigen::VectorXd>(targets[t].data(), 3 * nv);
  if (mesh.extras.Has("targetNames") && mesh.extras.Get("targetNames").IsArray()) {
    const auto& names = mesh.extras.Get("targetNames");
    for (size_t t = 0; t < names.ArrayLen(); ++t)
      b.shape.names.push_back(
          names.Get(static_cast<int>(t)).IsString() ? names.Get(static_cast<int>(t)).Get<std::string>() : "");
    if (b.shape.names.size() != n_targets)
      throw LoadError(file, "mesh.extras.targetNames",
                      std::to_string(b.shape.names.size()) + " names for " + std::to_string(n_targets) +
                          " morph targets");
  }
  out.morph_weights = mesh.weights;
  out.morph_weights.resize(n_targets, 0.0);

  b.validate(weight_tolerance);
  normalise_weights(b.weights);
  b.part_labels = part_labels_from_weights(b);

  // Animations: the channels that move this skin's joints (morph-weight channels and other nodes
  // are not part of the skeleton and are left out).
  for (size_t ai = 0; ai < m.animations.size(); ++ai) {
    const tinygltf::Animation& a = m.animations[ai];
    SkeletonAnimation anim;
    anim.name = a.name.empty() ? "animation" + std::to_string(ai) : a.name;
    for (size_t ci = 0; ci < a.channels.size(); ++ci) {
      const tinygltf::AnimationChannel& ch = a.channels[ci];
      const std::string cf = "animations[" + std::to_string(ai) + "].channels[" + std::to_string(ci) + "]";
      const auto jt = joint_of_node.find(ch.target_node);
      if (jt == joint_of_node.end()) continue;
      AnimationChannel c;
      c.joint = jt->second;
      size_t width = 3;
      if (ch.target_path == "translation")
        c.path = AnimationChannel::Path::Translation;
      else if (ch.target_path == "scale")
        c.path = AnimationChannel::Path::Scale;
      else if (ch.target_path == "rotation") {
        c.path = AnimationChannel::Path::Rotation;
        width = 4;
      } else
        continue;  // "weights": morph animation, not skeletal
      if (ch.sampler < 0 || static_cast<size_t>(ch.sampler) >= a.samplers.size())
        throw LoadError(file, cf, "sampler index out of range");
      const tinygltf::AnimationSampler& s = a.samplers[static_cast<size_t>(ch.sampler)];
      if (s.interpolation == "STEP")
        c.interpolation = AnimationChannel::Interpolation::Step;
      else if (s.interpolation == "CUBICSPLINE")
        c.interpolation = AnimationChannel::Interpolation::CubicSpline;
      else if (s.interpolation == "LINEAR" || s.interpolation.empty())
        c.interpolation = AnimationChannel::Interpolation::Linear;
      else
        throw LoadError(file, cf, "unknown interpolation '" + s.interpolation + "'");
      c.times = acc.read(s.input, TINYGLTF_TYPE_SCALAR, kFloat, cf + " input");
      for (size_t k = 1; k < c.times.size(); ++k)
        if (!(c.times[k] > c.times[k - 1]))
          throw LoadError(file, cf + " input", "key times are not increasing at key " + std::to_string(k));
      const std::vector<int> value_types =
          width == 4 ? std::vector<int>{TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_BYTE,
                                        TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_SHORT,
                                        TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT}
                     : kFloat;
      c.values = acc.read(s.output, width == 4 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3, value_types,
                          cf + " output");
      const size_t per_key =
          width * (c.interpolation == AnimationChannel::Interpolation::CubicSpline ? 3 : 1);
      if (c.values.size() != per_key * c.times.size())
        throw LoadError(
            file, cf + " output",
            std::to_string(c.values.size()) + " values for " + std::to_string(c.times.size()) + " keys");
      anim.channels.push_back(std::move(c));
    }
    out.animations.push_back(std::move(anim));
  }
  return out;
}

}  // namespace ctrlavatar::geometry
