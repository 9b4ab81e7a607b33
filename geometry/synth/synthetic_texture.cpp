#include "geometry/synth/synthetic_texture.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "geometry/synth/seeded_random.hpp"

namespace ctrlavatar::geometry {

namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d rgb(int r, int g, int b) { return Eigen::Vector3d(r, g, b) / 255.0; }

// Smooth value noise in [0, 1] on the integer lattice (hash of the cell corners, trilinear).
double lattice(int64_t x, int64_t y, int64_t z) {
  uint64_t s = static_cast<uint64_t>(x) * 0x9E3779B185EBCA87ull ^
               static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full ^
               static_cast<uint64_t>(z) * 0x165667B19E3779F9ull;
  return splitmix64_uniform(s);
}
double value_noise(const Eigen::Vector3d& p) {
  const Eigen::Vector3d f = p.array().floor();
  const Eigen::Vector3d t = p - f;
  const Eigen::Vector3d w = t.array() * t.array() * (3.0 - 2.0 * t.array());
  const auto x = static_cast<int64_t>(f.x()), y = static_cast<int64_t>(f.y()),
             z = static_cast<int64_t>(f.z());
  double acc = 0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
    acc += lattice(x + dx, y + dy, z + dz) * (dx ? w.x() : 1 - w.x()) * (dy ? w.y() : 1 - w.y()) *
           (dz ? w.z() : 1 - w.z());
  }
  return acc;
}

