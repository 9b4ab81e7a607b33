#include "geometry/dataset/point_sampling.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "geometry/mesh/nearest_point.hpp"
#include "host/base/cache_dir.hpp"
#include "geometry/mesh/winding_number.hpp"
#include "host/base/atomic_file.hpp"
#include "host/base/sha256.hpp"

namespace ctrlavatar::geometry {
namespace {

// Area-weighted triangle choice by inverse CDF, uniform barycentrics (the square-root map).
class SurfaceSampler {
 public:
  SurfaceSampler(const std::vector<float>& positions, const std::vector<std::uint32_t>& triangles,
                 const std::vector<bool>* keep = nullptr)
      : p_(positions), t_(triangles) {
    double total = 0;
    for (size_t f = 0; f < t_.size() / 3; ++f) {
      if (keep && !(*keep)[f]) continue;
      const auto a = v(t_[3 * f]), b = v(t_[3 * f + 1]), c = v(t_[3 * f + 2]);
      const double area = 0.5 * (b - a).cross(c - a).norm();
      if (!(area > 0)) continue;
      total += area;
      cdf_.push_back(total);
      faces_.push_back(f);
    }
  }
  bool empty() const { return faces_.empty(); }
  // A point on the surface: its face, barycentrics and position.
  void draw(std::mt19937_64& rng, size_t& face, double bary[3], Eigen::Vector3d& x) const {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double r = u(rng) * cdf_.back();
    const size_t k = size_t(std::lower_bound(cdf_.begin(), cdf_.end(), r) - cdf_.begin());
    face = faces_[std::min(k, faces_.size() - 1)];
    const double s = std::sqrt(u(rng)), w = u(rng);
    bary[0] = 1 - s;
    bary[1] = s * (1 - w);
    bary[2] = s * w;
    x = bary[0] * v(t_[3 * face]) + bary[1] * v(t_[3 * face + 1]) + bary[2] * v(t_[3 * face + 2]);
  }
  Eigen::Vector3d v(std::uint32_t i) const {
    return Eigen::Vector3d(p_[3 * i], p_[3 * i + 1], p_[3 * i + 2]);
  }

