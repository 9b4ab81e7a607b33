#pragma once
// Appearance metrics of the texture stage (REFERENCE.md "Metrics": PSNR over pixels covered in
// either image, SSIM, LPIPS; per view and overall) and side-by-side pictures for people.
//   PSNR = 10·log10(1 / MSE),  MSE = mean over the covered pixels' channels of (a − b)²
// in float64 on values in [0, 1] (the reference subtracts uint8 images, which wraps modulo 256:
// REFERENCE.md defect 3). A pixel counts when either image has the subject there (ids ≥ 0), so a
// silhouette error costs and an empty background does not dilute. Identical images: +∞.
//   SSIM = the reference's (render/image_losses.hpp: Gaussian 11, σ 1.5) of each whole view.
// Overall values are the means over views. LPIPS (render/lpips.hpp, inputs scaled to [−1, 1]:
// defect 4) when a weights file is given; without one the column is empty and its note says why.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "host/ocl/context.hpp"
#include "render/camera.hpp"
#include "render/image_losses.hpp"

namespace ctrlavatar::render {

// PSNR in dB of two images (pixels × channels floats) over the pixels where ids_a or ids_b is ≥ 0
// (null ids: every pixel). `covered` receives that pixel count; none covered: NaN.
double psnr_covered(const float* a, const float* b, const int32_t* ids_a, const int32_t* ids_b, size_t pixels,
                    int channels, size_t* covered = nullptr);

struct ViewMetrics {
  std::string view;
  double psnr = 0, ssim = 0;
  std::optional<double> lpips;  // empty without LPIPS weights
  size_t covered_pixels = 0;
};

struct AppearanceMetrics {
  std::vector<ViewMetrics> views;
  double psnr = 0, ssim = 0;    // means over the views
  std::optional<double> lpips;  // empty: see lpips_note
  std::string lpips_note;
  // {"views": [{"view", "psnr", "ssim", "lpips": null, "covered_pixels"}], "psnr", "ssim", "lpips",
  //  "lpips_note"}; an infinite PSNR is written as the string "inf".
  nlohmann::json to_json() const;
};

// Both image sets are views×H×W×3 in [0, 1] with their coverage ids (views×H×W) from the
// rasterizer, for `cameras` (names, sizes). Throws std::invalid_argument on mismatched sizes;
// an LPIPS weights file that cannot be read throws geometry::LoadError naming it.
AppearanceMetrics appearance_metrics(ocl::Context& ctx, const std::vector<Camera>& cameras,
                                     const std::vector<float>& ours, const std::vector<int32_t>& ours_ids,
                                     const std::vector<float>& truth, const std::vector<int32_t>& truth_ids,
                                     const std::filesystem::path& lpips_weights = {});

// One PNG of three panels side by side: ours | ground truth | |ours − truth| (per channel, not
// amplified), each width × height, from float RGB in [0, 1] (rounded, clamped). Written to a
// temporary name and renamed.
void write_side_by_side(const std::filesystem::path& file, const float* ours, const float* truth, int width,
                        int height);

}  // namespace ctrlavatar::render