double segment_distance(double px, double py, double ax, double ay, double bx, double by) {
  const double dx = bx - ax, dy = by - ay;
  const double t = std::clamp(((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0);
  return std::hypot(px - ax - t * dx, py - ay - t * dy);
}

double fract(double x) { return x - std::floor(x); }

}  // namespace

TextureStyle TextureStyle::from_seed(uint64_t seed) {
  uint64_t st = seed ^ 0x5EED5EED5EEDull;
  auto pick = [&](const std::vector<Eigen::Vector3d>& options) {
    return options[static_cast<size_t>(splitmix64_next(st) % options.size())];
  };
  TextureStyle s;
  s.skin = pick({rgb(236, 196, 166), rgb(214, 164, 128), rgb(170, 118, 84), rgb(118, 78, 54)});
  s.hair = pick({rgb(40, 28, 20), rgb(92, 58, 30), rgb(190, 150, 90), rgb(20, 20, 24)});
  s.top = pick({rgb(200, 40, 45), rgb(30, 90, 170), rgb(40, 140, 80), rgb(240, 200, 40), rgb(120, 60, 150)});
  s.stripe = pick({rgb(245, 245, 240), rgb(25, 25, 35), rgb(250, 140, 20)});
  s.sleeve = 0.75 * s.top + 0.25 * s.stripe;
  s.dots = pick({rgb(250, 250, 250), rgb(20, 20, 20), rgb(255, 220, 0)});
  s.logo = pick({rgb(20, 20, 20), rgb(200, 20, 60), rgb(20, 60, 160)});  // dark on the light badge
  s.bottom = pick({rgb(40, 60, 110), rgb(60, 60, 64), rgb(110, 90, 60)});
  s.side_stripe = pick({rgb(240, 240, 240), rgb(230, 60, 40)});
  s.tartan_a = pick({rgb(160, 30, 40), rgb(30, 80, 60), rgb(40, 50, 120)});
  s.tartan_b = pick({rgb(240, 200, 60), rgb(230, 230, 230), rgb(20, 20, 20)});
  s.stripe_period = 0.035 + 0.03 * splitmix64_uniform(st);
  s.stripe_phase = splitmix64_uniform(st);
  s.dot_spacing = 0.025 + 0.015 * splitmix64_uniform(st);
  s.twill_period = 0.005 + 0.003 * splitmix64_uniform(st);
  return s;
}

std::vector<SurfaceRegion> surface_regions(const ClothedSurface& s, const BodyRegions& r,
                                           const SkinningWeights& w) {
  const Eigen::MatrixXd seg = segment_weights(r, w);
  std::vector<SurfaceRegion> out(s.vertex_count(), SurfaceRegion::Skin);
  for (size_t v = 0; v < s.vertex_count(); ++v) {
    const auto row = static_cast<Eigen::Index>(v);
    const std::string& layer = s.layer_names[s.layer[v]];
    const double arm = seg(row, static_cast<int>(Segment::UpperArm)) +
                       seg(row, static_cast<int>(Segment::Forearm)) +
                       seg(row, static_cast<int>(Segment::Hand));
    if (s.layer[v] == 0)
      out[v] =
          seg(row, static_cast<int>(Segment::Head)) > 0.5 ? SurfaceRegion::SkinHead : SurfaceRegion::Skin;
    else if (layer == "top")
      out[v] = arm > 0.5 ? SurfaceRegion::TopSleeve : SurfaceRegion::TopTorso;
    else if (layer == "trousers")
      out[v] = SurfaceRegion::Bottom;
    else
      out[v] = SurfaceRegion::Garment;
  }
  return out;
}

SyntheticTexture::SyntheticTexture(const BodyModel& body, const BodyRegions& regions,
                                   const TextureStyle& style)
    : regions_(regions), style_(style) {
  using namespace smplx_joint;
  const Eigen::MatrixXd seg = segment_weights(regions, body.weights);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double count = 0;
  crown_ = -1e300;
  double nose_front = -1e300;
  nose_ = regions.rest_position(head);
  for (size_t v = 0; v < body.vertex_count(); ++v) {
    if (seg(static_cast<Eigen::Index>(v), static_cast<int>(Segment::Head)) < 0.5) continue;
    const Eigen::Vector3d p = body.template_vertices.row(static_cast<Eigen::Index>(v)).transpose();
    sum += p;
    count += 1;
    crown_ = std::max(crown_, regions.height_of(p));
    if (p.dot(regions.front) > nose_front) nose_front = p.dot(regions.front), nose_ = p;
  }
  head_centre_ = count > 0 ? Eigen::Vector3d(sum / count) : regions.rest_position(head);
  if (count == 0) crown_ = regions.height_of(head_centre_) + 0.12 * regions.scale;
  // The logo sits on the chest between the armpits, on the front of the torso.
  chest_ = 0.5 * (regions.rest_position(left_shoulder) + regions.rest_position(right_shoulder)) -
           0.11 * regions.scale * regions.up;
  pelvis_ = regions.rest_position(pelvis);
}

Eigen::Vector3d SyntheticTexture::colour(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                         SurfaceRegion region) const {
  const auto& r = regions_;
  const double s = r.scale;
  const Eigen::Vector3d q = p / s;  // noise in body-relative metres
  const double h = r.height_of(p);
  switch (region) {
    case SurfaceRegion::SkinHead: {
      const Eigen::Vector3d d = p - head_centre_;
      const bool cap = h > crown_ - 0.075 * s;
      const bool ear = std::abs(d.dot(r.left)) > 0.06 * s && h < crown_ - 0.11 * s;
      const bool back = d.dot(r.front) < -0.015 * s && h > crown_ - 0.19 * s && !ear;
      if (cap || back)
        return style_.hair * (0.8 + 0.4 * value_noise(Eigen::Vector3d(q.x() * 300, q.y() * 30, q.z() * 300)));
      const Eigen::Vector3d f = p - nose_;
      if (n.dot(r.front) > 0.2 && f.dot(r.front) > -0.06 * s) {
        const double a = f.dot(r.left) / s, b = f.dot(r.up) / s;
        auto ellipse = [&](double ca, double cb, double ra, double rb) {
          return std::pow((a - ca) / ra, 2) + std::pow((b - cb) / rb, 2) < 1;
        };
        if (ellipse(0, -0.032, 0.024, 0.008))
          return 0.6 * style_.skin + Eigen::Vector3d(0.3, 0.05, 0.07);  // lips
        for (double side : {-1.0, 1.0}) {
          if (ellipse(side * 0.032, 0.036, 0.006, 0.005)) return Eigen::Vector3d(0.08, 0.06, 0.05);  // pupils
          if (ellipse(side * 0.032, 0.036, 0.014, 0.0065)) return Eigen::Vector3d(0.95, 0.95, 0.93);  // eyes
          if (ellipse(side * 0.032, 0.053, 0.017, 0.0035)) return style_.hair;                        // brows
        }
      }
      [[fallthrough]];
    }
    case SurfaceRegion::Skin:
      return style_.skin * (0.92 + 0.12 * value_noise(q * 25.0));
    case SurfaceRegion::TopTorso: {
      const Eigen::Vector3d d = p - chest_;
      const double a = d.dot(r.left) / s, b = d.dot(r.up) / s;
      if (n.dot(r.front) > 0.25 && d.dot(r.front) > 0) {
        const double rad = std::hypot(a, b);
        if (rad < 0.055) {
          const double ring = std::abs(rad - 0.047);
          const double letter = std::min({segment_distance(a, b, -0.026, -0.03, 0.0, 0.032),
                                          segment_distance(a, b, 0.0, 0.032, 0.026, -0.03),
                                          segment_distance(a, b, -0.013, -0.004, 0.013, -0.004)});
          return (ring < 0.008 || letter < 0.008) ? style_.logo : Eigen::Vector3d(0.97, 0.97, 0.95);
        }
      }
      const bool stripe = fract(h / (style_.stripe_period * s) + style_.stripe_phase) < 0.35;
      return (stripe ? style_.stripe : style_.top) * (0.95 + 0.05 * value_noise(q * 120.0));
    }
    case SurfaceRegion::TopSleeve: {
      const Eigen::Vector3d g = q / style_.dot_spacing;
      const Eigen::Vector3d off = g - g.array().round().matrix();
      return off.norm() < 0.28 ? style_.dots : style_.sleeve;
    }
    case SurfaceRegion::Bottom: {
      const double lateral = (p - pelvis_).dot(r.left);
      if (std::abs(n.dot(r.left)) > 0.8 && lateral * n.dot(r.left) > 0 && h < r.height_of(pelvis_))
        return style_.side_stripe;
      const double twill =
          0.5 + 0.5 * std::sin(2 * kPi * (h + p.dot(r.left) + p.dot(r.front)) / (style_.twill_period * s));
      return style_.bottom * (0.82 + 0.18 * twill) * (0.9 + 0.2 * value_noise(q * 40.0));
    }
    case SurfaceRegion::Garment: {
      const double u = fract(h / (0.06 * s)), v = fract((p.dot(r.left) + p.dot(r.front)) / (0.06 * s));
      const double mix = 0.5 * ((u < 0.3) + (v < 0.3));
      const Eigen::Vector3d base = (1 - mix) * style_.tartan_a + mix * style_.tartan_b;
      return (std::abs(u - 0.65) < 0.03 || std::abs(v - 0.65) < 0.03) ? Eigen::Vector3d(0.1, 0.1, 0.1) : base;
    }
  }
  return style_.skin;
}

namespace {
uint8_t to_byte(double c) { return static_cast<uint8_t>(std::lround(255.0 * std::clamp(c, 0.0, 1.0))); }
}  // namespace

std::vector<uint8_t> vertex_colours(const SyntheticTexture& t, const Vertices& canonical,
                                    const Vertices& normals, const std::vector<SurfaceRegion>& regions) {
  std::vector<uint8_t> out(3 * static_cast<size_t>(canonical.rows()));
  for (Eigen::Index v = 0; v < canonical.rows(); ++v) {
    const Eigen::Vector3d c =
        t.colour(canonical.row(v).transpose(), normals.row(v).transpose(), regions[static_cast<size_t>(v)]);
    for (int k = 0; k < 3; ++k) out[3 * static_cast<size_t>(v) + static_cast<size_t>(k)] = to_byte(c[k]);
  }
  return out;
}

UvAtlas bake_pair_atlas(const SyntheticTexture& t, const Vertices& canonical, const Vertices& normals,
                        const Triangles& tris, const std::vector<SurfaceRegion>& regions, int cell) {
  if (cell < 4) throw std::invalid_argument("bake_pair_atlas: cells need at least 4 pixels");
  const auto T = static_cast<size_t>(tris.rows());
  const size_t cells = (T + 1) / 2;
  const auto cols =
      static_cast<size_t>(std::ceil(std::sqrt(static_cast<double>(std::max<size_t>(cells, 1)))));
  const size_t rows = (std::max<size_t>(cells, 1) + cols - 1) / cols;
  UvAtlas a;
  a.cell = cell;
  a.width = static_cast<int>(cols) * cell;
  a.height = static_cast<int>(rows) * cell;
  a.rgb.assign(static_cast<size_t>(a.width) * static_cast<size_t>(a.height) * 3, 0);
  a.corner_uv.resize(6 * T);
  const double c = cell;
  // Corner pixel positions inside a cell (x right, y down), half 0 and half 1.
  const double corners[2][3][2] = {{{0.5, 0.5}, {c - 1.5, 0.5}, {0.5, c - 1.5}},
                                   {{c - 0.5, c - 0.5}, {1.5, c - 0.5}, {c - 0.5, 1.5}}};
  for (size_t f = 0; f < T; ++f) {
    const size_t k = f / 2, half = f % 2;
    const double cx = static_cast<double>(k % cols) * c, cy = static_cast<double>(k / cols) * c;
    for (int j = 0; j < 3; ++j) {
      a.corner_uv[6 * f + 2 * static_cast<size_t>(j)] =
          static_cast<float>((cx + corners[half][j][0]) / a.width);
      a.corner_uv[6 * f + 2 * static_cast<size_t>(j) + 1] =
          static_cast<float>(1.0 - (cy + corners[half][j][1]) / a.height);
    }
    const auto& P = corners[half];
    const double det = (P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (P[1][1] - P[0][1]);
    const auto fi = static_cast<Eigen::Index>(f);
    for (int y = 0; y < cell; ++y)
      for (int x = 0; x < cell; ++x) {
        const bool lower = x + y + 1 <= cell;
        if (lower != (half == 0)) continue;
        const double px = x + 0.5, py = y + 0.5;
        double w1 = ((px - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (py - P[0][1])) / det;
        double w2 = ((P[1][0] - P[0][0]) * (py - P[0][1]) - (px - P[0][0]) * (P[1][1] - P[0][1])) / det;
        double w0 = 1 - w1 - w2;
        w0 = std::max(0.0, w0), w1 = std::max(0.0, w1), w2 = std::max(0.0, w2);
        const double sum = w0 + w1 + w2;
        w0 /= sum, w1 /= sum, w2 /= sum;
        const Eigen::Vector3d p = w0 * canonical.row(tris(fi, 0)).transpose() +
                                  w1 * canonical.row(tris(fi, 1)).transpose() +
                                  w2 * canonical.row(tris(fi, 2)).transpose();
        Eigen::Vector3d n = w0 * normals.row(tris(fi, 0)).transpose() +
                            w1 * normals.row(tris(fi, 1)).transpose() +
                            w2 * normals.row(tris(fi, 2)).transpose();
        if (n.norm() > 0) n.normalize();
        const int nearest = (w0 >= w1 && w0 >= w2) ? 0 : (w1 >= w2 ? 1 : 2);
        const Eigen::Vector3d col = t.colour(p, n, regions[static_cast<size_t>(tris(fi, nearest))]);
        const size_t idx = (static_cast<size_t>(cy) + static_cast<size_t>(y)) * static_cast<size_t>(a.width) +
                           static_cast<size_t>(cx) + static_cast<size_t>(x);
        for (int ch = 0; ch < 3; ++ch) a.rgb[3 * idx + static_cast<size_t>(ch)] = to_byte(col[ch]);
      }
  }
  return a;
}

}  // namespace ctrlavatar::geometry
