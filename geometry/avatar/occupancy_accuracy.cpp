#include "geometry/avatar/occupancy_accuracy.hpp"

#include "geometry/mesh/mesh_distance.hpp"

namespace ctrlavatar::geometry {

OccupancyAccuracy occupancy_accuracy(ocl::Context& ctx, AvatarModel& model, const TrainingSubject& subject,
                                     const std::vector<TrainingFrame>& frames,
                                     const AccuracyOptions& options) {
  OccupancyAccuracy acc;
  size_t inside_hit = 0, outside_hit = 0;
  SamplingSettings settings;
  settings.body = options.points_per_frame * 2 / 3;
  settings.face = options.points_per_frame - settings.body;
  settings.hand_each = settings.uniform = settings.surface = 0;
  settings.seed = options.seed;
  FrameSettings only_occupancy;
  only_occupancy.normal_points = only_occupancy.surface_vertices = only_occupancy.bone_points_per_bone = 0;
  only_occupancy.body_surface_vertices = 0;
  SampleCache no_cache{std::filesystem::path()};
  OccupancyPath path(ctx, options.broyden);
  for (size_t i = 0; i < frames.size(); ++i) {
    const GeometryFrame f =
        make_geometry_frame(ctx, subject, frames[i], 1000000 + i, settings, only_occupancy, no_cache);
    const TriangleMesh scan = read_training_scan(subject, frames[i].scan);
    const size_t P = f.x_d.size() / 3;
    Vertices points(Eigen::Index(P), 3), sv(Eigen::Index(scan.vertex_count()), 3);
    for (size_t p = 0; p < P; ++p)
      for (int a = 0; a < 3; ++a) points(Eigen::Index(p), a) = f.x_d[3 * p + size_t(a)];
    for (size_t v = 0; v < scan.vertex_count(); ++v)
      for (int a = 0; a < 3; ++a) sv(Eigen::Index(v), a) = scan.positions[3 * v + size_t(a)];
    Triangles st(Eigen::Index(scan.triangles.size() / 3), 3);
    for (size_t t = 0; t < scan.triangles.size() / 3; ++t)
      for (int a = 0; a < 3; ++a) st(Eigen::Index(t), a) = int(scan.triangles[3 * t + size_t(a)]);
    const auto distance = distance_to_mesh(points, sv, st, 2.0 * options.band);

    ocl::Buffer<float> bones(ctx, f.bones, "accuracy bones"),
        inverse(ctx, invert_affine12(f.bones), "accuracy inverse bones"), xd(ctx, f.x_d, "accuracy x_d");
    ocl::Buffer<int> init(ctx, f.init_bones, "accuracy init bones");
    const auto logits = path.forward(ctx, model, bones, inverse, xd, P, init, f.inits, f.condition, false)
                            .download(ctx.queue());
    for (size_t p = 0; p < P; ++p) {
      if (!(distance[p] <= options.band)) continue;
      if (logits[p] <= -99.0f) ++acc.no_root;
      if (f.inside[p] > 0.5f) {
        ++acc.inside;
        inside_hit += logits[p] > 0 ? 1 : 0;
      } else {
        ++acc.outside;
        outside_hit += logits[p] <= 0 ? 1 : 0;
      }
    }
  }
  acc.inside_rate = acc.inside ? double(inside_hit) / double(acc.inside) : 0;
  acc.outside_rate = acc.outside ? double(outside_hit) / double(acc.outside) : 0;
  acc.balanced = 0.5 * (acc.inside_rate + acc.outside_rate);
  return acc;
}

}  // namespace ctrlavatar::geometry
