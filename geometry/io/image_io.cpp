#include "geometry/io/image_io.hpp"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <stdexcept>
#include <string>

#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

void write_png(const RgbImage& image, const std::filesystem::path& path) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<size_t>(image.width) * static_cast<size_t>(image.height) * 3)
    throw std::runtime_error(path.string() + ": image is " + std::to_string(image.width) + "×" +
                             std::to_string(image.height) + " with " + std::to_string(image.rgb.size()) +
                             " bytes");
  auto out = OIIO::ImageOutput::create(path.string());
  if (!out) throw std::runtime_error(path.string() + ": cannot create an image writer: " + OIIO::geterror());
  const OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
  if (!out->open(path.string(), spec) || !out->write_image(OIIO::TypeDesc::UINT8, image.rgb.data()) ||
      !out->close())
    throw std::runtime_error(path.string() + ": cannot write the image: " + out->geterror());
}

namespace {

// An opened image as 8-bit RGB; `name` is for messages.
RgbImage read_opened(OIIO::ImageInput& in, const std::string& name) {
  const OIIO::ImageSpec& spec = in.spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 || spec.width > (1 << 16) ||
      spec.height > (1 << 16))
    throw LoadError(name, "",
                    "image size " + std::to_string(spec.width) + "×" + std::to_string(spec.height) + "×" +
                        std::to_string(spec.nchannels) + " is not usable");
  const int channels = spec.nchannels;
  std::vector<uint8_t> raw(static_cast<size_t>(spec.width) * static_cast<size_t>(spec.height) *
                           static_cast<size_t>(channels));
  if (!in.read_image(0, 0, 0, channels, OIIO::TypeDesc::UINT8, raw.data()))
    throw LoadError(name, "", "cannot decode the image: " + in.geterror());
  RgbImage image;
  image.width = spec.width;
  image.height = spec.height;
  image.rgb.resize(static_cast<size_t>(spec.width) * static_cast<size_t>(spec.height) * 3);
  for (size_t p = 0; p < image.rgb.size() / 3; ++p)
    for (int c = 0; c < 3; ++c)
      image.rgb[3 * p + static_cast<size_t>(c)] =
          raw[p * static_cast<size_t>(channels) + static_cast<size_t>(channels >= 3 ? c : 0)];
  return image;
}

void check_size(const RgbImage& image, const std::string& name) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<size_t>(image.width) * static_cast<size_t>(image.height) * 3)
    throw std::runtime_error(name + ": image is " + std::to_string(image.width) + "×" +
                             std::to_string(image.height) + " with " + std::to_string(image.rgb.size()) +
                             " bytes");
}

}  // namespace

RgbImage read_rgb_image(const std::filesystem::path& path) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw LoadError(path.string(), "", "cannot read the image: " + OIIO::geterror());
  return read_opened(*in, path.string());
}

std::vector<uint8_t> encode_png(const RgbImage& image) {
  check_size(image, "png");
  OIIO::Filesystem::IOVecOutput proxy;
  auto out = OIIO::ImageOutput::create("memory.png");
  if (!out) throw std::runtime_error("png: cannot create an image writer: " + OIIO::geterror());
  OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
  OIIO::Filesystem::IOProxy* ptr = &proxy;
  spec.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &ptr);
  if (!out->supports("ioproxy") || !out->open("memory.png", spec) ||
      !out->write_image(OIIO::TypeDesc::UINT8, image.rgb.data()) || !out->close())
    throw std::runtime_error("png: cannot encode the image in memory: " + out->geterror());
  return std::vector<uint8_t>(proxy.buffer().begin(), proxy.buffer().end());
}

RgbImage decode_image(const std::vector<uint8_t>& bytes, const std::string& name) {
  OIIO::Filesystem::IOMemReader proxy(bytes.data(), bytes.size());
  OIIO::ImageSpec config;
  OIIO::Filesystem::IOProxy* ptr = &proxy;
  config.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &ptr);
  auto in = OIIO::ImageInput::open("memory.png", &config);
  if (!in) throw LoadError(name, "", "cannot decode the image bytes: " + OIIO::geterror());
  return read_opened(*in, name);
}

}  // namespace ctrlavatar::geometry
