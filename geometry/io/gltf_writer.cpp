// The skinned .glb writer and its player. See gltf_writer.hpp for the file's layout and the math.
#include "geometry/io/gltf_writer.hpp"

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>
#include <sstream>
#include <stdexcept>

#include "host/base/atomic_file.hpp"

namespace ctrlavatar::geometry {

namespace {

using Matrices4 = std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>>;

[[noreturn]] void bad(const std::string& field, const std::string& problem) {
  throw std::invalid_argument("glTF export: " + field + ": " + problem);
}

bool finite(const Eigen::Ref<const Eigen::MatrixXd>& m) { return m.allFinite(); }

// Parents before children; throws on a cycle or a parent out of range.
std::vector<int> parents_first(const std::vector<int>& parents) {
  const int n = static_cast<int>(parents.size());
  std::vector<int> order, state(parents.size(), 0);
  order.reserve(parents.size());
  for (int j = 0; j < n; ++j) {
    // Walk up to the first placed ancestor, then place the chain top-down (no recursion).
    std::vector<int> chain;
    for (int a = j; a >= 0 && state[static_cast<size_t>(a)] != 2; a = parents[static_cast<size_t>(a)]) {
      if (state[static_cast<size_t>(a)] == 1)
        bad("parents", "the joint hierarchy has a cycle through joint " + std::to_string(a));
      state[static_cast<size_t>(a)] = 1;
      chain.push_back(a);
    }
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      state[static_cast<size_t>(*it)] = 2;
      order.push_back(*it);
    }
  }
  return order;
}

// The rotation of frame f, joint j, with its sign chosen continuous along the frames.
std::vector<Eigen::Quaterniond> continuous_rotations(const GltfAnimationExport& a, size_t joints) {
  std::vector<Eigen::Quaterniond> q = a.rotations;
  for (size_t f = 1; f < a.frames; ++f)
    for (size_t j = 0; j < joints; ++j)
      if (q[f * joints + j].coeffs().dot(q[(f - 1) * joints + j].coeffs()) < 0)
        q[f * joints + j].coeffs() *= -1.0;
  return q;
}

class Builder {
 public:
  tinygltf::Model model;

  Builder() { model.buffers.emplace_back(); }

  // Appends the bytes of `values` (already in the component type) as a bufferView + accessor.
  template <typename T>
  int accessor(const std::vector<T>& values, int component, int type, size_t count, int target,
               std::vector<double> min_values = {}, std::vector<double> max_values = {}) {
    auto& data = model.buffers[0].data;
    while (data.size() % 4) data.push_back(0);  // every view starts 4-byte aligned
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = data.size();
    view.byteLength = values.size() * sizeof(T);
    if (target) view.target = target;
    const auto* bytes = reinterpret_cast<const unsigned char*>(values.data());
    data.insert(data.end(), bytes, bytes + view.byteLength);
    model.bufferViews.push_back(view);
    tinygltf::Accessor acc;
    acc.bufferView = static_cast<int>(model.bufferViews.size() - 1);
    acc.byteOffset = 0;
    acc.componentType = component;
    acc.type = type;
    acc.count = count;
    acc.minValues = std::move(min_values);
    acc.maxValues = std::move(max_values);
    model.accessors.push_back(acc);
    return static_cast<int>(model.accessors.size() - 1);
  }

  int floats(const std::vector<float>& v, int type, size_t count, int target, bool bounds = false) {
    std::vector<double> lo, hi;
    if (bounds && count > 0) {
      const size_t nc = v.size() / count;
      lo.assign(nc, INFINITY);
      hi.assign(nc, -INFINITY);
      for (size_t i = 0; i < v.size(); ++i) {
        lo[i % nc] = std::min(lo[i % nc], static_cast<double>(v[i]));
        hi[i % nc] = std::max(hi[i % nc], static_cast<double>(v[i]));
      }
    }
    return accessor(v, TINYGLTF_COMPONENT_TYPE_FLOAT, type, count, target, lo, hi);
  }
};

std::vector<float> rows_as_float(const Eigen::Ref<const Eigen::MatrixXd>& m) {
  std::vector<float> out(static_cast<size_t>(m.size()));
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c)
      out[static_cast<size_t>(r * m.cols() + c)] = static_cast<float>(m(r, c));
  return out;
}

tinygltf::Value text(const std::string& s) { return tinygltf::Value(s); }

}  // namespace

