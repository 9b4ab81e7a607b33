// Every reader on truncated and corrupted copies of good files: a LoadError or a valid result,
// never a crash, a hang, another exception type or a huge allocation.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <random>

#include "geometry/body/bvh.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/io/npy.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/body/smplx_model.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

std::vector<char> bytes_of(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

std::filesystem::path write(const std::filesystem::path& name, const std::vector<char>& b) {
  static const auto dir = test::temp_dir("robust");
  const auto p = dir / name;
  std::ofstream(p, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size()));
  return p;
}

// Runs `load`; returns true if it threw LoadError, false if it returned; fails on anything else.
template <class F>
bool load_error_or_ok(F&& load, const std::string& what) {
  try {
    load();
    return false;
  } catch (const LoadError&) {
    return true;
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": threw something other than LoadError: " << e.what();
    return true;
  }
}

// Cut points: every byte for small files, a geometric spread for big ones.
std::vector<size_t> cuts(size_t n) {
  std::vector<size_t> c;
  if (n <= 400) {
    for (size_t i = 0; i < n; ++i) c.push_back(i);
  } else {
    // Denser near the start (headers), sparser through bulk data.
    for (double x = 1; x<static_cast<double>(n); x *= n> 100000 ? 1.8 : 1.35)
      c.push_back(static_cast<size_t>(x));
    c.push_back(n - 1);
  }
  return c;
}

}  // namespace

TEST(Robustness, NpyEveryPrefixAndEveryByteFlipped) {
  REQUIRE_GEOMETRY_FIXTURES();
  for (const char* f : {"arange_v1.npy", "arange_v2.npy", "dtype_be_i4.npy", "object.npy"}) {
    const auto b = bytes_of(test::geometry_fixture(f));
    const auto* u = reinterpret_cast<const uint8_t*>(b.data());
    // Every strict prefix is an error (an object array's pickle is not read, so only its header counts).
    const bool object = std::string(f) == "object.npy";
    for (size_t n : cuts(b.size()))
      if (!object || n < 128) {
        EXPECT_TRUE(load_error_or_ok([&] { parse_npy(u, n, f, "x"); },
                                     std::string(f) + " cut at " + std::to_string(n)))
            << f << " " << n;
      }
    for (size_t i = 0; i < b.size(); ++i) {
      std::vector<uint8_t> c(u, u + b.size());
      c[i] ^= 0xA5;
      load_error_or_ok([&] { parse_npy(c.data(), c.size(), f, "x").to_doubles(); },
                       std::string(f) + " flipped at " + std::to_string(i));
    }
  }
}

TEST(Robustness, SmplxNpzTruncatedAndCorrupted) {
  REQUIRE_GEOMETRY_FIXTURES();
  for (const char* f : {"smplx_f32_c_deflated.npz", "smplx_f64_fortran_stored.npz"}) {
    const auto b = bytes_of(test::geometry_fixture(f));
    for (size_t n : cuts(b.size())) {
      const auto p =
          write(std::string("cut_") + f, std::vector<char>(b.begin(), b.begin() + static_cast<long>(n)));
      EXPECT_TRUE(load_error_or_ok([&] { load_smplx(p); }, std::string(f) + " cut at " + std::to_string(n)))
          << n;
    }
    std::mt19937 rng(11);
    for (int k = 0; k < 25; ++k) {
      std::vector<char> c = b;
      c[std::uniform_int_distribution<size_t>(0, c.size() - 1)(rng)] ^= static_cast<char>(1 << (k % 8));
      const auto p = write(std::string("flip_") + f, c);
      load_error_or_ok([&] { load_smplx(p); }, std::string(f) + " flip " + std::to_string(k));
    }
  }
}

TEST(Robustness, GltfTruncatedAndCorrupted) {
  REQUIRE_GEOMETRY_FIXTURES();
  const auto glb = bytes_of(test::geometry_fixture("skinned.glb"));
  for (size_t n : cuts(glb.size())) {
    const auto p = write("cut.glb", std::vector<char>(glb.begin(), glb.begin() + static_cast<long>(n)));
    EXPECT_TRUE(load_error_or_ok([&] { load_gltf_skin(p); }, "skinned.glb cut at " + std::to_string(n))) << n;
  }
  std::mt19937 rng(5);
  for (int k = 0; k < 300; ++k) {
    std::vector<char> c = glb;
    c[std::uniform_int_distribution<size_t>(0, c.size() - 1)(rng)] ^= static_cast<char>(1 << (k % 8));
    const auto p = write("flip.glb", c);
    load_error_or_ok([&] { load_gltf_skin(p); }, "skinned.glb flip " + std::to_string(k));
  }
}

TEST(Robustness, BvhAndPoseJsonTruncated) {
  REQUIRE_GEOMETRY_FIXTURES();
  const char* cmu = "/usr/share/assimp/models/BVH/01_03.bvh";
  if (std::filesystem::exists(cmu)) {
    const auto b = bytes_of(cmu);
    for (size_t n : cuts(b.size())) {
      const auto p = write("cut.bvh", std::vector<char>(b.begin(), b.begin() + static_cast<long>(n)));
      // A cut inside the last frame line can leave a valid file with one number less: fine either way.
      load_error_or_ok([&] { read_bvh(p); }, "01_03.bvh cut at " + std::to_string(n));
    }
  }
  const auto j = bytes_of(test::geometry_fixture("amass_smplx.json"));
  for (size_t n : cuts(j.size())) {
    const auto p = write("cut.json", std::vector<char>(j.begin(), j.begin() + static_cast<long>(n)));
    EXPECT_TRUE(
        load_error_or_ok([&] { read_smplx_motion(p); }, "amass_smplx.json cut at " + std::to_string(n)))
        << n;
  }
}
