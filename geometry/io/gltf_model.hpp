#pragma once
// Reading glTF 2.0 files (tinygltf) with the checks tinygltf leaves to its users: every accessor
// read is bounds-checked against its bufferView and buffer, typed, and finite; node transforms are
// split into T·R·S. Shared by the skinned-body loader (gltf_skin) and the scan reader (gltf_scan).
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "geometry/io/node_transform.hpp"
#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry::gltf {

// More elements than any body model has: a count beyond it is corruption, not data.
constexpr size_t kMaxElements = size_t(1) << 28;

// Reads accessors with the bounds checks tinygltf leaves to its users.
class AccessorReader {
 public:
  AccessorReader(const tinygltf::Model& m, const std::string& file) : m_(m), file_(file) {}

  // count × components numbers; normalised integers mapped to [0, 1] / [-1, 1] as the spec says.
  // `allowed` lists the accepted component types.
  std::vector<double> read(int index, int type, const std::vector<int>& allowed, const std::string& field,
                           bool require_normalized_ints = false) const {
    if (index < 0 || static_cast<size_t>(index) >= m_.accessors.size())
      throw LoadError(file_, field, "accessor index " + std::to_string(index) + " out of range");
    const tinygltf::Accessor& a = m_.accessors[static_cast<size_t>(index)];
    if (a.type != type)
      throw LoadError(file_, field,
                      "accessor " + std::to_string(index) + " has type " + type_name(a.type) + ", expected " +
                          type_name(type));
    if (std::find(allowed.begin(), allowed.end(), a.componentType) == allowed.end())
      throw LoadError(file_, field,
                      "accessor " + std::to_string(index) + " has unsupported component type " +
                          component_name(a.componentType));
    const bool is_int = a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT;
    if (require_normalized_ints && is_int && !a.normalized)
      throw LoadError(file_, field,
                      "integer weights must be normalized (accessor " + std::to_string(index) + ")");
    const size_t nc = static_cast<size_t>(tinygltf::GetNumComponentsInType(static_cast<uint32_t>(a.type)));
    // Bounds first, allocation after: a corrupt count must not ask for gigabytes.
    if (a.count > kMaxElements / nc)
      throw LoadError(file_, field,
                      "accessor " + std::to_string(index) + " count " + std::to_string(a.count) +
                          " is implausibly large");
    if (a.bufferView >= 0) check_bounds(a.bufferView, a.byteOffset, a.componentType, a.count, nc, field);
    if (a.sparse.isSparse) {
      if (a.sparse.count < 0 || static_cast<size_t>(a.sparse.count) > a.count)
        throw LoadError(file_, field, "sparse count out of range");
      check_bounds(a.sparse.indices.bufferView, static_cast<size_t>(std::max(0, a.sparse.indices.byteOffset)),
                   a.sparse.indices.componentType, static_cast<size_t>(a.sparse.count), 1,
                   field + " (sparse indices)");
      check_bounds(a.sparse.values.bufferView, static_cast<size_t>(std::max(0, a.sparse.values.byteOffset)),
                   a.componentType, static_cast<size_t>(a.sparse.count), nc, field + " (sparse values)");
    }
    std::vector<double> out(a.count * nc, 0.0);
    if (a.bufferView >= 0)
      fill(a.bufferView, a.byteOffset, a.componentType, a.normalized, a.count, nc, out, field);
    if (a.sparse.isSparse) {
      // Sparse substitution: indices, then the values that replace those elements.
      std::vector<double> idx(static_cast<size_t>(a.sparse.count));
      fill(a.sparse.indices.bufferView, static_cast<size_t>(a.sparse.indices.byteOffset),
           a.sparse.indices.componentType, false, static_cast<size_t>(a.sparse.count), 1, idx,
           field + " (sparse indices)");
      std::vector<double> vals(static_cast<size_t>(a.sparse.count) * nc);
      fill(a.sparse.values.bufferView, static_cast<size_t>(a.sparse.values.byteOffset), a.componentType,
           a.normalized, static_cast<size_t>(a.sparse.count), nc, vals, field + " (sparse values)");
      for (size_t s = 0; s < idx.size(); ++s) {
        if (idx[s] < 0 || idx[s] >= static_cast<double>(a.count))
          throw LoadError(file_, field, "sparse index " + std::to_string(idx[s]) + " out of range");
        for (size_t c = 0; c < nc; ++c) out[static_cast<size_t>(idx[s]) * nc + c] = vals[s * nc + c];
      }
    }
    if (!is_int)
      for (size_t i = 0; i < out.size(); ++i)
        if (!std::isfinite(out[i]))
          throw LoadError(
              file_, field,
              "element " + std::to_string(i / nc) + " is not finite (" + std::to_string(out[i]) + ")");
    return out;
  }

  size_t count(int index) const {
    if (index < 0 || static_cast<size_t>(index) >= m_.accessors.size())
      throw LoadError(file_, "accessors", "accessor index " + std::to_string(index) + " out of range");
    return m_.accessors[static_cast<size_t>(index)].count;
  }

