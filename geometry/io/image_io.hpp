#pragma once
// 8-bit RGB images in memory and on disk through OpenImageIO (PNG, and any format it reads):
// row-major, top row first, 3 bytes per pixel. The previews, synth's atlas and contact sheet are
// written through here; scan textures are read through here.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace ctrlavatar::geometry {

struct RgbImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, top row first
  uint8_t at(int x, int y, int c) const {
    return rgb[(static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)) * 3 +
               static_cast<size_t>(c)];
  }
};

// Throws std::runtime_error naming the file if OpenImageIO cannot write it (or the image's size
// does not match its pixels).
void write_png(const RgbImage& image, const std::filesystem::path& path);

// Any image OpenImageIO reads, as 8-bit RGB (grey is replicated, alpha dropped). Throws LoadError
// naming the file when it cannot be opened or decoded.
RgbImage read_rgb_image(const std::filesystem::path& path);

// The image as PNG bytes in memory (OpenImageIO through a memory proxy), e.g. to embed in a glb.
// Throws std::runtime_error as write_png.
std::vector<uint8_t> encode_png(const RgbImage& image);

// Decodes image bytes in memory (PNG or any format OpenImageIO reads); `name` is for messages.
// Throws LoadError naming it.
RgbImage decode_image(const std::vector<uint8_t>& bytes, const std::string& name);

}  // namespace ctrlavatar::geometry
