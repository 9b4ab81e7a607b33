#pragma once
// The canonical clothed surface: the body's visible skin plus its garment layers as one mesh,
// every vertex following a small set of body vertices (its anchors), from which it takes its
// skinning weights and expression offsets. The scans of `ctrlavatar synth` are this surface
// posed (LBS) plus pose-dependent folds and expression; its rest shape is their ground truth.
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/synth/garment.hpp"
#include "geometry/body/kinematics.hpp"

namespace ctrlavatar::geometry {

struct ClothedSurface {
  Vertices canonical;  // rest positions, model frame
  Triangles triangles;
  std::vector<uint8_t> layer;            // per vertex: 0 skin, k + 1 garment k
  std::vector<std::string> layer_names;  // "skin", then the garments' names
  // Per vertex v, anchors [anchor_offsets[v], anchor_offsets[v+1]): body vertex and weight (sum 1).
  std::vector<uint32_t> anchor_offsets{0};
  std::vector<int32_t> anchor_vertex;
  std::vector<double> anchor_weight;

  size_t vertex_count() const { return static_cast<size_t>(canonical.rows()); }
};

// Skin = the body's faces that touch no vertex a garment hides (and only the vertices they use);
// then each garment placed on the body's template by its triangle frames (offset_local), which
// are its rest positions on the body it was bound to (and follow any template with the same triangles).
// Throws std::invalid_argument if a garment does not fit.
ClothedSurface assemble_clothed_surface(const BodyModel& body, const std::vector<GarmentLayer>& garments);

// Midpoint subdivision: one new vertex per edge, four faces per face (4× denser, same shape);
// new vertices anchor to both ends' anchors by halves. Open borders stay open. With
// `garments_only`, the skin keeps its faces: layers share no vertices, so no cracks appear.
ClothedSurface subdivide(const ClothedSurface& surface, bool garments_only = false);

// Per-vertex values of the body (body vertices × 3) carried to the surface through the anchors.
Vertices anchored_values(const ClothedSurface& surface, const Vertices& body_values);
// The surface's skinning weights: Σ anchor weight × the anchor's body weights (merged per joint).
SkinningWeights anchored_weights(const ClothedSurface& surface, const SkinningWeights& body_weights);

// x_v = Σ_j w_vj T_j [rest_v; 1] for any vertex set with its own weights.
Vertices skin_with(const Vertices& rest, const SkinningWeights& weights, const Matrices4& transforms);

// 1 for every vertex on an open border (an edge used by one face).
std::vector<char> border_vertices(const Triangles& triangles, size_t vertex_count);

}  // namespace ctrlavatar::geometry
