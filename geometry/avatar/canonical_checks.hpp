#pragma once
// The canonical mesh's acceptance (issue 17), measured once when train-geometry extracts it and
// kept in avatar.json's results: the kept component holds ≥ 99% of the extracted area, the
// surface is one closed sphere (Euler characteristic 2), and each hand cut just beyond its
// knuckles falls into five finger pieces (geometry/mesh/finger_cut.hpp).
// The fingers come from the body's canonical joints (SMPL-X layout): index, middle, ring and pinky
// from joint 1 (the knuckle) through 2 and 3 to a tip one more segment on; the thumb from joint 2
// (its knuckle; thumb1 sits in the palm). The cut lies halfway along the first segment. The reach
// is 1.5× the mean spacing of neighbouring knuckles, so a web midway between two fingers is seen
// and nothing beyond the palm's other side is.
#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/avatar/training_data.hpp"
#include "geometry/mesh/finger_cut.hpp"
#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::geometry {

struct CanonicalThresholds {
  double min_kept_area_fraction = 0.99;
  long euler_characteristic = 2;
  int fingers_per_hand = 5;
};

struct HandCheck {
  std::string side;  // "left", "right"
  FingerCut cut;
};

struct CanonicalChecks {
  double kept_area_fraction = 1;  // of the marched area (extraction's report)
  long euler_characteristic = 0;
  size_t boundary_edges = 0, non_manifold_edges = 0;
  std::array<HandCheck, 2> hands;
  CanonicalThresholds thresholds;
  std::vector<std::string> failures;  // empty: every threshold met
  nlohmann::json to_json() const;
};

// The finger chains of one hand ("left" or "right") in the canonical pose.
std::vector<FingerChain> canonical_fingers(const CanonicalBody& body, const std::string& side);

// area and area_discarded as extraction reports them (the marched surface's kept and discarded
// area; area < 0: the mesh's own area, for an avatar whose extraction record lacks it).
CanonicalChecks check_canonical_mesh(const Vertices& vertices, const Triangles& triangles,
                                     const CanonicalBody& body, double area, double area_discarded,
                                     const CanonicalThresholds& thresholds = {});

// One line: "kept 100.00% of the area, Euler 2, fingers apart: left 5/5, right 5/5: pass".
std::string canonical_checks_summary(const CanonicalChecks& checks);

}  // namespace ctrlavatar::geometry