void validate_export(const SkinnedMeshExport& e) {
  const size_t nv = e.vertex_count(), nj = e.joint_count();
  if (nv == 0) bad("vertices", "the mesh has no vertices");
  if (!finite(e.vertices)) bad("vertices", "not finite");
  if (e.triangles.rows() == 0) bad("triangles", "the mesh has no triangles");
  if (e.triangles.minCoeff() < 0 || static_cast<size_t>(e.triangles.maxCoeff()) >= nv)
    bad("triangles", "index out of range [0, " + std::to_string(nv) + ")");
  if (e.uvs.size() != 0 && (static_cast<size_t>(e.uvs.rows()) != nv || e.uvs.cols() != 2 || !finite(e.uvs)))
    bad("uvs", std::to_string(e.uvs.rows()) + " × " + std::to_string(e.uvs.cols()) + ", expected " +
                   std::to_string(nv) + " × 2 finite values");
  if (e.base_colour.width != 0) {
    if (e.uvs.size() == 0) bad("base_colour", "a texture needs uvs");
    if (e.base_colour.height <= 0 ||
        e.base_colour.rgb.size() !=
            static_cast<size_t>(e.base_colour.width) * static_cast<size_t>(e.base_colour.height) * 3)
      bad("base_colour", "the image's size does not match its pixels");
  }
  if (e.colours.size() != 0) {
    if (static_cast<size_t>(e.colours.rows()) != nv || (e.colours.cols() != 3 && e.colours.cols() != 4))
      bad("colours", std::to_string(e.colours.rows()) + " × " + std::to_string(e.colours.cols()) +
                         ", expected " + std::to_string(nv) + " × 3 or × 4");
    if (!finite(e.colours) || e.colours.minCoeff() < 0.0 || e.colours.maxCoeff() > 1.0)
      bad("colours", "values must be finite and in [0, 1]");
  }
  if (e.normals.size() != 0) {
    if (static_cast<size_t>(e.normals.rows()) != nv)
      bad("normals", std::to_string(e.normals.rows()) + " rows for " + std::to_string(nv) + " vertices");
    for (Eigen::Index v = 0; v < e.normals.rows(); ++v)
      if (!(std::abs(e.normals.row(v).norm() - 1.0) < 1e-3))
        bad("normals", "normal " + std::to_string(v) + " is not unit length");
  }
  if (nj == 0) bad("joint_names", "the skeleton has no joints");
  if (e.name.empty()) bad("name", "the export has no name");
  if (e.parents.size() != nj || e.rest_local.size() != nj || e.inverse_bind.size() != nj)
    bad("parents", "parents (" + std::to_string(e.parents.size()) + "), rest_local (" +
                       std::to_string(e.rest_local.size()) + ") and inverse_bind (" +
                       std::to_string(e.inverse_bind.size()) + ") must have one entry per joint (" +
                       std::to_string(nj) + ")");
  std::set<std::string> names;
  int roots = 0;
  for (size_t j = 0; j < nj; ++j) {
    if (e.joint_names[j].empty()) bad("joint_names", "joint " + std::to_string(j) + " has no name");
    if (!names.insert(e.joint_names[j]).second)
      bad("joint_names", "'" + e.joint_names[j] + "' appears twice");
    if (e.joint_names[j] == e.name)
      bad("joint_names",
          "'" + e.name + "' is both a joint and the mesh node (animation tracks bind by name)");
    if (e.parents[j] < -1 || e.parents[j] >= static_cast<int>(nj) || e.parents[j] == static_cast<int>(j))
      bad("parents", "joint " + std::to_string(j) + " has parent " + std::to_string(e.parents[j]));
    roots += e.parents[j] < 0;
    const auto& r = e.rest_local[j];
    if (!r.translation.allFinite() || !r.scale.allFinite() || std::abs(r.rotation.norm() - 1.0) > 1e-6)
      bad("rest_local", "joint " + std::to_string(j) + " ('" + e.joint_names[j] +
                            "') has a non-finite transform or a non-unit rotation");
    if (!e.inverse_bind[j].allFinite() || e.inverse_bind[j].row(3) != Eigen::RowVector4d(0, 0, 0, 1))
      bad("inverse_bind", "joint " + std::to_string(j) + " is not a finite affine matrix");
  }
  if (roots != 1) bad("parents", "the skeleton must have exactly one root, it has " + std::to_string(roots));
  parents_first(e.parents);
  if (static_cast<size_t>(e.skin_joints.rows()) != nv || static_cast<size_t>(e.skin_weights.rows()) != nv)
    bad("skin_weights", "skin joints/weights have " + std::to_string(e.skin_joints.rows()) + "/" +
                            std::to_string(e.skin_weights.rows()) + " rows for " + std::to_string(nv) +
                            " vertices");
  for (size_t v = 0; v < nv; ++v) {
    double sum = 0;
    for (int i = 0; i < 4; ++i) {
      const double w = e.skin_weights(static_cast<Eigen::Index>(v), i);
      const int j = e.skin_joints(static_cast<Eigen::Index>(v), i);
      if (!(w >= 0.0))
        bad("skin_weights", "vertex " + std::to_string(v) + " has weight " + std::to_string(w));
      if (j < 0 || static_cast<size_t>(j) >= nj)
        bad("skin_joints",
            "vertex " + std::to_string(v) + " uses joint " + std::to_string(j) + " of " + std::to_string(nj));
      sum += w;
    }
    if (std::abs(sum - 1.0) > 1e-5)
      bad("skin_weights",
          "weights of vertex " + std::to_string(v) + " sum to " + std::to_string(sum) + ", not 1");
  }
  const size_t nk = e.morph_count();
  if (nk != 0 && static_cast<size_t>(e.morph_targets.rows()) != 3 * nv)
    bad("morph_targets",
        std::to_string(e.morph_targets.rows()) + " rows, expected 3 × " + std::to_string(nv));
  if (!finite(e.morph_targets)) bad("morph_targets", "not finite");
  if (!e.morph_names.empty() && e.morph_names.size() != nk)
    bad("morph_names",
        std::to_string(e.morph_names.size()) + " names for " + std::to_string(nk) + " targets");
  for (size_t a = 0; a < e.animations.size(); ++a) {
    const auto& an = e.animations[a];
    const std::string f = "animations[" + std::to_string(a) + "]";
    if (an.frames == 0) bad(f, "has no frames");
    if (!(an.fps > 0.0) || !std::isfinite(an.fps))
      bad(f + ".fps", "must be positive, not " + std::to_string(an.fps));
    if (an.rotations.size() != an.frames * nj)
      bad(f + ".rotations", std::to_string(an.rotations.size()) +
                                " entries, expected frames × joints = " + std::to_string(an.frames * nj));
    for (size_t i = 0; i < an.rotations.size(); ++i)
      if (!(std::abs(an.rotations[i].norm() - 1.0) < 1e-6))
        bad(f + ".rotations", "frame " + std::to_string(i / nj) + " joint " + std::to_string(i % nj) +
                                  " is not a unit quaternion");
    if (an.translations.size() != an.frames * an.translated_joints.size())
      bad(f + ".translations", std::to_string(an.translations.size()) +
                                   " entries, expected frames × translated joints = " +
                                   std::to_string(an.frames * an.translated_joints.size()));
    std::set<int> seen;
    for (int j : an.translated_joints)
      if (j < 0 || static_cast<size_t>(j) >= nj || !seen.insert(j).second)
        bad(f + ".translated_joints", "joint " + std::to_string(j) + " is out of range or repeated");
    for (const auto& t : an.translations)
      if (!t.allFinite()) bad(f + ".translations", "not finite");
  }
  if (nk != 0 && !e.animations.empty()) {
    if (static_cast<size_t>(e.morph_weights.rows()) != e.animations[0].frames ||
        static_cast<size_t>(e.morph_weights.cols()) != nk)
      bad("morph_weights", std::to_string(e.morph_weights.rows()) + " × " +
                               std::to_string(e.morph_weights.cols()) + ", expected frames × K = " +
                               std::to_string(e.animations[0].frames) + " × " + std::to_string(nk));
    if (!finite(e.morph_weights) || e.morph_weights.minCoeff() < 0.0 || e.morph_weights.maxCoeff() > 1.0)
      bad("morph_weights", "values must be in [0, 1] (players clamp negative shape-key values)");
  }
}