 private:
  const std::vector<float>& p_;
  const std::vector<std::uint32_t>& t_;
  std::vector<double> cdf_;
  std::vector<size_t> faces_;
};

void push3(std::vector<float>& out, const Eigen::Vector3d& x) {
  out.insert(out.end(), {float(x[0]), float(x[1]), float(x[2])});
}

}  // namespace

std::string SamplingSettings::key() const {
  std::ostringstream s;
  s << "body=" << body << " face=" << face << " hand=" << hand_each << " uniform=" << uniform
    << " surface=" << surface << " noise=" << noise << " padding=" << padding << " seed=" << seed;
  return s.str();
}

size_t FrameSamples::count(SampleSource s) const {
  return size_t(std::count(source.begin(), source.end(), std::uint8_t(s)));
}

FrameSamples sample_frame(ocl::Context& ctx, const TriangleMesh& scan, const BodyFit& fit,
                          const SamplingSettings& settings, std::uint64_t frame_index) {
  if (fit.parts.size() != fit.vertices.size() / 3)
    throw std::invalid_argument("sampling: the fit has " + std::to_string(fit.vertices.size() / 3) +
                                " vertices but " + std::to_string(fit.parts.size()) + " part labels");
  std::mt19937_64 rng(settings.seed * 0x9E3779B97F4A7C15ull + frame_index);
  std::normal_distribution<double> noise(0.0, settings.noise);
  FrameSamples out;
  const SurfaceSampler on_scan(scan.positions, scan.triangles);
  if (on_scan.empty()) throw std::invalid_argument("sampling: the scan has no triangle of positive area");

  // 1. Scan points near body and face vertices of the fit: draw candidates, label them by the
  //    nearest fit vertex, keep the first of each part, push them off the surface.
  std::vector<float> candidates;
  const size_t want = settings.body + settings.face;
  const size_t draws = std::max<size_t>(4 * want, 64);
  for (size_t i = 0; i < draws; ++i) {
    size_t f;
    double b[3];
    Eigen::Vector3d x;
    on_scan.draw(rng, f, b, x);
    push3(candidates, x);
  }
  const auto nearest = nearest_points(ctx, candidates, fit.vertices);
  size_t got_body = 0, got_face = 0;
  for (size_t i = 0; i < draws && (got_body < settings.body || got_face < settings.face); ++i) {
    const BodyPart part = fit.parts[size_t(nearest.index[i])];
    const bool face = part == BodyPart::Face;
    if (face ? got_face >= settings.face : got_body >= settings.body) continue;
    (face ? got_face : got_body) += 1;
    Eigen::Vector3d x(candidates[3 * i], candidates[3 * i + 1], candidates[3 * i + 2]);
    x += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    push3(out.points, x);
    out.source.push_back(std::uint8_t(face ? SampleSource::Face : SampleSource::Body));
  }

  // 2. Uniform points in the padded box of the scan.
  float lo[3], hi[3];
  bounds(scan, lo, hi);
  for (size_t i = 0; i < settings.uniform; ++i) {
    Eigen::Vector3d x;
    for (int k = 0; k < 3; ++k)
      x[k] = std::uniform_real_distribution<double>(lo[k] - settings.padding, hi[k] + settings.padding)(rng);
    push3(out.points, x);
    out.source.push_back(std::uint8_t(SampleSource::Uniform));
  }
  const size_t scan_points = out.source.size();

  // 3. Hand points on the fit, labelled against the fit.
  for (auto [part, src] : {std::pair{BodyPart::LeftHand, SampleSource::LeftHand},
                           std::pair{BodyPart::RightHand, SampleSource::RightHand}}) {
    std::vector<bool> keep(fit.triangles.size() / 3);
    for (size_t f = 0; f < keep.size(); ++f)
      keep[f] = fit.parts[fit.triangles[3 * f]] == part && fit.parts[fit.triangles[3 * f + 1]] == part &&
                fit.parts[fit.triangles[3 * f + 2]] == part;
    const SurfaceSampler on_hand(fit.vertices, fit.triangles, &keep);
    if (on_hand.empty()) continue;  // a rig without that hand
    for (size_t i = 0; i < settings.hand_each; ++i) {
      size_t f;
      double b[3];
      Eigen::Vector3d x;
      on_hand.draw(rng, f, b, x);
      push3(out.points, x + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
      out.source.push_back(std::uint8_t(src));
    }
  }

  // Labels: scan points against the scan, hand points against the fit.
  {
    WindingNumbers wn(ctx, scan);
    const auto w = wn.evaluate(
        std::vector<float>(out.points.begin(), out.points.begin() + std::ptrdiff_t(3 * scan_points)));
    for (float v : w) out.inside.push_back(v > 0.5f);
  }
  if (out.source.size() > scan_points) {
    TriangleMesh fit_mesh;
    fit_mesh.positions = fit.vertices;
    fit_mesh.triangles = fit.triangles;
    WindingNumbers wn(ctx, fit_mesh);
    const auto w = wn.evaluate(
        std::vector<float>(out.points.begin() + std::ptrdiff_t(3 * scan_points), out.points.end()));
    for (float v : w) out.inside.push_back(v > 0.5f);
  }

  // 4. Surface samples with normals (interpolated vertex normals, else the face's) and colours.
  const bool normals = scan.normals.size() == scan.positions.size(),
             colors = scan.colors.size() == scan.positions.size();
  for (size_t i = 0; i < settings.surface; ++i) {
    size_t f;
    double b[3];
    Eigen::Vector3d x;
    on_scan.draw(rng, f, b, x);
    push3(out.surface, x);
    const std::uint32_t* tri = &scan.triangles[3 * f];
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    if (normals)
      for (int k = 0; k < 3; ++k)
        n += b[k] * Eigen::Vector3d(scan.normals[3 * tri[k]], scan.normals[3 * tri[k] + 1],
                                    scan.normals[3 * tri[k] + 2]);
    if (!(n.norm() > 1e-12))
      n = (on_scan.v(tri[1]) - on_scan.v(tri[0])).cross(on_scan.v(tri[2]) - on_scan.v(tri[0]));
    push3(out.surface_normals, n.normalized());
    if (colors)
      for (int c = 0; c < 3; ++c) {
        double s = 0;
        for (int k = 0; k < 3; ++k) s += b[k] * scan.colors[3 * tri[k] + size_t(c)];
        out.surface_colors.push_back(std::uint8_t(std::clamp(std::lround(s), 0L, 255L)));
      }
  }
  return out;
}

// ---- the cache ----
namespace {

constexpr char kMagic[8] = {'C', 'A', 'V', 'S', 'M', 'P', 'L', '1'};

template <class T>
void put_vec(std::string& s, const std::vector<T>& v) {
  const std::uint64_t n = v.size();
  s.append(reinterpret_cast<const char*>(&n), 8);
  s.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}
template <class T>
bool get_vec(const std::string& s, size_t& at, std::vector<T>& v) {
  std::uint64_t n;
  if (at + 8 > s.size()) return false;
  std::memcpy(&n, s.data() + at, 8);
  at += 8;
  if (n > (s.size() - at) / sizeof(T)) return false;
  v.resize(n);
  std::memcpy(v.data(), s.data() + at, n * sizeof(T));
  at += n * sizeof(T);
  return true;
}

}  // namespace

SampleCache::SampleCache(std::filesystem::path directory) : directory_(std::move(directory)) {}

std::filesystem::path SampleCache::default_directory() {
  if (caching_disabled()) return {};  // the one rule for every cache (host/base/cache_dir.hpp)
  const std::filesystem::path dir = cache_directory("samples");
  return dir.empty() ? std::filesystem::temp_directory_path() / "ctrlavatar-samples" : dir;
}

std::filesystem::path SampleCache::entry_path(const TriangleMesh& scan, const BodyFit& fit,
                                              const SamplingSettings& settings,
                                              std::uint64_t frame_index) const {
  std::string key =
      "ctrlavatar-samples-v1\n" + settings.key() + "\nframe=" + std::to_string(frame_index) + "\n";
  put_vec(key, scan.positions);
  put_vec(key, scan.triangles);
  put_vec(key, scan.normals);
  put_vec(key, scan.colors);
  put_vec(key, fit.vertices);
  put_vec(key, fit.triangles);
  put_vec(key, fit.parts);
  return directory_ / (to_hex(sha256(key)) + ".samples");
}

FrameSamples SampleCache::get(ocl::Context& ctx, const TriangleMesh& scan, const BodyFit& fit,
                              const SamplingSettings& settings, std::uint64_t frame_index, bool* hit) {
  if (hit) *hit = false;
  if (directory_.empty()) return sample_frame(ctx, scan, fit, settings, frame_index);  // caching is off
  const auto path = entry_path(scan, fit, settings, frame_index);
  std::ifstream in(path, std::ios::binary);
  if (in) {
    const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    FrameSamples s;
    size_t at = 8 + 32;
    if (data.size() > at && std::memcmp(data.data(), kMagic, 8) == 0 &&
        std::memcmp(data.data() + 8, sha256(data.data() + at, data.size() - at).data(), 32) == 0 &&
        get_vec(data, at, s.points) && get_vec(data, at, s.inside) && get_vec(data, at, s.source) &&
        get_vec(data, at, s.surface) && get_vec(data, at, s.surface_normals) &&
        get_vec(data, at, s.surface_colors) && at == data.size()) {
      if (hit) *hit = true;
      return s;
    }
  }
  FrameSamples s = sample_frame(ctx, scan, fit, settings, frame_index);
  std::string body;
  put_vec(body, s.points);
  put_vec(body, s.inside);
  put_vec(body, s.source);
  put_vec(body, s.surface);
  put_vec(body, s.surface_normals);
  put_vec(body, s.surface_colors);
  const auto digest = sha256(body);
  std::string file(kMagic, 8);
  file.append(reinterpret_cast<const char*>(digest.data()), 32);
  file += body;
  write_file_atomically(path, file);
  return s;
}

}  // namespace ctrlavatar::geometry
