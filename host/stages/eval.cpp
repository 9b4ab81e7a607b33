#include "host/stages/eval.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <optional>
#include <unistd.h>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/frame_posing.hpp"
#include "geometry/avatar/training_data.hpp"
#include "geometry/body/rotation.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"
#include "geometry/deform/canonical_pose.hpp"
#include "geometry/io/image_io.hpp"
#include "geometry/io/json_text.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/nearest_point.hpp"
#include "host/base/atomic_file.hpp"
#include "host/base/errors.hpp"
#include "render/preview.hpp"

namespace ctrlavatar {

namespace fs = std::filesystem;
using geometry::TriangleMesh;
using json = nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

json number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

bool in_part(const char* part, std::uint8_t label) {
  const std::string p = part;
  if (p == "all") return true;
  if (p == "hands") return label == 2 || label == 3;
  return label == 1;  // face
}

// The IoU of the axis-aligned boxes of the vertices of `part` on both meshes; NaN when either has none.
double part_box_iou(const TriangleMesh& a, const std::vector<std::uint8_t>& la, const TriangleMesh& b,
                    const std::vector<std::uint8_t>& lb, const char* part) {
  auto box = [&](const TriangleMesh& m, const std::vector<std::uint8_t>& l, double lo[3], double hi[3]) {
    bool any = false;
    for (int c = 0; c < 3; ++c) lo[c] = std::numeric_limits<double>::infinity(), hi[c] = -lo[c];
    for (size_t v = 0; v < m.vertex_count(); ++v) {
      if (!in_part(part, l[v])) continue;
      any = true;
      for (int c = 0; c < 3; ++c) {
        lo[c] = std::min(lo[c], double(m.positions[3 * v + size_t(c)]));
        hi[c] = std::max(hi[c], double(m.positions[3 * v + size_t(c)]));
      }
    }
    return any;
  };
  double alo[3], ahi[3], blo[3], bhi[3];
  if (!box(a, la, alo, ahi) || !box(b, lb, blo, bhi)) return kNaN;
  double inter = 1, va = 1, vb = 1;
  for (int c = 0; c < 3; ++c) {
    inter *= std::max(0.0, std::min(ahi[c], bhi[c]) - std::max(alo[c], blo[c]));
    va *= ahi[c] - alo[c];
    vb *= bhi[c] - blo[c];
  }
  const double uni = va + vb - inter;
  return uni > 0 ? inter / uni : kNaN;
}

std::vector<float> to_floats(const geometry::Vertices& v) {
  std::vector<float> out(size_t(v.size()));
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (int c = 0; c < 3; ++c) out[size_t(3 * i + c)] = float(v(i, c));
  return out;
}

// Part labels of `points` (V × 3): those of their nearest body vertex.
std::vector<std::uint8_t> nearest_labels(ocl::Context& ctx, const std::vector<float>& points,
                                         const std::vector<float>& body,
                                         const std::vector<geometry::BodyPart>& parts) {
  const geometry::NearestResult n = geometry::nearest_points(ctx, points, body);
  std::vector<std::uint8_t> out(n.index.size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = std::uint8_t(parts[size_t(n.index[i])]);
  return out;
}

// Host LBS of `rest` (V × 3) with the CSR weights of body vertex `source[v]` and J × 12 bones.
std::vector<float> host_lbs(const std::vector<float>& rest, const std::vector<int>& source,
                            const geometry::SkinningWeights& w, const std::vector<float>& bones) {
  std::vector<float> out(rest.size());
  for (size_t v = 0; v < rest.size() / 3; ++v) {
    const size_t b = size_t(source[v]);
    double p[3] = {0, 0, 0};
    for (uint32_t k = w.offsets[b]; k < w.offsets[b + 1]; ++k) {
      const float* t = &bones[12 * size_t(w.joints[k])];
      for (int r = 0; r < 3; ++r)
        p[r] += w.weights[k] * (double(t[4 * r]) * rest[3 * v] + double(t[4 * r + 1]) * rest[3 * v + 1] +
                                double(t[4 * r + 2]) * rest[3 * v + 2] + double(t[4 * r + 3]));
    }
    for (int r = 0; r < 3; ++r) out[3 * v + size_t(r)] = float(p[r]);
  }
  return out;
}

// The side-by-side picture: avatar (parts tinted) | scan (its colours) | avatar by distance to the scan.
geometry::RgbImage side_by_side(const TriangleMesh& avatar, const std::vector<std::uint8_t>& labels,
                                const TriangleMesh& scan, geometry::UpAxis up, const EvalRequest& r) {
  const Eigen::Matrix3d turn = geometry::up_axis_change(up, geometry::UpAxis::Y);
  auto camera = [&](const TriangleMesh& m) {
    std::vector<Eigen::Vector3d> p(m.vertex_count());
    for (size_t v = 0; v < p.size(); ++v)
      p[v] = turn * Eigen::Vector3d(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]);
    return p;
  };
  const auto pa = camera(avatar), ps = camera(scan);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto* set : {&pa, &ps})
    for (const auto& p : *set) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);

  geometry::RgbImage img;
  img.width = std::max(r.image_width, 3);
  img.height = std::max(r.image_height, 1);
  img.rgb.assign(size_t(img.width) * size_t(img.height) * 3, 255);
  std::vector<double> depth(size_t(img.width) * size_t(img.height), -std::numeric_limits<double>::infinity());
  const int panel = img.width / 3;
  const double extent = std::max({hi.x() - lo.x(), hi.y() - lo.y(), 1e-6});
  const double scale = 0.9 * std::min(double(panel), double(img.height)) / extent;
  auto draw = [&](int index, const std::vector<Eigen::Vector3d>& pts, const TriangleMesh& m,
                  const std::vector<Eigen::Vector3d>& colours, bool interpolate) {
    geometry::PreviewViewport vp;
    vp.x0 = index * panel;
    vp.x1 = (index + 1) * panel;
    vp.y0 = 0;
    vp.y1 = img.height;
    vp.scale = scale;
    vp.origin_x = vp.x0 + 0.5 * panel - scale * 0.5 * (lo.x() + hi.x());
    vp.origin_y = 0.5 * img.height + scale * 0.5 * (lo.y() + hi.y());
    geometry::PreviewShading shading;
    shading.interpolate_colours = interpolate;
    geometry::Triangles t(Eigen::Index(m.triangle_count()), 3);
    for (size_t f = 0; f < m.triangle_count(); ++f)
      for (int c = 0; c < 3; ++c) t(Eigen::Index(f), c) = int32_t(m.triangles[3 * f + size_t(c)]);
    geometry::draw_preview_mesh(pts, t, colours, vp, shading, depth, img);
  };
  std::vector<Eigen::Vector3d> ca(pa.size());
  for (size_t v = 0; v < ca.size(); ++v)
    ca[v] = labels[v] == 1   ? Eigen::Vector3d(235, 185, 150)
            : labels[v] >= 2 ? Eigen::Vector3d(150, 195, 235)
                             : Eigen::Vector3d(200, 200, 200);
  draw(0, pa, avatar, ca, false);
  std::vector<Eigen::Vector3d> cs(ps.size(), Eigen::Vector3d(200, 200, 200));
  if (scan.colors.size() == scan.positions.size())
    for (size_t v = 0; v < cs.size(); ++v)
      cs[v] = Eigen::Vector3d(scan.colors[3 * v], scan.colors[3 * v + 1], scan.colors[3 * v + 2]);
  draw(1, ps, scan, cs, true);
  // Distance of each avatar vertex to the scan surface (exact below the colour scale's top).
  const double cap = r.colour_max_mm / 1000.0;
  const std::vector<double> d = geometry::distance_to_mesh(
      geometry::mesh_vertices(avatar), geometry::mesh_vertices(scan), geometry::mesh_triangles(scan), cap);
  std::vector<Eigen::Vector3d> cd(pa.size());
  for (size_t v = 0; v < cd.size(); ++v) {
    const double t = std::clamp(d[v] / cap, 0.0, 1.0);  // blue → green → red
    cd[v] = 255.0 * Eigen::Vector3d(std::clamp(2 * t - 1, 0.0, 1.0), 1 - std::abs(2 * t - 1),
                                    std::clamp(1 - 2 * t, 0.0, 1.0));
  }
  draw(2, pa, avatar, cd, true);
  return img;
}

