#pragma once
// Do a mesh's fingers come apart where they should? (issue 17: "each hand cut just beyond the
// knuckles falls into five finger pieces"). Marching cubes at a few millimetres per cell can weld
// neighbouring fingers with a web, or lose a thin one; a pose moves such a web with both fingers.
//
// Each finger f is a chain of points c_0 (its knuckle) … c_n (its tip). Every vertex x belongs to
// the finger whose chain is nearest, f(x) = argmin_f d(x, chain_f), if that distance is ≤ reach;
// it lies beyond the cut when (x − k_f)·u_f > 0, with u_f = (c_1 − c_0)/|c_1 − c_0| and the cut
// point k_f = c_0 + cut_fraction·(c_1 − c_0). The cut surface is the triangles whose three vertices
// lie beyond their fingers' cuts; its components (through shared edges) with at least
// min_piece_fraction of its area are the pieces. A finger's piece is the one holding most of the
// area of the cut triangles that belong to it. The fingers are separate when there are as many
// pieces as fingers and every finger has a piece of its own: a web makes two fingers share one, a
// lost finger has none.
// The reach has to be wider than the gap between two fingers (a web midway between them must be
// seen) and narrower than the distance to the rest of the body beyond the cut.
#include <vector>

#include <Eigen/Core>

#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

struct FingerChain {
  std::vector<Eigen::Vector3d> points;  // knuckle first, tip last; at least two
};

struct FingerCutOptions {
  double reach = 0;                  // model units; > 0
  double cut_fraction = 0.5;         // of the first segment beyond the knuckle, in [0, 1)
  double min_piece_fraction = 0.02;  // of the cut surface's area: smaller components are crumbs
};

struct FingerCut {
  int pieces = 0;                    // components with ≥ min_piece_fraction of the cut area
  int crumbs = 0;                    // the smaller components
  std::vector<int> piece_of_finger;  // per finger: its piece index, −1 when none of it was cut
  std::vector<double> piece_area;    // per piece, model units²
  double cut_area = 0;
  int fingers_apart() const;  // fingers in a piece that no other finger shares
  bool separate() const;      // pieces == fingers == fingers_apart()
};

// Throws std::invalid_argument for a chain of fewer than two points, a zero first segment, a
// non-positive reach, a cut fraction outside [0, 1) or a triangle indexing past the vertices.
FingerCut cut_fingers(const Vertices& vertices, const Triangles& triangles,
                      const std::vector<FingerChain>& fingers, const FingerCutOptions& options);

}  // namespace ctrlavatar::geometry