void write_glb(const std::filesystem::path& path, const SkinnedMeshExport& e) {
  validate_export(e);
  const size_t nv = e.vertex_count(), nj = e.joint_count(), nk = e.morph_count();
  Builder b;
  auto& m = b.model;
  m.asset.version = "2.0";
  m.asset.generator = e.generator;
  tinygltf::Value::Object extras;
  extras["units"] = text("metres");
  extras["up"] = text("+Y");
  if (!e.rest_pose_note.empty()) extras["rest_pose"] = text(e.rest_pose_note);
  m.asset.extras = tinygltf::Value(extras);

  // Joints: nodes 0..J-1, children listed by their parents.
  for (size_t j = 0; j < nj; ++j) {
    tinygltf::Node n;
    n.name = e.joint_names[j];
    const auto& r = e.rest_local[j];
    n.translation = {r.translation.x(), r.translation.y(), r.translation.z()};
    const Eigen::Quaterniond q = r.rotation.normalized();
    n.rotation = {q.x(), q.y(), q.z(), q.w()};
    if (r.scale != Eigen::Vector3d::Ones()) n.scale = {r.scale.x(), r.scale.y(), r.scale.z()};
    m.nodes.push_back(n);
  }
  int root = 0;
  for (size_t j = 0; j < nj; ++j) {
    if (e.parents[j] >= 0)
      m.nodes[static_cast<size_t>(e.parents[j])].children.push_back(static_cast<int>(j));
    else
      root = static_cast<int>(j);
  }

  // The mesh.
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] =
      b.floats(rows_as_float(e.vertices), TINYGLTF_TYPE_VEC3, nv, TINYGLTF_TARGET_ARRAY_BUFFER, true);
  if (e.normals.size())
    prim.attributes["NORMAL"] =
        b.floats(rows_as_float(e.normals), TINYGLTF_TYPE_VEC3, nv, TINYGLTF_TARGET_ARRAY_BUFFER);
  if (e.colours.size())
    prim.attributes["COLOR_0"] =
        b.floats(rows_as_float(e.colours), e.colours.cols() == 4 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3,
                 nv, TINYGLTF_TARGET_ARRAY_BUFFER);
  if (e.uvs.size())
    prim.attributes["TEXCOORD_0"] =
        b.floats(rows_as_float(e.uvs), TINYGLTF_TYPE_VEC2, nv, TINYGLTF_TARGET_ARRAY_BUFFER);
  if (e.base_colour.width != 0) {
    // The PNG through a bufferView (no target: not vertex data), a trilinear sampler, one material.
    const std::vector<uint8_t> png = encode_png(e.base_colour);
    b.accessor(png, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_SCALAR, png.size(), 0);
    m.accessors.pop_back();  // only the view is needed
    tinygltf::Image image;
    image.name = e.name + "_base_colour";
    image.mimeType = "image/png";
    image.bufferView = static_cast<int>(m.bufferViews.size() - 1);
    m.images.push_back(image);
    tinygltf::Sampler sampler;
    sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    sampler.wrapS = sampler.wrapT = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    m.samplers.push_back(sampler);
    tinygltf::Texture texture;
    texture.source = 0;
    texture.sampler = 0;
    m.textures.push_back(texture);
    tinygltf::Material material;
    material.name = e.name + "_material";
    material.pbrMetallicRoughness.baseColorTexture.index = 0;
    material.pbrMetallicRoughness.metallicFactor = 0.0;
    material.pbrMetallicRoughness.roughnessFactor = 1.0;
    m.materials.push_back(material);
    prim.material = 0;
  }
  if (nj <= 256) {
    std::vector<uint8_t> js(4 * nv);
    for (size_t i = 0; i < js.size(); ++i) js[i] = static_cast<uint8_t>(e.skin_joints.data()[i]);
    prim.attributes["JOINTS_0"] = b.accessor(js, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_VEC4,
                                             nv, TINYGLTF_TARGET_ARRAY_BUFFER);
  } else {
    std::vector<uint16_t> js(4 * nv);
    for (size_t i = 0; i < js.size(); ++i) js[i] = static_cast<uint16_t>(e.skin_joints.data()[i]);
    prim.attributes["JOINTS_0"] = b.accessor(js, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_VEC4,
                                             nv, TINYGLTF_TARGET_ARRAY_BUFFER);
  }
  {
    // Float weights as given (validated to sum to 1 within 1e-5 in double; stored rows sum to 1
    // within float rounding, as the spec asks of float weights).
    std::vector<float> ws = rows_as_float(e.skin_weights);
    prim.attributes["WEIGHTS_0"] = b.floats(ws, TINYGLTF_TYPE_VEC4, nv, TINYGLTF_TARGET_ARRAY_BUFFER);
  }
  {
    std::vector<uint32_t> idx(static_cast<size_t>(e.triangles.size()));
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<uint32_t>(e.triangles.data()[i]);
    prim.indices = b.accessor(idx, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, idx.size(),
                              TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  }
  tinygltf::Mesh mesh;
  mesh.name = e.name + "_mesh";
  tinygltf::Value::Array target_names;
  for (size_t k = 0; k < nk; ++k) {
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> d(
        e.morph_targets.col(static_cast<Eigen::Index>(k)).data(), static_cast<Eigen::Index>(nv), 3);
    // POSITION morph targets must carry min/max (glTF 2.0, 3.7.2.2).
    prim.targets.push_back({{"POSITION", b.floats(rows_as_float(d), TINYGLTF_TYPE_VEC3, nv,
                                                  TINYGLTF_TARGET_ARRAY_BUFFER, true)}});
    target_names.push_back(
        text(e.morph_names.empty() ? "corrective_" + std::to_string(k) : e.morph_names[k]));
    mesh.weights.push_back(0.0);
  }
  if (nk) {
    tinygltf::Value::Object me;
    me["targetNames"] = tinygltf::Value(target_names);
    mesh.extras = tinygltf::Value(me);
  }
  mesh.primitives.push_back(prim);
  m.meshes.push_back(mesh);

  // The skin.
  tinygltf::Skin skin;
  skin.name = e.name + "_skin";
  skin.skeleton = root;
  for (size_t j = 0; j < nj; ++j) skin.joints.push_back(static_cast<int>(j));
  {
    std::vector<float> ibm(16 * nj);
    for (size_t j = 0; j < nj; ++j)
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r)
          ibm[16 * j + static_cast<size_t>(4 * c + r)] =
              static_cast<float>(e.inverse_bind[j](r, c));  // column-major
    skin.inverseBindMatrices = b.floats(ibm, TINYGLTF_TYPE_MAT4, nj, 0);
  }
  m.skins.push_back(skin);
  tinygltf::Node mesh_node;
  mesh_node.name = e.name;
  mesh_node.mesh = 0;
  mesh_node.skin = 0;
  m.nodes.push_back(mesh_node);
  const int mesh_node_index = static_cast<int>(nj);

  // Animations: LINEAR keys at f / fps.
  for (size_t a = 0; a < e.animations.size(); ++a) {
    const auto& an = e.animations[a];
    tinygltf::Animation anim;
    anim.name = an.name;
    std::vector<float> times(an.frames);
    for (size_t f = 0; f < an.frames; ++f) times[f] = static_cast<float>(static_cast<double>(f) / an.fps);
    const int input = b.floats(times, TINYGLTF_TYPE_SCALAR, an.frames, 0, true);
    const auto add_channel = [&](int output, int node, const char* channel_path) {
      tinygltf::AnimationSampler s;
      s.input = input;
      s.output = output;
      s.interpolation = "LINEAR";
      anim.samplers.push_back(s);
      tinygltf::AnimationChannel c;
      c.sampler = static_cast<int>(anim.samplers.size() - 1);
      c.target_node = node;
      c.target_path = channel_path;
      anim.channels.push_back(c);
    };
    const auto q = continuous_rotations(an, nj);
    for (size_t j = 0; j < nj; ++j) {
      std::vector<float> v(4 * an.frames);
      for (size_t f = 0; f < an.frames; ++f) {
        const Eigen::Quaterniond& r = q[f * nj + j];
        v[4 * f] = static_cast<float>(r.x()), v[4 * f + 1] = static_cast<float>(r.y()),
              v[4 * f + 2] = static_cast<float>(r.z()), v[4 * f + 3] = static_cast<float>(r.w());
      }
      add_channel(b.floats(v, TINYGLTF_TYPE_VEC4, an.frames, 0), static_cast<int>(j), "rotation");
    }
    const size_t nt = an.translated_joints.size();
    for (size_t i = 0; i < nt; ++i) {
      std::vector<float> v(3 * an.frames);
      for (size_t f = 0; f < an.frames; ++f)
        for (int c = 0; c < 3; ++c)
          v[3 * f + static_cast<size_t>(c)] = static_cast<float>(an.translations[f * nt + i][c]);
      add_channel(b.floats(v, TINYGLTF_TYPE_VEC3, an.frames, 0), an.translated_joints[i], "translation");
    }
    if (a == 0 && nk)
      add_channel(b.floats(rows_as_float(e.morph_weights), TINYGLTF_TYPE_SCALAR, an.frames * nk, 0),
                  mesh_node_index, "weights");
    m.animations.push_back(anim);
  }

  tinygltf::Scene scene;
  // Players bind animation tracks by node name (three.js: "<name>.morphTargetInfluences"), so the
  // mesh node's name must be the only object of that name: the scene, mesh and skin get suffixes.
  scene.name = e.name + "_scene";
  scene.nodes = {root, mesh_node_index};
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  m.buffers[0].data.resize((m.buffers[0].data.size() + 3) / 4 * 4, 0);

  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&m, out, false, true))
    throw std::runtime_error(path.string() + ": tinygltf could not serialise the glTF");
  write_file_atomically(path, out.str());
}

