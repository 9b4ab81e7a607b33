#include "geometry/synth/clothed_surface.hpp"

#include "geometry/body/rig_posing.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <stdexcept>
#include <unordered_map>

namespace ctrlavatar::geometry {

namespace {

uint64_t edge_key(int32_t a, int32_t b) {
  const auto lo = static_cast<uint64_t>(std::min(a, b)), hi = static_cast<uint64_t>(std::max(a, b));
  return (lo << 32) | hi;
}

void push_anchor(ClothedSurface& s, const std::map<int32_t, double>& anchors) {
  for (const auto& [v, w] : anchors) {
    s.anchor_vertex.push_back(v);
    s.anchor_weight.push_back(w);
  }
  s.anchor_offsets.push_back(static_cast<uint32_t>(s.anchor_vertex.size()));
}

}  // namespace

ClothedSurface assemble_clothed_surface(const BodyModel& body, const std::vector<GarmentLayer>& garments) {
  ClothedSurface s;
  s.layer_names.push_back("skin");
  std::vector<char> hidden(body.vertex_count(), 0);
  for (const auto& g : garments) {
    check_fits(g, body);
    for (int32_t v : g.hidden_body_vertices) hidden[static_cast<size_t>(v)] = 1;
  }
  std::vector<int32_t> index(body.vertex_count(), -1);
  std::vector<std::array<int32_t, 3>> faces;
  std::vector<Eigen::Vector3d> positions;
  for (Eigen::Index f = 0; f < body.triangles.rows(); ++f) {
    if (hidden[static_cast<size_t>(body.triangles(f, 0))] ||
        hidden[static_cast<size_t>(body.triangles(f, 1))] ||
        hidden[static_cast<size_t>(body.triangles(f, 2))])
      continue;
    std::array<int32_t, 3> t{};
    for (int k = 0; k < 3; ++k) {
      const int32_t v = body.triangles(f, k);
      if (index[static_cast<size_t>(v)] < 0) {
        index[static_cast<size_t>(v)] = static_cast<int32_t>(positions.size());
        positions.push_back(body.template_vertices.row(v).transpose());
        s.layer.push_back(0);
        push_anchor(s, {{v, 1.0}});
      }
      t[static_cast<size_t>(k)] = index[static_cast<size_t>(v)];
    }
    faces.push_back(t);
  }
  for (size_t gi = 0; gi < garments.size(); ++gi) {
    const auto& g = garments[gi];
    s.layer_names.push_back(g.name);
    const auto base = static_cast<int32_t>(positions.size());
    const Vertices rest = garment_posed_by_triangles(
        g, body.template_vertices);  // by triangle frames: any template of the body
    for (size_t i = 0; i < g.vertex_count(); ++i) {
      positions.push_back(rest.row(static_cast<Eigen::Index>(i)).transpose());
      s.layer.push_back(static_cast<uint8_t>(gi + 1));
      std::map<int32_t, double> a;
      for (int k = 0; k < 3; ++k)
        if (g.barycentric[i][k] != 0.0) a[g.body_vertices[i][static_cast<size_t>(k)]] += g.barycentric[i][k];
      push_anchor(s, a);
    }
    for (Eigen::Index f = 0; f < g.triangles.rows(); ++f)
      faces.push_back({base + g.triangles(f, 0), base + g.triangles(f, 1), base + g.triangles(f, 2)});
  }
  s.canonical.resize(static_cast<Eigen::Index>(positions.size()), 3);
  for (size_t i = 0; i < positions.size(); ++i)
    s.canonical.row(static_cast<Eigen::Index>(i)) = positions[i].transpose();
  s.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      s.triangles(static_cast<Eigen::Index>(f), k) = faces[f][static_cast<size_t>(k)];
  return s;
}

ClothedSurface subdivide(const ClothedSurface& in, bool garments_only) {
  ClothedSurface s;
  s.layer_names = in.layer_names;
  s.layer = in.layer;
  s.anchor_offsets = in.anchor_offsets;
  s.anchor_vertex = in.anchor_vertex;
  s.anchor_weight = in.anchor_weight;
  std::vector<Eigen::Vector3d> positions;
  for (Eigen::Index i = 0; i < in.canonical.rows(); ++i) positions.push_back(in.canonical.row(i).transpose());
  std::unordered_map<uint64_t, int32_t> mid;
  auto midpoint = [&](int32_t a, int32_t b) {
    const auto [it, fresh] = mid.emplace(edge_key(a, b), static_cast<int32_t>(positions.size()));
    if (fresh) {
      positions.push_back(0.5 * (in.canonical.row(a) + in.canonical.row(b)).transpose());
      s.layer.push_back(in.layer[static_cast<size_t>(a)]);
      std::map<int32_t, double> anchors;
      for (int32_t e : {a, b})
        for (uint32_t k = in.anchor_offsets[static_cast<size_t>(e)];
             k < in.anchor_offsets[static_cast<size_t>(e) + 1]; ++k)
          anchors[in.anchor_vertex[k]] += 0.5 * in.anchor_weight[k];
      push_anchor(s, anchors);
    }
    return it->second;
  };
  std::vector<std::array<int32_t, 3>> faces;
  faces.reserve(4 * static_cast<size_t>(in.triangles.rows()));
  for (Eigen::Index f = 0; f < in.triangles.rows(); ++f) {
    const int32_t a = in.triangles(f, 0), b = in.triangles(f, 1), c = in.triangles(f, 2);
    if (garments_only && in.layer[static_cast<size_t>(a)] == 0) {
      faces.push_back({a, b, c});
      continue;
    }
    const int32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
    faces.push_back({a, ab, ca});
    faces.push_back({ab, b, bc});
    faces.push_back({ca, bc, c});
    faces.push_back({ab, bc, ca});
  }
  s.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      s.triangles(static_cast<Eigen::Index>(f), k) = faces[f][static_cast<size_t>(k)];
  s.canonical.resize(static_cast<Eigen::Index>(positions.size()), 3);
  for (size_t i = 0; i < positions.size(); ++i)
    s.canonical.row(static_cast<Eigen::Index>(i)) = positions[i].transpose();
  return s;
}

Vertices anchored_values(const ClothedSurface& s, const Vertices& body_values) {
  Vertices out = Vertices::Zero(static_cast<Eigen::Index>(s.vertex_count()), 3);
  for (size_t v = 0; v < s.vertex_count(); ++v)
    for (uint32_t k = s.anchor_offsets[v]; k < s.anchor_offsets[v + 1]; ++k)
      out.row(static_cast<Eigen::Index>(v)) += s.anchor_weight[k] * body_values.row(s.anchor_vertex[k]);
  return out;
}

SkinningWeights anchored_weights(const ClothedSurface& s, const SkinningWeights& body) {
  SkinningWeights w;
  w.offsets.reserve(s.vertex_count() + 1);
  for (size_t v = 0; v < s.vertex_count(); ++v) {
    std::map<int32_t, double> merged;  // ordered: the same input gives the same entry order
    for (uint32_t k = s.anchor_offsets[v]; k < s.anchor_offsets[v + 1]; ++k) {
      const auto b = static_cast<size_t>(s.anchor_vertex[k]);
      for (uint32_t e = body.offsets[b]; e < body.offsets[b + 1]; ++e)
        merged[body.joints[e]] += s.anchor_weight[k] * body.weights[e];
    }
    for (const auto& [j, x] : merged) {
      w.joints.push_back(j);
      w.weights.push_back(x);
    }
    w.offsets.push_back(static_cast<uint32_t>(w.joints.size()));
  }
  normalise_weights(w);
  return w;
}

Vertices skin_with(const Vertices& rest, const SkinningWeights& w, const Matrices4& t) {
  return skin_from_rest(rest, w, t);
}

std::vector<char> border_vertices(const Triangles& t, size_t n) {
  std::unordered_map<uint64_t, int> uses;
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++uses[edge_key(t(f, k), t(f, (k + 1) % 3))];
  std::vector<char> border(n, 0);
  for (const auto& [key, count] : uses)
    if (count == 1) {
      border[static_cast<size_t>(key >> 32)] = 1;
      border[static_cast<size_t>(key & 0xffffffffu)] = 1;
    }
  return border;
}

}  // namespace ctrlavatar::geometry
