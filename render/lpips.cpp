#include "render/lpips.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "geometry/io/load_error.hpp"
#include "host/base/atomic_file.hpp"

namespace ctrlavatar::render {

namespace {

constexpr char kMagic[8] = {'C', 'A', 'L', 'P', 'I', 'P', 'S', '\n'};
constexpr uint32_t kVersion = 1, kMaxChannels = 4096;

std::string conv_name(size_t l) {
  static const char* names[kLpipsConvs] = {"conv1_1", "conv1_2", "conv2_1", "conv2_2", "conv3_1",
                                           "conv3_2", "conv3_3", "conv4_1", "conv4_2", "conv4_3",
                                           "conv5_1", "conv5_2", "conv5_3"};
  return names[l];
}

// The convolution whose ReLU output head h compares.
size_t head_layer(size_t h) {
  static const size_t layers[kLpipsHeads] = {1, 3, 6, 9, 12};
  return layers[h];
}

}  // namespace

LpipsWeights read_lpips_weights(const std::filesystem::path& path) {
  using geometry::LoadError;
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw LoadError(file, "file", "cannot be opened");
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t pos = 0;
  auto take = [&](void* out, size_t n, const std::string& field, const std::string& what) {
    if (bytes.size() - pos < n)
      throw LoadError(file, field,
                      "file ends after " + std::to_string(bytes.size() - pos) + " of the " +
                          std::to_string(n) + " bytes of " + what);
    std::memcpy(out, bytes.data() + pos, n);
    pos += n;
  };
  auto take_u32 = [&](const std::string& field) {
    uint8_t b[4];
    take(b, 4, field, "a uint32");
    return uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24;
  };
  auto take_floats = [&](std::vector<float>& v, size_t n, const std::string& field) {
    v.resize(n);
    take(v.data(), 4 * n, field, std::to_string(n) + " float32 values");
    for (size_t i = 0; i < n; ++i)
      if (!std::isfinite(v[i])) throw LoadError(file, field, "value " + std::to_string(i) + " is not finite");
  };
  char magic[8];
  take(magic, 8, "magic", "the magic string");
  if (std::memcmp(magic, kMagic, 8) != 0)
    throw LoadError(file, "magic",
                    "not a ctrlavatar LPIPS weight file (expected \"CALPIPS\\n\"; docs/formats.md)");
  const uint32_t version = take_u32("version");
  if (version != kVersion)
    throw LoadError(file, "version", "version " + std::to_string(version) + ", this build reads version 1");
  const uint32_t convs = take_u32("convolution count");
  if (convs != kLpipsConvs)
    throw LoadError(file, "convolution count", std::to_string(convs) + ", VGG16 to relu5_3 has 13");
  LpipsWeights w;
  w.source = file;
  for (size_t l = 0; l < kLpipsConvs; ++l) {
    const std::string name = conv_name(l);
    VggConvWeights c;
    const uint32_t cout = take_u32(name + " cout"), cin = take_u32(name + " cin");
    const uint32_t kh = take_u32(name + " kh"), kw = take_u32(name + " kw");
    if (kh != 3 || kw != 3) throw LoadError(file, name + " kernel size", "not 3×3");
    if (cout == 0 || cout > kMaxChannels)
      throw LoadError(file, name + " cout", std::to_string(cout) + " channels (1 to 4096)");
    const size_t want_cin = l == 0 ? 3 : w.convs.back().cout;
    if (cin != want_cin)
      throw LoadError(file, name + " cin",
                      std::to_string(cin) + " input channels, expected " + std::to_string(want_cin));
    c.cin = cin, c.cout = cout;
    take_floats(c.weight, size_t(cout) * cin * 9, name + " weight");
    take_floats(c.bias, cout, name + " bias");
    w.convs.push_back(std::move(c));
  }
  const uint32_t heads = take_u32("head count");
  if (heads != kLpipsHeads) throw LoadError(file, "head count", std::to_string(heads) + ", LPIPS-VGG has 5");
  for (size_t h = 0; h < kLpipsHeads; ++h) {
    const std::string name = "lin" + std::to_string(h);
    const uint32_t ch = take_u32(name + " channels");
    if (ch != w.convs[head_layer(h)].cout)
      throw LoadError(file, name + " channels",
                      std::to_string(ch) + ", its layer " + conv_name(head_layer(h)) + " has " +
                          std::to_string(w.convs[head_layer(h)].cout));
    std::vector<float> v;
    take_floats(v, ch, name + " weight");
    for (size_t i = 0; i < v.size(); ++i)
      if (v[i] < 0) throw LoadError(file, name + " weight", "value " + std::to_string(i) + " is negative");
    w.heads.push_back(std::move(v));
  }
  if (pos != bytes.size())
    throw LoadError(file, "end", std::to_string(bytes.size() - pos) + " bytes after the last head");
  return w;
}

void write_lpips_weights(const std::filesystem::path& path, const LpipsWeights& w) {
  if (w.convs.size() != kLpipsConvs || w.heads.size() != kLpipsHeads)
    throw std::invalid_argument("write_lpips_weights: needs 13 convolutions and 5 heads");
  std::string out(kMagic, 8);
  auto put = [&](uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  };
  auto put_floats = [&](const std::vector<float>& v) {
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * 4);
  };
  put(kVersion);
  put(uint32_t(kLpipsConvs));
  for (const auto& c : w.convs) {
    if (c.weight.size() != c.cout * c.cin * 9 || c.bias.size() != c.cout)
      throw std::invalid_argument("write_lpips_weights: a layer's arrays do not match its channel counts");
    put(uint32_t(c.cout)), put(uint32_t(c.cin)), put(3), put(3);
    put_floats(c.weight);
    put_floats(c.bias);
  }
  put(uint32_t(kLpipsHeads));
  for (const auto& h : w.heads) {
    put(uint32_t(h.size()));
    put_floats(h);
  }
  write_file_atomically(path, out);
}