Matrices4 gltf_joint_world(const SkinnedMeshExport& e, size_t frame, size_t animation) {
  if (animation >= e.animations.size())
    throw std::out_of_range("glTF playback: animation " + std::to_string(animation) + " does not exist");
  const auto& an = e.animations[animation];
  if (frame >= an.frames)
    throw std::out_of_range("glTF playback: frame " + std::to_string(frame) + " of " +
                            std::to_string(an.frames));
  const size_t nj = e.joint_count();
  const auto f32 = [](double x) { return static_cast<double>(static_cast<float>(x)); };
  Matrices4 local(nj), world(nj);
  for (size_t j = 0; j < nj; ++j) {
    const auto& r = e.rest_local[j];
    NodeTransform t = r;
    const Eigen::Quaterniond& q = an.rotations[frame * nj + j];
    t.rotation =
        Eigen::Quaterniond(f32(q.w()), f32(q.x()), f32(q.y()), f32(q.z())).normalized();  // players normalise
    local[j] = t.matrix();
  }
  for (size_t i = 0; i < an.translated_joints.size(); ++i) {
    const Eigen::Vector3d& t = an.translations[frame * an.translated_joints.size() + i];
    local[static_cast<size_t>(an.translated_joints[i])].topRightCorner<3, 1>() =
        Eigen::Vector3d(f32(t.x()), f32(t.y()), f32(t.z()));
  }
  for (int j : parents_first(e.parents)) {
    const int p = e.parents[static_cast<size_t>(j)];
    world[static_cast<size_t>(j)] =
        p < 0 ? local[static_cast<size_t>(j)]
              : Eigen::Matrix4d(world[static_cast<size_t>(p)] * local[static_cast<size_t>(j)]);
  }
  return world;
}

