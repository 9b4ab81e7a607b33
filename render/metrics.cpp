#include "render/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "geometry/io/image_io.hpp"
#include "host/base/atomic_file.hpp"
#include "render/lpips.hpp"

namespace ctrlavatar::render {

double psnr_covered(const float* a, const float* b, const int32_t* ids_a, const int32_t* ids_b, size_t pixels,
                    int channels, size_t* covered) {
  double sum = 0;
  size_t n = 0;
  for (size_t p = 0; p < pixels; ++p) {
    if (ids_a && ids_b && ids_a[p] < 0 && ids_b[p] < 0) continue;
    ++n;
    for (int c = 0; c < channels; ++c) {
      const double d = double(a[p * channels + c]) - double(b[p * channels + c]);
      sum += d * d;
    }
  }
  if (covered) *covered = n;
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  const double mse = sum / (double(n) * channels);
  if (mse == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(1.0 / mse);
}

nlohmann::json AppearanceMetrics::to_json() const {
  auto num = [](double v) -> nlohmann::json {
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    if (std::isnan(v)) return nullptr;
    return v;
  };
  nlohmann::json j;
  j["views"] = nlohmann::json::array();
  for (const auto& v : views)
    j["views"].push_back({{"view", v.view},
                          {"psnr", num(v.psnr)},
                          {"ssim", num(v.ssim)},
                          {"lpips", v.lpips ? nlohmann::json(*v.lpips) : nlohmann::json(nullptr)},
                          {"covered_pixels", v.covered_pixels}});
  j["psnr"] = num(psnr);
  j["ssim"] = num(ssim);
  j["lpips"] = lpips ? nlohmann::json(*lpips) : nlohmann::json(nullptr);
  j["lpips_note"] = lpips_note;
  return j;
}

AppearanceMetrics appearance_metrics(ocl::Context& ctx, const std::vector<Camera>& cameras,
                                     const std::vector<float>& ours, const std::vector<int32_t>& ours_ids,
                                     const std::vector<float>& truth, const std::vector<int32_t>& truth_ids,
                                     const std::filesystem::path& lpips_weights) {
  if (cameras.empty()) throw std::invalid_argument("appearance metrics: no views");
  const size_t W = size_t(cameras[0].width), H = size_t(cameras[0].height), V = cameras.size();
  const size_t pixels = W * H;
  auto need = [&](size_t got, size_t want, const char* what) {
    if (got != want)
      throw std::invalid_argument(std::string("appearance metrics: ") + what + ": " + std::to_string(got) +
                                  " values, " + std::to_string(V) + " views of " + std::to_string(W) + "x" +
                                  std::to_string(H) + " need " + std::to_string(want));
  };
  need(ours.size(), V * pixels * 3, "our images");
  need(truth.size(), V * pixels * 3, "ground-truth images");
  need(ours_ids.size(), V * pixels, "our coverage");
  need(truth_ids.size(), V * pixels, "ground-truth coverage");
  for (const auto& c : cameras)
    if (size_t(c.width) != W || size_t(c.height) != H)
      throw std::invalid_argument("appearance metrics: view '" + c.name +
                                  "' has another size than the first");

  AppearanceMetrics m;
  std::unique_ptr<Lpips> lpips;
  if (lpips_weights.empty()) {
    m.lpips_note =
        "LPIPS: no weights file given (docs/formats.md \"LPIPS weights\" converts the lpips package's)";
  } else {
    lpips = std::make_unique<Lpips>(ctx, read_lpips_weights(lpips_weights));
    m.lpips_note = "LPIPS (VGG, inputs in [-1, 1]) with weights " + lpips_weights.string();
    m.lpips = 0.0;
  }
  ImageLosses losses(ctx);
  const ImageShape one{1, H, W, 3};
  ocl::Buffer<float> a(ctx, pixels * 3, "metrics ours"), b(ctx, pixels * 3, "metrics truth");
  for (size_t v = 0; v < V; ++v) {
    ViewMetrics r;
    r.view = cameras[v].name;
    r.psnr = psnr_covered(&ours[v * pixels * 3], &truth[v * pixels * 3], &ours_ids[v * pixels],
                          &truth_ids[v * pixels], pixels, 3, &r.covered_pixels);
    a.upload(ctx.queue(), &ours[v * pixels * 3], pixels * 3);
    b.upload(ctx.queue(), &truth[v * pixels * 3], pixels * 3);
    r.ssim = losses.ssim(a, b, one);
    if (lpips) {
      r.lpips = lpips->distance(&ours[v * pixels * 3], &truth[v * pixels * 3], H, W);
      *m.lpips += *r.lpips / double(V);
    }
    m.psnr += r.psnr / double(V);
    m.ssim += r.ssim / double(V);
    m.views.push_back(r);
  }
  return m;
}

void write_side_by_side(const std::filesystem::path& file, const float* ours, const float* truth, int width,
                        int height) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument(file.string() + ": side-by-side of " + std::to_string(width) + "x" +
                                std::to_string(height));
  geometry::RgbImage img;
  img.width = 3 * width;
  img.height = height;
  img.rgb.resize(size_t(img.width) * size_t(height) * 3);
  auto byte = [](double v) { return uint8_t(std::lround(std::clamp(v, 0.0, 1.0) * 255.0)); };
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) {
        const size_t src = (size_t(y) * size_t(width) + size_t(x)) * 3 + size_t(c);
        const double o = ours[src], t = truth[src];
        const size_t row = size_t(y) * size_t(img.width);
        img.rgb[(row + size_t(x)) * 3 + size_t(c)] = byte(o);
        img.rgb[(row + size_t(width + x)) * 3 + size_t(c)] = byte(t);
        img.rgb[(row + size_t(2 * width + x)) * 3 + size_t(c)] = byte(std::fabs(o - t));
      }
  // The writer picks the format by the extension, so the temporary name keeps ".png".
  std::filesystem::path tmp = unique_temporary_path(file);
  tmp += ".png";
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  try {
    geometry::write_png(img, tmp);
    std::filesystem::rename(tmp, file);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

}  // namespace ctrlavatar::render
