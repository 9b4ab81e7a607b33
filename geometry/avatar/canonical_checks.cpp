// The canonical mesh's acceptance checks. See canonical_checks.hpp.
#include "geometry/avatar/canonical_checks.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

#include "geometry/body/smplx_model.hpp"
#include "geometry/mesh/mesh_topology.hpp"

namespace ctrlavatar::geometry {
namespace {

Eigen::Vector3d joint_position(const CanonicalBody& body, const std::string& name) {
  try {
    return body.canonical_joint(name);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("canonical checks: ") + e.what());
  }
}

double finger_reach(const CanonicalBody& body, const std::string& side) {
  const char* order[] = {"index1", "middle1", "ring1", "pinky1"};
  double sum = 0;
  for (int k = 0; k < 3; ++k)
    sum += (joint_position(body, side + "_" + order[k]) - joint_position(body, side + "_" + order[k + 1]))
               .norm();
  return 1.5 * sum / 3;
}

}  // namespace

std::vector<FingerChain> canonical_fingers(const CanonicalBody& body, const std::string& side) {
  std::vector<FingerChain> out;
  for (const char* finger : {"thumb", "index", "middle", "ring", "pinky"}) {
    const std::string f = side + "_" + finger;
    FingerChain c;
    if (std::string(finger) == "thumb") {
      c.points = {joint_position(body, f + "2"), joint_position(body, f + "3")};
    } else {
      c.points = {joint_position(body, f + "1"), joint_position(body, f + "2"),
                  joint_position(body, f + "3")};
    }
    const size_t n = c.points.size();
    c.points.push_back(c.points[n - 1] + (c.points[n - 1] - c.points[n - 2]));  // the tip
    out.push_back(std::move(c));
  }
  return out;
}

CanonicalChecks check_canonical_mesh(const Vertices& vertices, const Triangles& triangles,
                                     const CanonicalBody& body, double area, double area_discarded,
                                     const CanonicalThresholds& thresholds) {
  CanonicalChecks c;
  c.thresholds = thresholds;
  if (area < 0) {
    area = 0;
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
      const Eigen::Vector3d a = vertices.row(triangles(f, 0)).transpose(),
                            b = vertices.row(triangles(f, 1)).transpose(),
                            d = vertices.row(triangles(f, 2)).transpose();
      area += 0.5 * (b - a).cross(d - a).norm();
    }
  }
  c.kept_area_fraction = area + area_discarded > 0 ? area / (area + area_discarded) : 0.0;
  const MeshTopology t = mesh_topology(triangles);
  c.euler_characteristic = t.euler_characteristic();
  c.boundary_edges = t.boundary_edges;
  c.non_manifold_edges = t.non_manifold_edges;
  if (c.kept_area_fraction < thresholds.min_kept_area_fraction)
    c.failures.push_back("the kept component holds " + std::to_string(100 * c.kept_area_fraction) +
                         "% of the extracted area (< " +
                         std::to_string(100 * thresholds.min_kept_area_fraction) + "%)");
  if (c.euler_characteristic != thresholds.euler_characteristic || !t.closed_manifold())
    c.failures.push_back("the surface has Euler characteristic " + std::to_string(c.euler_characteristic) +
                         (t.closed_manifold() ? "" : " and is not a closed manifold") +
                         " (a closed sphere has " + std::to_string(thresholds.euler_characteristic) + ")");
  const char* sides[] = {"left", "right"};
  for (int h = 0; h < 2; ++h) {
    FingerCutOptions o;
    o.reach = finger_reach(body, sides[h]);
    c.hands[static_cast<size_t>(h)] = {
        sides[h], cut_fingers(vertices, triangles, canonical_fingers(body, sides[h]), o)};
    const FingerCut& cut = c.hands[static_cast<size_t>(h)].cut;
    if (!cut.separate() || cut.pieces != thresholds.fingers_per_hand) {
      c.failures.push_back(std::string("the ") + sides[h] + " hand cut beyond its knuckles falls into " +
                           std::to_string(cut.pieces) + " piece(s), " + std::to_string(cut.fingers_apart()) +
                           " finger(s) apart (want " + std::to_string(thresholds.fingers_per_hand) + ")");
    }
  }
  return c;
}

std::string canonical_checks_summary(const CanonicalChecks& c) {
  char head[160];
  std::snprintf(head, sizeof head,
                "kept %.2f%% of the area, Euler %ld%s, fingers apart:", 100 * c.kept_area_fraction,
                c.euler_characteristic, c.boundary_edges + c.non_manifold_edges > 0 ? " (not closed)" : "");
  std::string s = head;
  for (const auto& h : c.hands) {
    s += " " + h.side + " " + std::to_string(h.cut.fingers_apart()) + "/" +
         std::to_string(h.cut.piece_of_finger.size()) + " (" + std::to_string(h.cut.pieces) + " pieces)";
    if (&h != &c.hands.back()) s += ",";
  }
  return s + (c.failures.empty() ? ": pass" : ": FAIL");
}

nlohmann::json CanonicalChecks::to_json() const {
  nlohmann::json hands_json = nlohmann::json::object();
  for (const auto& h : hands) {
    nlohmann::json areas = nlohmann::json::array();
    for (double a : h.cut.piece_area) areas.push_back(a);
    hands_json[h.side] = {{"pieces", h.cut.pieces},
                          {"crumbs", h.cut.crumbs},
                          {"fingers_apart", h.cut.fingers_apart()},
                          {"separate", h.cut.separate()},
                          {"piece_of_finger", h.cut.piece_of_finger},
                          {"piece_area", areas}};
  }
  return {{"kept_area_fraction", kept_area_fraction},
          {"euler_characteristic", euler_characteristic},
          {"boundary_edges", boundary_edges},
          {"non_manifold_edges", non_manifold_edges},
          {"hands", hands_json},
          {"thresholds",
           {{"min_kept_area_fraction", thresholds.min_kept_area_fraction},
            {"euler_characteristic", thresholds.euler_characteristic},
            {"fingers_per_hand", thresholds.fingers_per_hand}}},
          {"failures", failures},
          {"passed", failures.empty()}};
}

}  // namespace ctrlavatar::geometry