Vertices pose_gltf_like(const SkinnedMeshExport& e, size_t frame, size_t animation) {
  const Matrices4 world = gltf_joint_world(e, frame, animation);
  const size_t nv = e.vertex_count(), nj = e.joint_count(), nk = e.morph_count();
  const auto f32 = [](double x) { return static_cast<double>(static_cast<float>(x)); };
  Matrices4 joint(nj);
  for (size_t j = 0; j < nj; ++j) joint[j] = world[j] * e.inverse_bind[j].unaryExpr(f32);
  std::vector<double> w(nk, 0.0);
  if (animation == 0)
    for (size_t k = 0; k < nk; ++k)
      w[k] = f32(e.morph_weights(static_cast<Eigen::Index>(frame), static_cast<Eigen::Index>(k)));
  Vertices out(static_cast<Eigen::Index>(nv), 3);
  for (size_t v = 0; v < nv; ++v) {
    const auto vi = static_cast<Eigen::Index>(v);
    Eigen::Vector4d p(f32(e.vertices(vi, 0)), f32(e.vertices(vi, 1)), f32(e.vertices(vi, 2)), 1.0);
    for (size_t k = 0; k < nk; ++k)
      if (w[k] != 0.0)
        for (int c = 0; c < 3; ++c)
          p[c] += w[k] * f32(e.morph_targets(3 * vi + c, static_cast<Eigen::Index>(k)));
    Eigen::Matrix4d blend = Eigen::Matrix4d::Zero();
    for (int i = 0; i < 4; ++i)
      blend += f32(e.skin_weights(vi, i)) * joint[static_cast<size_t>(e.skin_joints(vi, i))];
    out.row(vi) = (blend * p).head<3>().transpose();
  }
  return out;
}

}  // namespace ctrlavatar::geometry
