#pragma once
// Training samples of one frame, as the reference draws them (../shared/spec/REFERENCE.md):
// points on the scan pushed off it by N(0, 1 cm), split by the part of the nearest body-model
// vertex (body, face), points on the hands of the body fit labelled against the fit (scans are
// poor at fingers), uniform points in the box around the scan, inside/outside labels by winding
// numbers (geometry/mesh/winding_number.hpp), and surface samples with normals and colours for the
// surface losses. Deterministic from the seed; cached on disk by content (SampleCache).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/mesh/triangle_mesh.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

struct SamplingSettings {
  size_t body = 2000, face = 1000;  // scan points near body / face vertices of the fit
  size_t hand_each = 750;           // fit points per hand, labelled against the fit
  size_t uniform = 200;             // in the scan's box, padded
  size_t surface = 2000;            // noise-free scan samples with normals and colours
  float noise = 0.01f;              // metres
  float padding = 0.2f;             // metres added to each side of the scan's box
  std::uint64_t seed = 42;
  std::string key() const;  // every setting, as text (part of the cache key)
};

// Where an occupancy point came from.
enum class SampleSource : std::uint8_t { Body = 0, Face = 1, LeftHand = 2, RightHand = 3, Uniform = 4 };

struct FrameSamples {
  std::vector<float> points;                 // N x 3
  std::vector<std::uint8_t> inside;          // N: 1 inside the scan (hand points: inside the fit)
  std::vector<std::uint8_t> source;          // N: SampleSource
  std::vector<float> surface;                // S x 3, on the scan
  std::vector<float> surface_normals;        // S x 3, unit, outward
  std::vector<std::uint8_t> surface_colors;  // S x 3 when the scan has vertex colours, else empty
  size_t count(SampleSource s) const;
};

// The fit: the body model's vertices posed to this frame, its triangles and per-vertex parts.
struct BodyFit {
  std::vector<float> vertices;
  std::vector<std::uint32_t> triangles;
  std::vector<BodyPart> parts;
};

FrameSamples sample_frame(ocl::Context& ctx, const TriangleMesh& scan, const BodyFit& fit,
                          const SamplingSettings& settings, std::uint64_t frame_index = 0);

// Samples on disk under <directory>/<sha256 of (scan, fit, settings, frame)>.samples, written
// atomically and checksummed; a damaged entry is recomputed.
class SampleCache {
 public:
  // An empty directory caches nothing: get() samples every time and writes no file.
  explicit SampleCache(std::filesystem::path directory);
  // $XDG_CACHE_HOME/ctrlavatar/samples (else ~/.cache/ctrlavatar/samples, else a folder in the
  // temporary directory); empty when CTRLAVATAR_NO_CACHE (or --no-cache) turns caching off.
  static std::filesystem::path default_directory();

  // The cached samples, or sample_frame's (then stored). `hit` says which.
  FrameSamples get(ocl::Context& ctx, const TriangleMesh& scan, const BodyFit& fit,
                   const SamplingSettings& settings, std::uint64_t frame_index, bool* hit = nullptr);
  std::filesystem::path entry_path(const TriangleMesh& scan, const BodyFit& fit,
                                   const SamplingSettings& settings, std::uint64_t frame_index) const;

 private:
  std::filesystem::path directory_;
};

}  // namespace ctrlavatar::geometry