void write_png_atomically(const geometry::RgbImage& img, const fs::path& path) {
  fs::create_directories(path.parent_path().empty() ? fs::path(".") : path.parent_path());
  // OpenImageIO picks the format by the extension: the temporary name keeps ".png".
  const fs::path tmp =
      path.parent_path() / ("." + path.stem().string() + ".tmp-" + std::to_string(::getpid()) + ".png");
  try {
    geometry::write_png(img, tmp);
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

json parts_json(const EvalParts& p) {
  json j = json::object();
  for (size_t i = 0; i < kEvalParts.size(); ++i)
    j[kEvalParts[i]] = {{"cd_mm", number(p[i].cd_mm)},
                        {"cd_max_mm", number(p[i].cd_max_mm)},
                        {"nc", number(p[i].nc)},
                        {"iou_box", number(p[i].iou_box)},
                        {"iou_volume", number(p[i].iou_volume)}};
  return j;
}

// The synth subject's layer per canonical vertex (ground_truth/canonical_layers.json: 0 skin, > 0 a
// garment), which is also the layer of each scan vertex; empty without the file.
std::vector<long> read_layers(const fs::path& dataset) {
  const fs::path file = dataset / "ground_truth" / "canonical_layers.json";
  if (!fs::exists(file)) return {};
  std::ifstream in(file, std::ios::binary);
  json j;
  try {
    j = json::parse(geometry::read_json_text(in, file.string()));
  } catch (const json::parse_error& e) {
    throw geometry::LoadError(file.string(), "file", std::string("is not JSON (") + e.what() + ")");
  }
  if (!j.contains("layer") || !j["layer"].is_array())
    throw geometry::LoadError(file.string(), "layer", "missing or not a list");
  std::vector<long> layers;
  layers.reserve(j["layer"].size());
  for (size_t v = 0; v < j["layer"].size(); ++v) {
    if (!j["layer"][v].is_number_integer())
      throw geometry::LoadError(file.string(), "layer[" + std::to_string(v) + "]", "not an integer");
    layers.push_back(j["layer"][v].get<long>());
  }
  return layers;
}

// Garment flags for a scan of `vertices` vertices; empty when the layers are not this scan's.
std::vector<bool> garment_mask(const std::vector<long>& layers, size_t vertices) {
  if (layers.size() != vertices) return {};
  std::vector<bool> garment(vertices);
  for (size_t v = 0; v < vertices; ++v) garment[v] = layers[v] > 0;
  return garment;
}

// The vertices (V × 3 positions) within kFoldRadius of a fold joint (kFoldJoints) of a pose's
// joint worlds; with a non-empty `keep`, only those it marks.
std::vector<size_t> fold_region(const std::vector<float>& positions, const geometry::Matrices4& joint_world,
                                const std::vector<bool>& keep = {}) {
  const auto& names = geometry::smplx_joint_names();
  std::vector<Eigen::Vector3d> joints;
  for (const char* name : kFoldJoints) {
    const size_t j = static_cast<size_t>(std::find(names.begin(), names.end(), name) - names.begin());
    if (j < joint_world.size()) joints.push_back(joint_world[j].block<3, 1>(0, 3));
  }
  std::vector<size_t> pick;
  for (size_t v = 0; v < positions.size() / 3; ++v) {
    if (!keep.empty() && !keep[v]) continue;
    const Eigen::Vector3d x(positions[3 * v], positions[3 * v + 1], positions[3 * v + 2]);
    for (const auto& c : joints)
      if ((x - c).norm() < kFoldRadius) {
        pick.push_back(v);
        break;
      }
  }
  return pick;
}

// The scan vertices of the fold region (eval.hpp), as rows.
geometry::Vertices fold_points(const TriangleMesh& scan, const geometry::PosedBody& fit,
                               const std::vector<bool>& garment) {
  const std::vector<size_t> pick = fold_region(scan.positions, fit.joint_world, garment);
  geometry::Vertices out(static_cast<Eigen::Index>(pick.size()), 3);
  for (size_t i = 0; i < pick.size(); ++i)
    for (int a = 0; a < 3; ++a)
      out(static_cast<Eigen::Index>(i), a) = scan.positions[3 * pick[i] + size_t(a)];
  return out;
}

// The canonical side of EvalFrame::idn_pose_offset_mm for one avatar with an IDN: its canonical
// vertices near the fold joints in the canonical pose and their x_c at the canonical pose's condition.
struct PoseOffsetReference {
  std::vector<size_t> vertices;
  std::vector<float> rest;  // x_c(rest), V × 3
};

PoseOffsetReference pose_offset_reference(ocl::Context& ctx, geometry::AvatarPoser& poser,
                                          geometry::LoadedAvatar& a) {
  PoseOffsetReference ref;
  const std::vector<float>& x = a.canonical.positions;
  ref.vertices = fold_region(x, a.body.joint_worlds(a.body.canonical_pose));
  ref.rest = poser
                 .pose(ctx, *a.model, x, geometry::frame_condition(a.body.canonical_pose),
                       a.body.relative_bones(a.body.canonical_pose))
                 .canonical;
  return ref;
}

double pose_offset_mm(const PoseOffsetReference& ref, const std::vector<float>& canonical) {
  if (ref.vertices.empty()) return kNaN;
  double sum = 0;
  using Point = Eigen::Map<const Eigen::Vector3f>;
  for (size_t v : ref.vertices)
    sum += (Point(&canonical[3 * v]).cast<double>() - Point(&ref.rest[3 * v]).cast<double>()).norm();
  return 1000 * sum / double(ref.vertices.size());
}

double fold_distance_mm(const geometry::Vertices& points, const TriangleMesh& posed) {
  if (points.rows() == 0) return kNaN;
  const auto d = geometry::distance_to_mesh(points, geometry::mesh_vertices(posed),
                                            geometry::mesh_triangles(posed), kFoldRadius);
  double sum = 0;
  for (double x : d) sum += x;
  return 1000 * sum / double(d.size());
}

EvalPosing posing_of(const std::string& frame, const geometry::PosingReport& rep) {
  EvalPosing p;
  p.frame = frame;
  p.vertices = rep.vertices;
  p.not_converged = rep.not_converged;
  p.newton_vertices = rep.newton_vertices;
  p.iterations = rep.iterations;
  p.max_error_mm = 1000 * rep.max_error_m;
  p.mean_error_mm = 1000 * rep.mean_error_m;
  p.max_reference_error_mm = 1000 * rep.max_reference_error_m;
  p.mean_reference_error_mm = 1000 * rep.mean_reference_error_m;
  p.seconds = rep.total_seconds;
  return p;
}

std::string format_number(double x, const char* fmt) {
  if (!std::isfinite(x)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, fmt, x);
  return b;
}

}  // namespace

const EvalRow* EvalReport::row(const std::string& name) const {
  for (const auto& r : rows)
    if (r.name == name) return &r;
  return nullptr;
}

EvalParts eval_metrics(ocl::Context& ctx, const TriangleMesh& posed,
                       const std::vector<std::uint8_t>& posed_labels, const TriangleMesh& scan,
                       const std::vector<std::uint8_t>& scan_labels,
                       const geometry::MetricsOptions& options) {
  const geometry::MeshMetrics m =
      geometry::compare_meshes(posed, scan, options, &ctx, posed_labels, scan_labels);
  EvalParts out;
  for (size_t i = 0; i < kEvalParts.size(); ++i) {
    EvalPart& p = out[i];
    p = {kNaN, kNaN, kNaN, kNaN, kNaN};
    for (const auto& g : m.regions)
      if (g.region == kEvalParts[i]) p.cd_mm = g.cd_mm, p.cd_max_mm = g.cd_max_mm, p.nc = g.nc;
    if (i == 0) {
      p.iou_box = m.bbox_iou;
      p.iou_volume = m.volume_iou == -1 ? kNaN : m.volume_iou;
    } else if (std::isfinite(p.cd_mm)) {
      p.iou_box = part_box_iou(posed, posed_labels, scan, scan_labels, kEvalParts[i]);
    }
  }
  return out;
}

EvalParts eval_mean(const std::vector<EvalFrame>& frames) {
  EvalParts mean;
  for (size_t i = 0; i < kEvalParts.size(); ++i) {
    double* fields[5] = {&mean[i].cd_mm, &mean[i].cd_max_mm, &mean[i].nc, &mean[i].iou_box,
                         &mean[i].iou_volume};
    for (int k = 0; k < 5; ++k) {
      double sum = 0;
      size_t n = 0;
      for (const auto& f : frames) {
        const EvalPart& p = f.parts[i];
        const double x[5] = {p.cd_mm, p.cd_max_mm, p.nc, p.iou_box, p.iou_volume};
        if (std::isfinite(x[k])) sum += x[k], ++n;
      }
      *fields[k] = n > 0 ? sum / double(n) : kNaN;
    }
  }
  return mean;
}

EvalReport evaluate_avatar(ocl::Context& ctx, const EvalRequest& r, std::ostream& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (r.frames != "test" && r.frames != "train" && r.frames != "all")
    throw ArgumentError("eval: --frames must be test, train or all, not '" + r.frames + "'");
  // The cheap checks first (the built-in body takes seconds to build, an avatar's networks too).
  geometry::read_avatar_manifest(r.avatar);
  if (!r.baseline.empty()) geometry::read_avatar_manifest(r.baseline);
  const geometry::TrainingSubject s = geometry::prepare_training_subject(r.dataset);
  std::vector<geometry::TrainingFrame> frames;
  if (r.frames != "train") frames = s.test;
  if (r.frames != "test") frames.insert(frames.end(), s.train.begin(), s.train.end());
  if (r.frames == "all")  // by name
    std::sort(frames.begin(), frames.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  if (frames.empty())
    throw ArgumentError("eval: " + (r.dataset / "subject.json").string() + " has no " + r.frames +
                        " frames (try --frames all)");
  progress << "eval: subject " << r.dataset.string() << " (" << format_number(seconds_since(t0), "%.1f")
           << " s)" << std::endl;
  std::optional<geometry::LoadedAvatar> baseline;
  if (!r.baseline.empty()) baseline = geometry::load_avatar(ctx, r.baseline, true);
  geometry::LoadedAvatar avatar = geometry::load_avatar(ctx, r.avatar, true);
  progress << "eval: " << frames.size() << " frames; avatar " << avatar.canonical.vertex_count()
           << " vertices" << (avatar.config.idn ? "" : " (no IDN)")
           << (baseline ? ", baseline " + std::to_string(baseline->canonical.vertex_count()) + " vertices"
                        : "")
           << " (" << format_number(seconds_since(t0), "%.1f") << " s)" << std::endl;
  const geometry::CanonicalBody& body = s.body;
  EvalReport rep;
  auto check_canonical = [&](const std::string& name, const geometry::LoadedAvatar& a) {
    const json& e =
        a.manifest.results.contains("extraction") ? a.manifest.results["extraction"] : json::object();
    const double area = e.contains("area") ? e["area"].get<double>() : -1.0;
    const double discarded = e.contains("area_discarded") ? e["area_discarded"].get<double>() : 0.0;
    rep.canonical.emplace_back(
        name, geometry::check_canonical_mesh(geometry::mesh_vertices(a.canonical),
                                             geometry::mesh_triangles(a.canonical), a.body, area, discarded));
    progress << "eval: canonical mesh of the " << name << ": "
             << geometry::canonical_checks_summary(rep.canonical.back().second) << std::endl;
  };
  check_canonical("avatar", avatar);
  if (baseline) check_canonical("baseline", *baseline);

  // The oracle: the synth ground truth (zero pose) with the weights of its nearest zero-pose body vertex.
  const fs::path gt_file = r.dataset / "ground_truth" / "canonical.ply";
  std::optional<TriangleMesh> oracle_rest;
  std::vector<int> oracle_source;
  std::vector<float> zero_transforms;
  if (fs::exists(gt_file)) {
    oracle_rest = geometry::read_training_scan(s, gt_file);
    geometry::SmplxPose zero;
    zero.betas = Eigen::Map<const Eigen::VectorXd>(body.betas.data(), Eigen::Index(body.betas.size()));
    const geometry::PosedBody zero_body = body.pose(zero);
    oracle_source =
        geometry::nearest_points(ctx, oracle_rest->positions, to_floats(zero_body.vertices)).index;
    zero_transforms = body.pose_transforms(zero);
    progress << "eval: oracle " << gt_file.string() << ", " << oracle_rest->vertex_count() << " vertices ("
             << format_number(seconds_since(t0), "%.1f") << " s)" << std::endl;
  }

  const std::vector<long> layers = read_layers(r.dataset);

  geometry::PosingOptions with_delta = r.posing, without_delta = r.posing;
  with_delta.bypass_delta = false;
  without_delta.bypass_delta = true;
  geometry::AvatarPoser poser(ctx, with_delta), bypass(ctx, without_delta);
  std::optional<PoseOffsetReference> avatar_offsets, baseline_offsets;
  if (avatar.config.idn) avatar_offsets = pose_offset_reference(ctx, poser, avatar);
  if (baseline && baseline->config.idn) baseline_offsets = pose_offset_reference(ctx, poser, *baseline);

  auto add_row = [&](const std::string& name) -> EvalRow& {
    rep.rows.push_back(EvalRow{});
    rep.rows.back().name = name;
    return rep.rows.back();
  };
  add_row("avatar");
  add_row("idn_off");
  if (baseline) add_row("baseline");
  if (oracle_rest) add_row("oracle");
  // The expression's share: the avatar posed with the expression coefficients of f_cond zeroed
  // (with an IDN only: the delta is where the expression enters).
  const bool expression_row = avatar.config.idn;
  if (expression_row) add_row("expression_off");

  for (size_t fi = 0; fi < frames.size(); ++fi) {
    const geometry::TrainingFrame& f = frames[fi];
    const TriangleMesh scan = geometry::read_training_scan(s, f.scan);
    const geometry::PosedBody fit_body = body.pose(f.pose);
    const std::vector<float> fit = to_floats(fit_body.vertices);
    const std::vector<bool> garment = garment_mask(layers, scan.vertex_count());
    const geometry::Vertices folds = fold_points(scan, fit_body, garment);
    if (fi == 0) rep.fold_garment_only = !garment.empty();
    rep.fold_points += static_cast<size_t>(folds.rows());
    const auto scan_labels = nearest_labels(ctx, scan.positions, fit, body.shaped.part_labels);
    const std::vector<float> condition = geometry::frame_condition(f.pose);
    std::vector<std::uint8_t> avatar_labels;
    TriangleMesh avatar_posed;
    size_t row_index = 0;
    auto measure = [&](const TriangleMesh& posed, std::vector<std::uint8_t>* labels_out) {
      EvalRow& row = rep.rows[row_index++];
      const auto labels = nearest_labels(ctx, posed.positions, fit, body.shaped.part_labels);
      row.frames.push_back({f.name, eval_metrics(ctx, posed, labels, scan, scan_labels, r.metrics),
                            fold_distance_mm(folds, posed)});
      if (labels_out) *labels_out = labels;
      const EvalPart& a = row.frames.back().parts[0];
      progress << "eval: " << f.name << " (" << fi + 1 << "/" << frames.size() << ") " << row.name << ": CD "
               << format_number(a.cd_mm, "%.2f") << " mm, NC " << format_number(a.nc, "%.4f") << ", IoU "
               << format_number(a.iou_volume, "%.4f") << ", folds "
               << format_number(row.frames.back().fold_mm, "%.2f") << " mm" << std::endl;
    };
    auto pose = [&](geometry::AvatarPoser& p, geometry::LoadedAvatar& av, const std::vector<float>& cond,
                    std::vector<std::uint8_t>* labels_out, TriangleMesh* mesh_out,
                    const std::optional<PoseOffsetReference>& offsets) {
      TriangleMesh posed;
      posed.triangles = av.canonical.triangles;
      geometry::PosedAvatar out =
          p.pose(ctx, *av.model, av.canonical.positions, cond, av.body.relative_bones(f.pose));
      posed.positions = std::move(out.posed);
      rep.rows[row_index].posing.push_back(posing_of(f.name, out.report));
      measure(posed, labels_out);
      if (offsets)
        rep.rows[row_index - 1].frames.back().idn_pose_offset_mm = pose_offset_mm(*offsets, out.canonical);
      if (mesh_out) *mesh_out = std::move(posed);
    };
    pose(poser, avatar, condition, &avatar_labels, &avatar_posed, avatar_offsets);
    pose(bypass, avatar, condition, nullptr, nullptr, std::nullopt);
    if (baseline) pose(poser, *baseline, condition, nullptr, nullptr, baseline_offsets);
    if (oracle_rest) {
      TriangleMesh posed;
      posed.triangles = oracle_rest->triangles;
      const std::vector<float> bones =
          geometry::relative_transforms(body.pose_transforms(f.pose), zero_transforms);
      posed.positions = host_lbs(oracle_rest->positions, oracle_source, body.shaped.weights, bones);
      measure(posed, nullptr);
    }
    if (expression_row) {
      geometry::SmplxPose neutral = f.pose;
      neutral.expression.setZero();
      pose(poser, avatar, geometry::frame_condition(neutral), nullptr, nullptr, avatar_offsets);
    }
    if (!r.images.empty()) {
      const fs::path png = r.images / (f.name + ".png");
      write_png_atomically(side_by_side(avatar_posed, avatar_labels, scan, body.shaped.up, r), png);
      rep.images.push_back(png);
    }
  }
  for (auto& row : rep.rows) {
    row.mean = eval_mean(row.frames);
    // The mean of a frame number over the frames where it is finite (NaN: none).
    auto finite_mean = [&](double EvalFrame::*number) {
      double sum = 0;
      size_t n = 0;
      for (const auto& f : row.frames)
        if (std::isfinite(f.*number)) sum += f.*number, ++n;
      return n > 0 ? sum / double(n) : kNaN;
    };
    row.fold_mm = finite_mean(&EvalFrame::fold_mm);
    row.idn_pose_offset_mm = finite_mean(&EvalFrame::idn_pose_offset_mm);
  }

  // metrics.json: one object per row of the same shape, then the posing reports.
  json j;
  j["format"] = "ctrlavatar-eval";
  j["version"] = 1;
  j["avatar"] = r.avatar.string();
  j["dataset"] = r.dataset.string();
  j["baseline"] = r.baseline.empty() ? json(nullptr) : json(r.baseline.string());
  j["frames_selected"] = r.frames;
  j["metrics_options"] = {
      {"samples", r.metrics.samples}, {"seed", r.metrics.seed}, {"volume_samples", r.metrics.volume_samples}};
  json rows = json::array();
  for (const auto& row : rep.rows) {
    json fr = json::array();
    for (const auto& f : row.frames) {
      json o = parts_json(f.parts);
      o["frame"] = f.frame;
      o["folds"] = {{"mean_mm", number(f.fold_mm)}, {"idn_pose_offset_mm", number(f.idn_pose_offset_mm)}};
      fr.push_back(o);
    }
    json mean = parts_json(row.mean);
    mean["folds"] = {{"mean_mm", number(row.fold_mm)},
                     {"idn_pose_offset_mm", number(row.idn_pose_offset_mm)}};
    rows.push_back({{"name", row.name}, {"frames", fr}, {"mean", mean}});
  }
  j["rows"] = rows;
  // The fold region's summary: what the avatar removes of the distance pure LBS leaves there.
  const EvalRow *av = rep.row("avatar"), *base = rep.row("baseline"), *oracle = rep.row("oracle");
  json fold = {{"radius_m", kFoldRadius},
               {"joints", kFoldJoints},
               {"garment_only", rep.fold_garment_only},
               {"points", rep.fold_points}};
  for (const auto& row : rep.rows) fold[row.name + "_mm"] = number(row.fold_mm);
  fold["removed_fraction_of_oracle"] =
      oracle && av ? number(1 - av->fold_mm / oracle->fold_mm) : json(nullptr);
  fold["below_baseline"] = base && av && std::isfinite(av->fold_mm) && std::isfinite(base->fold_mm)
                               ? json(av->fold_mm < base->fold_mm)
                               : json(nullptr);
  fold["avatar_idn_pose_offset_mm"] = av ? number(av->idn_pose_offset_mm) : json(nullptr);
  j["folds"] = fold;
  json canonical = json::object();
  for (const auto& [name, c] : rep.canonical) canonical[name] = c.to_json();
  j["canonical"] = canonical;
  json posing = json::object();
  for (const auto& row : rep.rows) {
    if (row.posing.empty()) continue;
    json fr = json::array();
    for (const auto& p : row.posing)
      fr.push_back({{"frame", p.frame},
                    {"vertices", p.vertices},
                    {"not_converged", p.not_converged},
                    {"newton_vertices", p.newton_vertices},
                    {"iterations", p.iterations},
                    {"max_error_mm", number(p.max_error_mm)},
                    {"mean_error_mm", number(p.mean_error_mm)},
                    {"max_reference_error_mm", number(p.max_reference_error_mm)},
                    {"mean_reference_error_mm", number(p.mean_reference_error_mm)},
                    {"seconds", p.seconds}});
    posing[row.name] = fr;
  }
  j["posing"] = posing;
  json images = json::array();
  for (const auto& p : rep.images) images.push_back(p.string());
  j["images"] = images;
  j["distance_colour_max_mm"] = r.colour_max_mm;
  rep.json = j;

  // The table: the mean of each row and part, then the posing summary.
  std::string& t = rep.table;
  char line[256];
  std::snprintf(line, sizeof line, "eval: %zu %s frame%s of %s\n", frames.size(), r.frames.c_str(),
                frames.size() == 1 ? "" : "s", r.dataset.string().c_str());
  t += line;
  t += "row            part      CD mm  CD-MAX mm       NC  IoU box  IoU vol\n";
  for (const auto& row : rep.rows)
    for (size_t i = 0; i < kEvalParts.size(); ++i) {
      const EvalPart& p = row.mean[i];
      std::snprintf(line, sizeof line, "%-14s %-6s %9s %10s %8s %8s %8s\n", i == 0 ? row.name.c_str() : "",
                    kEvalParts[i], format_number(p.cd_mm, "%.3f").c_str(),
                    format_number(p.cd_max_mm, "%.3f").c_str(), format_number(p.nc, "%.4f").c_str(),
                    format_number(p.iou_box, "%.4f").c_str(), format_number(p.iou_volume, "%.4f").c_str());
      t += line;
    }
  {
    std::string fl = "folds (" + std::string(rep.fold_garment_only ? "garment " : "scan ") +
                     "vertices within " + format_number(100 * kFoldRadius, "%.0f") +
                     " cm of the elbows and knees, mean distance):";
    for (const auto& row : rep.rows) fl += " " + row.name + " " + format_number(row.fold_mm, "%.2f") + " mm";
    if (oracle && av && std::isfinite(av->fold_mm) && std::isfinite(oracle->fold_mm) && oracle->fold_mm > 0)
      fl += "; the avatar removes " + format_number(100 * (1 - av->fold_mm / oracle->fold_mm), "%.0f") +
            "% of what LBS leaves (the oracle's)";
    if (av && std::isfinite(av->idn_pose_offset_mm))
      fl += "; the IDN's offset there moves " + format_number(av->idn_pose_offset_mm, "%.2f") +
            " mm with the pose (from the canonical pose's)";
    t += fl + "\n";
  }
  for (const auto& [name, c] : rep.canonical)
    t += "canonical " + name + ": " + geometry::canonical_checks_summary(c) + "\n";
  for (const auto& row : rep.rows) {
    if (row.posing.empty()) continue;
    size_t nc = 0, v = 0;
    double max_err = 0, max_ref = 0;
    for (const auto& p : row.posing) {
      nc += p.not_converged;
      v += p.vertices;
      max_err = std::max(max_err, p.max_error_mm);
      max_ref = std::max(max_ref, p.max_reference_error_mm);
    }
    std::snprintf(line, sizeof line,
                  "posing %-8s %zu of %zu vertices not converged; round trip max %.4f mm (reference one "
                  "step: %.4f mm)\n",
                  row.name.c_str(), nc, v, max_err, max_ref);
    t += line;
  }
  if (!r.out.empty()) write_file_atomically(r.out, j.dump(1) + "\n");
  rep.seconds = seconds_since(t0);
  return rep;
}

}  // namespace ctrlavatar