Lpips::Lpips(ocl::Context& ctx, const LpipsWeights& w) : ctx_(ctx), ops_(ctx), source_(w.source) {
  if (w.convs.size() != kLpipsConvs || w.heads.size() != kLpipsHeads)
    throw std::invalid_argument("LPIPS: needs 13 convolutions and 5 heads");
  for (const auto& c : w.convs) convs_.push_back(ops_.upload(c));
  for (const auto& h : w.heads) heads_.emplace_back(h.begin(), h.end());
}

double Lpips::distance(const float* a, const float* b, size_t height, size_t width) {
  auto& q = ctx_.queue();
  ImageShape s{2, height, width, 3};
  s.validate("LPIPS");
  const size_t P = height * width;
  std::vector<float> x(2 * P * 3);
  for (size_t p = 0; p < P; ++p)
    for (int c = 0; c < 3; ++c) {
      x[p * 3 + c] = float((2.0 * a[p * 3 + c] - 1.0 - kLpipsShift[c]) / kLpipsScale[c]);
      x[(P + p) * 3 + c] = float((2.0 * b[p * 3 + c] - 1.0 - kLpipsShift[c]) / kLpipsScale[c]);
    }
  auto ensure = [&](ocl::Buffer<float>& buf, size_t n, const char* label) -> ocl::Buffer<float>& {
    if (buf.size() < n) buf = ocl::Buffer<float>(ctx_, n, label);
    return buf;
  };
  ensure(x_, x.size(), "lpips input").upload(q, x.data(), x.size());
  // Ping-pong between two buffers: x_ (input / pooled) → y_ (conv output) → p_ ...
  ocl::Buffer<float>* in = &x_;
  double total = 0;
  size_t head = 0;
  std::vector<float> f;
  for (size_t l = 0; l < kLpipsConvs; ++l) {
    ImageShape o = s;
    o.channels = convs_[l].cout;
    ocl::Buffer<float>& out = ensure(in == &y_ ? p_ : y_, o.elements(), "lpips features");
    ops_.conv_forward(convs_[l], *in, s, out);
    s = o;
    in = &out;
    if (lpips_block_end(l)) {
      // φ̂ per pixel, both images, then the head's weighted squared difference, mean over pixels.
      const size_t C = s.channels, HW = s.height * s.width;
      f.resize(s.elements());
      out.download(q, f.data(), f.size());
      double sum = 0;
      for (size_t p = 0; p < HW; ++p) {
        const float* fa = &f[p * C];
        const float* fb = &f[(HW + p) * C];
        double na = 0, nb = 0;
        for (size_t c = 0; c < C; ++c) na += double(fa[c]) * fa[c], nb += double(fb[c]) * fb[c];
        na = std::sqrt(na) + 1e-10, nb = std::sqrt(nb) + 1e-10;
        for (size_t c = 0; c < C; ++c) {
          const double d = fa[c] / na - fb[c] / nb;
          sum += heads_[head][c] * d * d;
        }
      }
      total += sum / double(HW);
      ++head;
      if (l + 1 < kLpipsConvs) {
        ImageShape pshape = s;
        pshape.height /= 2;
        pshape.width /= 2;
        if (pshape.height == 0 || pshape.width == 0)
          throw std::invalid_argument("LPIPS: " + std::to_string(height) + "x" + std::to_string(width) +
                                      " is too small for VGG16's four pools (16 px per side at least)");
        ocl::Buffer<float>& pooled = ensure(in == &y_ ? p_ : y_, pshape.elements(), "lpips pooled");
        ops_.pool_forward(out, s, pooled);
        s = pshape;
        in = &pooled;
      }
    }
  }
  return total;
}

}  // namespace ctrlavatar::render