 private:
  static std::string type_name(int t) {
    switch (t) {
      case TINYGLTF_TYPE_SCALAR:
        return "SCALAR";
      case TINYGLTF_TYPE_VEC2:
        return "VEC2";
      case TINYGLTF_TYPE_VEC3:
        return "VEC3";
      case TINYGLTF_TYPE_VEC4:
        return "VEC4";
      case TINYGLTF_TYPE_MAT4:
        return "MAT4";
      default:
        return "type " + std::to_string(t);
    }
  }
  static std::string component_name(int c) {
    switch (c) {
      case TINYGLTF_COMPONENT_TYPE_BYTE:
        return "BYTE";
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return "UNSIGNED_BYTE";
      case TINYGLTF_COMPONENT_TYPE_SHORT:
        return "SHORT";
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
        return "UNSIGNED_SHORT";
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        return "UNSIGNED_INT";
      case TINYGLTF_COMPONENT_TYPE_FLOAT:
        return "FLOAT";
      default:
        return std::to_string(c);
    }
  }

  // Throws unless `count` elements of `nc` components fit inside the bufferView and its buffer.
  void check_bounds(int view_index, size_t byte_offset, int component, size_t count, size_t nc,
                    const std::string& field) const {
    if (view_index < 0 || static_cast<size_t>(view_index) >= m_.bufferViews.size())
      throw LoadError(file_, field, "bufferView index " + std::to_string(view_index) + " out of range");
    const tinygltf::BufferView& v = m_.bufferViews[static_cast<size_t>(view_index)];
    if (v.buffer < 0 || static_cast<size_t>(v.buffer) >= m_.buffers.size())
      throw LoadError(file_, field, "buffer index " + std::to_string(v.buffer) + " out of range");
    const size_t data_size = m_.buffers[static_cast<size_t>(v.buffer)].data.size();
    const int csize_i = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(component));
    if (csize_i <= 0) throw LoadError(file_, field, "unknown component type " + std::to_string(component));
    const size_t csize = static_cast<size_t>(csize_i);
    const size_t stride = v.byteStride ? v.byteStride : csize * nc;
    // Each term is bounded before the sum, so it cannot overflow.
    const bool too_big =
        count > kMaxElements || stride > (size_t(1) << 20) || byte_offset > (size_t(1) << 40);
    const size_t need = too_big || count == 0 ? 0 : byte_offset + stride * (count - 1) + csize * nc;
    if (too_big || v.byteOffset > data_size || v.byteLength > data_size - v.byteOffset || need > v.byteLength)
      throw LoadError(file_, field,
                      "accessor data runs past the end of its buffer (truncated file?): needs " +
                          std::to_string(need) + " bytes of bufferView " + std::to_string(view_index) +
                          ", which has " + std::to_string(v.byteLength) + " of a " +
                          std::to_string(data_size) + "-byte buffer");
  }

  void fill(int view_index, size_t byte_offset, int component, bool normalized, size_t count, size_t nc,
            std::vector<double>& out, const std::string& field) const {
    check_bounds(view_index, byte_offset, component, count, nc, field);
    const tinygltf::BufferView& v = m_.bufferViews[static_cast<size_t>(view_index)];
    const std::vector<unsigned char>& data = m_.buffers[static_cast<size_t>(v.buffer)].data;
    const size_t csize =
        static_cast<size_t>(tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(component)));
    const size_t stride = v.byteStride ? v.byteStride : csize * nc;
    const unsigned char* base = data.data() + v.byteOffset + byte_offset;
    for (size_t i = 0; i < count; ++i)
      for (size_t c = 0; c < nc; ++c)
        out[i * nc + c] = decode(base + i * stride + c * csize, component, normalized);
  }

  static double decode(const unsigned char* p, int component, bool normalized) {
    switch (component) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float f;
        std::memcpy(&f, p, 4);
        return f;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return normalized ? *p / 255.0 : *p;
      case TINYGLTF_COMPONENT_TYPE_BYTE: {
        const auto x = static_cast<int8_t>(*p);
        return normalized ? std::max(x / 127.0, -1.0) : x;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t x;
        std::memcpy(&x, p, 2);
        return normalized ? x / 65535.0 : x;
      }
      case TINYGLTF_COMPONENT_TYPE_SHORT: {
        int16_t x;
        std::memcpy(&x, p, 2);
        return normalized ? std::max(x / 32767.0, -1.0) : x;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        uint32_t x;
        std::memcpy(&x, p, 4);
        return x;
      }
      default:
        return 0.0;
    }
  }

  const tinygltf::Model& m_;
  const std::string& file_;
};

// Nodes on one root-to-leaf path of a glTF scene graph. Rigs nest ~30 deep; deeper is refused by
// name instead of walked.
constexpr size_t kMaxNodeDepth = 1024;

// The scene graph as glTF requires it: a forest (every node has at most one parent, no cycles, no
// node its own ancestor), at most kMaxNodeDepth deep. Returns each node's parent (-1 for roots) and
// an order that lists every parent before its children; found without recursion. Throws LoadError
// naming the node for an out-of-range child, a node with two parents, a cycle, or excess depth.
struct NodeForest {
  std::vector<int> parent;
  std::vector<int> parents_first;
};
NodeForest node_forest(const tinygltf::Model& m, const std::string& file);

// A node's local transform as T·R·S (a matrix is decomposed; shear is an error).
NodeTransform node_transform(const tinygltf::Node& n, const std::string& file, const std::string& field);

// Loads a .gltf or .glb; `decode_images` false skips image decoding (bodies need none).
tinygltf::Model read_model(const std::filesystem::path& path, bool decode_images = false);

}  // namespace ctrlavatar::geometry::gltf
