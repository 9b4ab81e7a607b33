#pragma once
// A garment as a layer bound to a body: each garment vertex hangs off one body triangle by
// barycentric weights plus an offset, so it follows the body wherever the body goes. At rest
//   p = Σ_k bary_k · body[v_k] + offset                       (offset in the model frame)
// and re-posed from a posed body by the triangle's own frame
//   p = Σ_k bary_k · v_k + a·t + b·(n × t) + c·n,  t = |v1 − v0|, n = |(v1 − v0) × (v2 − v0)|
// with (a, b, c) = offset_local. This is the binding of the CC0 MakeHuman garments
// (geometry/synth/garment_binding_io.hpp, docs/formats.md) and of the procedural garments below, which
// are cut from the body's own triangles by segment (geometry/synth/body_regions.hpp) and pushed out
// along the vertex normals, with open borders at the neck, cuffs, hem, waist and ankles.
#include <array>
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/synth/body_regions.hpp"

namespace ctrlavatar::geometry {

struct GarmentLayer {
  std::string name;
  size_t body_vertex_count = 0;                       // the body it was bound to
  std::vector<std::array<int32_t, 3>> body_vertices;  // per garment vertex: a body triangle's vertices
  std::vector<int32_t> body_triangle;         // per garment vertex: that triangle's index (-1: unknown)
  std::vector<Eigen::Vector3d> barycentric;   // per garment vertex, sums to 1
  Vertices offset;                            // per garment vertex, model frame
  Vertices offset_local;                      // per garment vertex, (t, b, n) frame of its triangle
  Triangles triangles;                        // the garment's faces, counter-clockwise from outside
  std::vector<int32_t> hidden_body_vertices;  // body vertices the garment covers (not seen in a scan)

  size_t vertex_count() const { return body_vertices.size(); }
};

// Throws std::invalid_argument naming the layer when it does not fit this body (vertex count,
// indices, a body_triangle whose vertices differ from body_vertices).
void check_fits(const GarmentLayer& layer, const BodyModel& body);

// Rest positions from the model-frame offsets.
Vertices garment_rest_positions(const GarmentLayer& layer, const Vertices& body_rest);
// Positions re-posed from a posed body through the triangle frames (offset_local).
Vertices garment_posed_by_triangles(const GarmentLayer& layer, const Vertices& posed_body);
// offset_local from offset, in the rest triangles' frames (for layers made in code).
void fill_local_offsets(GarmentLayer& layer, const Vertices& body_rest);

enum class GarmentKind { LongSleeveTop, Trousers };
const char* garment_kind_name(GarmentKind kind);

struct ProceduralGarmentOptions {
  double thickness = 0.0;  // offset along the vertex normal, model units; 0: the kind's default
};

// A garment cut from the body's triangles: the long-sleeve top covers torso, shoulders and arms
// down to 80% of the forearm, and the hips down to 5 cm below the pelvis joint, minus a
// neckline; the trousers cover the pelvis, waist up to 7 cm above the pelvis joint, and the legs
// down to 88% of the shin. Distances are for a 1.70 m body and scale with its height. Default
// thickness: 13 mm (top, the outer layer), 7 mm (trousers).
GarmentLayer make_procedural_garment(const BodyModel& body, const BodyRegions& regions, GarmentKind kind,
                                     const ProceduralGarmentOptions& options = {});

}  // namespace ctrlavatar::geometry
