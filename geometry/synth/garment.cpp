#include "geometry/synth/garment.hpp"

#include <stdexcept>

namespace ctrlavatar::geometry {

namespace {

struct TriangleFrame {
  Eigen::Vector3d t, b, n;
};

TriangleFrame triangle_frame(const Eigen::Vector3d& v0, const Eigen::Vector3d& v1,
                             const Eigen::Vector3d& v2) {
  TriangleFrame f;
  f.t = (v1 - v0).normalized();
  f.n = (v1 - v0).cross(v2 - v0).normalized();
  f.b = f.n.cross(f.t);
  return f;
}

Eigen::Vector3d surface_point(const GarmentLayer& g, size_t i, const Vertices& body) {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k)
    p += g.barycentric[i][k] * body.row(g.body_vertices[i][static_cast<size_t>(k)]).transpose();
  return p;
}

double along(const Eigen::Vector3d& x, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d d = b - a;
  return (x - a).dot(d) / std::max(d.squaredNorm(), 1e-30);
}

}  // namespace

void check_fits(const GarmentLayer& g, const BodyModel& body) {
  const std::string who = "garment '" + g.name + "'";
  if (g.body_vertex_count != body.vertex_count())
    throw std::invalid_argument(who + " is bound to a body of " + std::to_string(g.body_vertex_count) +
                                " vertices; the body '" + body.name + "' has " +
                                std::to_string(body.vertex_count()));
  const size_t n = g.vertex_count();
  if (g.barycentric.size() != n || static_cast<size_t>(g.offset.rows()) != n ||
      static_cast<size_t>(g.offset_local.rows()) != n ||
      (!g.body_triangle.empty() && g.body_triangle.size() != n))
    throw std::invalid_argument(who + ": per-vertex arrays of different lengths");
  for (size_t i = 0; i < n; ++i) {
    for (int32_t v : g.body_vertices[i])
      if (v < 0 || static_cast<size_t>(v) >= body.vertex_count())
        throw std::invalid_argument(who + ": vertex " + std::to_string(i) + " names body vertex " +
                                    std::to_string(v) + " (out of range)");
    if (g.body_triangle.empty() || g.body_triangle[i] < 0) continue;
    const auto t = g.body_triangle[i];
    if (t >= body.triangles.rows())
      throw std::invalid_argument(who + ": vertex " + std::to_string(i) + " names body triangle " +
                                  std::to_string(t) + " (out of range)");
    for (int k = 0; k < 3; ++k)
      if (body.triangles(t, k) != g.body_vertices[i][static_cast<size_t>(k)])
        throw std::invalid_argument(who + ": vertex " + std::to_string(i) + ": body triangle " +
                                    std::to_string(t) + " does not have the vertices of body_vertices");
  }
  for (Eigen::Index f = 0; f < g.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (g.triangles(f, k) < 0 || static_cast<size_t>(g.triangles(f, k)) >= n)
        throw std::invalid_argument(who + ": face " + std::to_string(f) +
                                    " indexes past the garment's vertices");
  for (int32_t v : g.hidden_body_vertices)
    if (v < 0 || static_cast<size_t>(v) >= body.vertex_count())
      throw std::invalid_argument(who + ": hidden body vertex " + std::to_string(v) + " is out of range");
}

Vertices garment_rest_positions(const GarmentLayer& g, const Vertices& body_rest) {
  Vertices p(static_cast<Eigen::Index>(g.vertex_count()), 3);
  for (size_t i = 0; i < g.vertex_count(); ++i)
    p.row(static_cast<Eigen::Index>(i)) =
        (surface_point(g, i, body_rest) + g.offset.row(static_cast<Eigen::Index>(i)).transpose()).transpose();
  return p;
}

Vertices garment_posed_by_triangles(const GarmentLayer& g, const Vertices& posed) {
  Vertices p(static_cast<Eigen::Index>(g.vertex_count()), 3);
  for (size_t i = 0; i < g.vertex_count(); ++i) {
    const auto& v = g.body_vertices[i];
    const TriangleFrame f = triangle_frame(posed.row(v[0]), posed.row(v[1]), posed.row(v[2]));
    const auto o = g.offset_local.row(static_cast<Eigen::Index>(i));
    p.row(static_cast<Eigen::Index>(i)) =
        (surface_point(g, i, posed) + o(0) * f.t + o(1) * f.b + o(2) * f.n).transpose();
  }
  return p;
}

void fill_local_offsets(GarmentLayer& g, const Vertices& rest) {
  g.offset_local.resize(static_cast<Eigen::Index>(g.vertex_count()), 3);
  for (size_t i = 0; i < g.vertex_count(); ++i) {
    const auto& v = g.body_vertices[i];
    const TriangleFrame f = triangle_frame(rest.row(v[0]), rest.row(v[1]), rest.row(v[2]));
    const Eigen::Vector3d o = g.offset.row(static_cast<Eigen::Index>(i)).transpose();
    g.offset_local.row(static_cast<Eigen::Index>(i)) << o.dot(f.t), o.dot(f.b), o.dot(f.n);
  }
}

const char* garment_kind_name(GarmentKind kind) {
  return kind == GarmentKind::LongSleeveTop ? "long-sleeve top" : "trousers";
}

GarmentLayer make_procedural_garment(const BodyModel& body, const BodyRegions& r, GarmentKind kind,
                                     const ProceduralGarmentOptions& options) {
  using namespace smplx_joint;
  const double s = r.scale;
  const Eigen::MatrixXd seg = segment_weights(r, body.weights);
  const Vertices& x = body.template_vertices;
  const Eigen::Vector3d pelvis_p = r.rest_position(pelvis), neck_p = r.rest_position(neck);
  const double h_pelvis = r.height_of(pelvis_p);
  const size_t nv = body.vertex_count();
  std::vector<char> in(nv, 0);
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = x.row(static_cast<Eigen::Index>(v)).transpose();
    Eigen::Index dom_i = 0;
    seg.row(static_cast<Eigen::Index>(v)).maxCoeff(&dom_i);
    const auto dom = static_cast<Segment>(dom_i);
    const double h = r.height_of(p);
    const bool left = (p - pelvis_p).dot(r.left) > 0;
    if (kind == GarmentKind::LongSleeveTop) {
      const bool neckline =
          (dom == Segment::Torso || dom == Segment::Neck) && (p - neck_p).norm() < 0.085 * s;
      if (dom == Segment::Torso || dom == Segment::Pelvis || dom == Segment::Thigh)
        in[v] = h > h_pelvis - 0.05 * s && !neckline;
      else if (dom == Segment::UpperArm)
        in[v] = 1;
      else if (dom == Segment::Forearm)
        in[v] = along(p, r.rest_position(left ? left_elbow : right_elbow),
                      r.rest_position(left ? left_wrist : right_wrist)) < 0.8;
    } else {
      if (dom == Segment::Torso || dom == Segment::Pelvis || dom == Segment::Thigh)
        in[v] = h < h_pelvis + 0.07 * s;
      else if (dom == Segment::Shin)
        in[v] = along(p, r.rest_position(left ? left_knee : right_knee),
                      r.rest_position(left ? left_ankle : right_ankle)) < 0.88;
    }
  }
  // Faces with all three corners inside; a vertex is hidden when every face around it is taken.
  std::vector<int> faces;
  std::vector<char> has_outside_face(nv, 0);
  for (Eigen::Index f = 0; f < body.triangles.rows(); ++f) {
    const bool all = in[static_cast<size_t>(body.triangles(f, 0))] &&
                     in[static_cast<size_t>(body.triangles(f, 1))] &&
                     in[static_cast<size_t>(body.triangles(f, 2))];
    if (all)
      faces.push_back(static_cast<int>(f));
    else
      for (int k = 0; k < 3; ++k) has_outside_face[static_cast<size_t>(body.triangles(f, k))] = 1;
  }
  const double thickness =
      options.thickness > 0 ? options.thickness : (kind == GarmentKind::LongSleeveTop ? 0.013 : 0.007) * s;
  const Vertices normals = vertex_normals(x, body.triangles);

  GarmentLayer g;
  g.name = kind == GarmentKind::LongSleeveTop ? "top" : "trousers";
  g.body_vertex_count = nv;
  std::vector<int32_t> index(nv, -1);
  g.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  std::vector<Eigen::Vector3d> offsets;
  for (size_t i = 0; i < faces.size(); ++i) {
    const int f = faces[i];
    for (int k = 0; k < 3; ++k) {
      const int32_t v = body.triangles(f, k);
      if (index[static_cast<size_t>(v)] < 0) {
        index[static_cast<size_t>(v)] = static_cast<int32_t>(g.body_vertices.size());
        // Bound to this face with the vertex first: bary (1, 0, 0), so the garment vertex sits
        // exactly over the body vertex.
        g.body_vertices.push_back({v, body.triangles(f, (k + 1) % 3), body.triangles(f, (k + 2) % 3)});
        g.body_triangle.push_back(-1);  // corners rotated: not the body face's own order
        g.barycentric.emplace_back(1.0, 0.0, 0.0);
        offsets.push_back(thickness * normals.row(v).transpose());
        if (!has_outside_face[static_cast<size_t>(v)]) g.hidden_body_vertices.push_back(v);
      }
      g.triangles(static_cast<Eigen::Index>(i), k) = index[static_cast<size_t>(v)];
    }
  }
  g.offset.resize(static_cast<Eigen::Index>(offsets.size()), 3);
  for (size_t i = 0; i < offsets.size(); ++i)
    g.offset.row(static_cast<Eigen::Index>(i)) = offsets[i].transpose();
  fill_local_offsets(g, x);
  return g;
}

}  // namespace ctrlavatar::geometry
