#include "nn/checkpoint.hpp"

#include <cstring>
#include <fstream>
#include <string_view>
#include <vector>

#include "host/base/atomic_file.hpp"
#include "host/base/json_depth.hpp"
#include "host/base/sha256.hpp"

namespace ctrlavatar::nn {

namespace {

constexpr char kMagic[8] = {'C', 'T', 'R', 'L', 'A', 'V', 'C', 'K'};
constexpr size_t kFixedHeader = 8 + 4 + 4 + 8;
constexpr size_t kDigest = 32;

template <class T>
void put(std::vector<unsigned char>& out, T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.insert(out.end(), b, b + sizeof(T));
}

template <class T>
T get(const std::vector<unsigned char>& in, size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof(T));
  return v;
}

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& what) {
  throw CheckpointError("checkpoint " + file.string() + ": " + what);
}

}  // namespace

void save_checkpoint(ocl::Context& ctx, const std::filesystem::path& file, const ParameterStore& store,
                     Adam& adam, const nlohmann::json& config) {
  auto& q = ctx.queue();
  const size_t N = store.size();
  nlohmann::json header;
  header["step"] = adam.steps();
  header["config"] = config;
  header["parameters"] = N;
  header["sections"] = {"params", "adam_m", "adam_v"};
  auto& tensors = header["tensors"] = nlohmann::json::array();
  for (const auto& v : store.views())
    tensors.push_back({{"name", v.name}, {"offset", v.offset}, {"count", v.count}, {"group", v.group}});
  const std::string h = header.dump();

  std::vector<unsigned char> out;
  out.reserve(kFixedHeader + h.size() + 3 * N * sizeof(float) + kDigest);
  out.insert(out.end(), kMagic, kMagic + 8);
  put<std::uint32_t>(out, kCheckpointVersion);
  put<std::uint32_t>(out, 0);
  put<std::uint64_t>(out, h.size());
  out.insert(out.end(), h.begin(), h.end());
  const size_t payload = out.size();
  out.resize(payload + 3 * N * sizeof(float));
  std::vector<float> f(3 * N);
  store.params().download(q, f.data(), N, 0);
  adam.m().download(q, f.data() + N, N, 0);
  adam.v().download(q, f.data() + 2 * N, N, 0);
  if (N) std::memcpy(out.data() + payload, f.data(), f.size() * sizeof(float));
  const auto digest = sha256(out.data(), out.size());
  out.insert(out.end(), digest.begin(), digest.end());

  try {
    write_file_atomically(file, std::string_view(reinterpret_cast<const char*>(out.data()), out.size()));
  } catch (const std::runtime_error& e) {
    fail(file, e.what());
  }
}

std::uint64_t load_checkpoint(ocl::Context& ctx, const std::filesystem::path& file, ParameterStore& store,
                              Adam& adam, const nlohmann::json& config) {
  std::ifstream is(file, std::ios::binary);
  if (!is) fail(file, "cannot open");
  std::vector<unsigned char> in((std::istreambuf_iterator<char>(is)), std::istreambuf_iterator<char>());
  if (in.size() < 8 || std::memcmp(in.data(), kMagic, 8) != 0)
    fail(file, in.size() < 8 ? "truncated: " + std::to_string(in.size()) + " bytes, not even the magic"
                             : "not a ctrlavatar checkpoint (wrong magic)");
  if (in.size() < kFixedHeader + kDigest)
    fail(file, "truncated: " + std::to_string(in.size()) + " bytes, shorter than the fixed header");
  const auto version = get<std::uint32_t>(in, 8);
  if (version != kCheckpointVersion)
    fail(file, "format version " + std::to_string(version) + ", this build reads version " +
                   std::to_string(kCheckpointVersion));
  const auto hsize = get<std::uint64_t>(in, 16);
  if (hsize > in.size() - kFixedHeader - kDigest)
    fail(file, "truncated: the header claims " + std::to_string(hsize) + " bytes, the file has " +
                   std::to_string(in.size()));
  nlohmann::json header;
  const std::string_view header_text(reinterpret_cast<const char*>(in.data()) + kFixedHeader, hsize);
  if (scan_json_nesting(header_text).too_deep())
    fail(file, "corrupt header: JSON nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
  try {
    header = nlohmann::json::parse(header_text);
  } catch (const nlohmann::json::exception& e) {
    fail(file, std::string("corrupt header: ") + e.what());
  }
  size_t N = 0;
  try {
    N = header.at("parameters").get<size_t>();
  } catch (const nlohmann::json::exception& e) {
    fail(file, std::string("corrupt header: ") + e.what());
  }
  const size_t want = kFixedHeader + hsize + 3 * N * sizeof(float) + kDigest;
  if (in.size() != want)
    fail(file, (in.size() < want ? "truncated: " : "trailing bytes: ") + std::to_string(in.size()) +
                   " bytes, expected " + std::to_string(want) + " for " + std::to_string(N) + " parameters");
  const auto digest = sha256(in.data(), in.size() - kDigest);
  if (std::memcmp(digest.data(), in.data() + in.size() - kDigest, kDigest) != 0)
    fail(file, "checksum mismatch: the file is corrupted");

  if (header.value("config", nlohmann::json()) != config)
    fail(file, "config differs from the model's: file " + header.value("config", nlohmann::json()).dump() +
                   ", model " + config.dump());
  // Every tensor of the model must be in the file with the same place and size, and no other.
  const auto& tensors = header.at("tensors");
  for (const auto& v : store.views()) {
    const nlohmann::json* found = nullptr;
    for (const auto& t : tensors)
      if (t.at("name") == v.name) found = &t;
    if (!found) fail(file, "tensor '" + v.name + "' of the model is missing from the file");
    const size_t count = found->at("count").get<size_t>(), offset = found->at("offset").get<size_t>();
    if (count != v.count)
      fail(file, "tensor '" + v.name + "' has " + std::to_string(count) +
                     " elements in the file, the model needs " + std::to_string(v.count));
    const int group = found->value("group", 0);
    if (group != v.group)
      fail(file, "tensor '" + v.name + "' is in parameter group " + std::to_string(group) +
                     " in the file, the model has group " + std::to_string(v.group));
    if (offset != v.offset)
      fail(file, "tensor '" + v.name + "' is at offset " + std::to_string(offset) +
                     " in the file, the model has " + std::to_string(v.offset));
  }
  for (const auto& t : tensors) {
    bool known = false;
    for (const auto& v : store.views()) known = known || t.at("name") == v.name;
    if (!known)
      fail(file, "tensor '" + t.at("name").get<std::string>() + "' of the file is not in the model");
  }
  if (N != store.size())
    fail(file, std::to_string(N) + " parameters in the file, the model has " + std::to_string(store.size()));

  auto& q = ctx.queue();
  std::vector<float> f(3 * N);
  if (N) std::memcpy(f.data(), in.data() + kFixedHeader + hsize, f.size() * sizeof(float));
  store.params().upload(q, f.data(), N, 0);
  adam.m().upload(q, f.data() + N, N, 0);
  adam.v().upload(q, f.data() + 2 * N, N, 0);
  const auto step = header.at("step").get<std::uint64_t>();
  adam.set_steps(step);
  return step;
}

}  // namespace ctrlavatar::nn
