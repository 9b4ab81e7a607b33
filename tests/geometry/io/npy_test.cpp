#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "geometry/io/npy.hpp"
#include "geometry/io/npz.hpp"
#include "tests/support/fixtures.hpp"

using namespace ctrlavatar;
using geometry::NpyArray;
using geometry::NpyKind;

namespace {

// An .npy image with a hand-written header (version 1.0), padded as numpy pads it.
std::vector<uint8_t> npy_bytes(const std::string& dict, size_t data_bytes, uint8_t major = 1,
                               bool newline = true) {
  std::string header = dict;
  const size_t prefix = major == 1 ? 10 : 12;
  while ((prefix + header.size() + (newline ? 1 : 0)) % 64 != 0) header += ' ';
  if (newline) header += '\n';
  std::vector<uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', major, 0};
  const size_t n = header.size();
  out.push_back(static_cast<uint8_t>(n & 0xff));
  out.push_back(static_cast<uint8_t>(n >> 8));
  if (major != 1) {
    out.push_back(0);
    out.push_back(0);
  }
  out.insert(out.end(), header.begin(), header.end());
  for (size_t i = 0; i < data_bytes; ++i) out.push_back(static_cast<uint8_t>(i));
  return out;
}

NpyArray parse(const std::vector<uint8_t>& b) {
  return geometry::parse_npy(b.data(), b.size(), "mem.npy", "arr");
}

void expect_header_error(const std::string& dict, size_t data_bytes, const std::string& problem) {
  const auto b = npy_bytes(dict, data_bytes);
  test::expect_load_error([&] { parse(b); }, "mem.npy", "arr", problem);
}

}  // namespace

TEST(Npy, HandWrittenHeaderParses) {
  const auto a = parse(npy_bytes("{'descr': '<u1', 'fortran_order': False, 'shape': (2, 3), }", 6));
  EXPECT_EQ(a.shape, (std::vector<size_t>{2, 3}));
  EXPECT_EQ(a.kind, NpyKind::UnsignedInt);
  EXPECT_EQ(a.size(), 6u);
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(a.flat(i), static_cast<double>(i));
  // Key order is free, a 0-d shape is one element, "" quotes are fine.
  const auto s = parse(npy_bytes("{\"shape\": (), 'fortran_order': True, 'descr': '|i1'}", 1));
  EXPECT_TRUE(s.shape.empty());
  EXPECT_EQ(s.size(), 1u);
  const auto one = parse(npy_bytes("{'descr': '|u1', 'fortran_order': False, 'shape': (3,), }", 3));
  EXPECT_EQ(one.shape_string(), "(3,)");
}

TEST(Npy, StrictAboutTheHeader) {
  {
    auto b = npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }", 4);
    b[1] = 'X';
    test::expect_load_error([&] { parse(b); }, "mem.npy", "arr", "bad magic");
  }
  {
    auto b = npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }", 4);
    b[6] = 4;
    test::expect_load_error([&] { parse(b); }, "mem.npy", "arr", "format version 4.0");
  }
  {
    const auto b = npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }", 4, 1, false);
    test::expect_load_error([&] { parse(b); }, "mem.npy", "arr", "no terminating newline");
  }
  expect_header_error("{'descr': '<f4', 'shape': (1,), }", 4, "no 'fortran_order'");
  expect_header_error("{'fortran_order': False, 'shape': (1,), }", 4, "no 'descr'");
  expect_header_error("{'descr': '<f4', 'fortran_order': False}", 4, "no 'shape'");
  expect_header_error("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'extra': 1}", 4,
                      "unsupported value");
  expect_header_error("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'x': 'y'}", 4,
                      "unexpected .npy header key 'x'");
  expect_header_error("{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (1,)}", 4,
                      "given once");
  expect_header_error("{'descr': '<f4', 'fortran_order': 0, 'shape': (1,)}", 4, "unsupported value");
  expect_header_error("{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (1,)}", 4,
                      "structured dtype");
  expect_header_error("{'descr': '<f4', 'fortran_order': False, 'shape': (-1,)}", 4,
                      "not a non-negative integer");
  expect_header_error("{'descr': '<f4', 'fortran_order': False, 'shape': (1,)} junk", 4, "unexpected text");
  expect_header_error("{'descr': '<c8', 'fortran_order': False, 'shape': (1,)}", 8,
                      "unsupported dtype '<c8'");
  expect_header_error("{'descr': '|f4', 'fortran_order': False, 'shape': (1,)}", 4,
                      "unsupported dtype '|f4'");
  expect_header_error("{'descr': '<f3', 'fortran_order': False, 'shape': (1,)}", 3,
                      "unsupported dtype '<f3'");
  expect_header_error("{'descr': '<U5', 'fortran_order': False, 'shape': (1,)}", 20,
                      "unsupported dtype '<U5'");
}

TEST(Npy, StrictAboutTheData) {
  expect_header_error("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", 47,
                      "truncated data: shape (2, 3) of <f8 needs 48 bytes, found 47");
  expect_header_error("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", 49,
                      "1 unexpected bytes");
  std::vector<uint8_t> tiny = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, 200, 0};
  test::expect_load_error([&] { parse(tiny); }, "mem.npy", "arr", "truncated .npy header");
}

TEST(Npy, NonFiniteValuesAreNamed) {
  std::vector<uint8_t> b = npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }", 0);
  const float v[3] = {1.0f, std::nanf(""), 2.0f};
  const auto* p = reinterpret_cast<const uint8_t*>(v);
  b.insert(b.end(), p, p + sizeof(v));
  const auto a = parse(b);
  EXPECT_EQ(a.flat(0), 1.0);
  test::expect_load_error([&] { a.require_finite(); }, "mem.npy", "arr", "element 1 is nan");
  test::expect_load_error(
      [&] {
        a.require_shape({3, 1});
      },
      "mem.npy", "arr", "expected shape (3, 1), got (3,)");
  EXPECT_NO_THROW(a.require_shape({-1}));
}

TEST(Npy, NumpyWrittenVersions) {
  REQUIRE_GEOMETRY_FIXTURES();
  for (const char* f : {"arange_v1.npy", "arange_v2.npy", "arange_v3.npy"}) {
    SCOPED_TRACE(f);
    const auto a = geometry::read_npy(test::geometry_fixture(f));
    EXPECT_EQ(a.descr, "<f4");
    EXPECT_EQ(a.shape, (std::vector<size_t>{2, 3, 4}));
    const auto d = a.to_doubles();
    for (size_t i = 0; i < d.size(); ++i) EXPECT_EQ(d[i], static_cast<double>(i));
  }
}

TEST(Npy, EveryDtypeBothOrdersBothEndians) {
  REQUIRE_GEOMETRY_FIXTURES();
  // Each file holds arange(12).reshape(3, 4) (booleans: i % 2) in Fortran order.
  const std::vector<std::pair<std::string, NpyKind>> files = {
      {"le_i2", NpyKind::SignedInt},   {"be_i4", NpyKind::SignedInt},   {"le_i8", NpyKind::SignedInt},
      {"na_u1", NpyKind::UnsignedInt}, {"be_u2", NpyKind::UnsignedInt}, {"le_u4", NpyKind::UnsignedInt},
      {"na_b1", NpyKind::Bool},        {"le_f8", NpyKind::Float},       {"be_f4", NpyKind::Float}};
  for (const auto& [tag, kind] : files) {
    SCOPED_TRACE(tag);
    const auto a = geometry::read_npy(test::geometry_fixture("dtype_" + tag + ".npy"));
    EXPECT_EQ(a.kind, kind);
    EXPECT_TRUE(a.fortran_order);
    ASSERT_EQ(a.shape, (std::vector<size_t>{3, 4}));
    for (size_t i = 0; i < 12; ++i)
      EXPECT_EQ(a.flat(i), kind == NpyKind::Bool ? double(i % 2) : double(i)) << i;
  }
}

TEST(Npy, PickledObjectsAreRecognisedNotRead) {
  REQUIRE_GEOMETRY_FIXTURES();
  const auto a = geometry::read_npy(test::geometry_fixture("object.npy"));
  EXPECT_TRUE(a.is_object());
  test::expect_load_error([&] { a.to_doubles(); }, "object.npy", "object.npy", "pickled Python objects");
  test::expect_load_error([&] { geometry::read_npy(test::geometry_fixture("float16.npy")); }, "float16.npy",
                          "float16.npy", "unsupported dtype '<f2'");
  test::expect_load_error([&] { geometry::read_npy(test::geometry_fixture("no_such.npy")); }, "no_such.npy",
                          "", "cannot open");
}

TEST(Npz, ListsKeysAndReadsStoredAndDeflated) {
  REQUIRE_GEOMETRY_FIXTURES();
  for (const char* f : {"smplx_f32_c_deflated.npz", "smplx_f64_fortran_stored.npz"}) {
    SCOPED_TRACE(f);
    const geometry::NpzArchive npz(test::geometry_fixture(f));
    EXPECT_TRUE(npz.has("v_template"));
    EXPECT_TRUE(npz.has("joint2num"));
    EXPECT_FALSE(npz.has("v_template.npy"));
    const auto obj = npz.read("part2num");
    EXPECT_TRUE(obj.is_object());
    const auto v = npz.read("v_template");
    EXPECT_EQ(v.shape, (std::vector<size_t>{110, 3}));
    test::expect_load_error([&] { npz.read("nope"); }, f, "nope",
                            "missing key (the archive holds: v_template, f, ");
  }
}

TEST(Npz, BrokenArchives) {
  REQUIRE_GEOMETRY_FIXTURES();
  // Cut in half: the central directory is gone, so the zip cannot even be opened.
  test::expect_load_error([] { geometry::NpzArchive npz(test::geometry_fixture("broken_truncated.npz")); },
                          "broken_truncated.npz", "", "cannot open as an .npz");
  // An entry one row of bytes short of its shape.
  const geometry::NpzArchive shortened(test::geometry_fixture("broken_short_entry.npz"));
  test::expect_load_error([&] { shortened.read("weights"); }, "broken_short_entry.npz", "weights",
                          "truncated data");
  test::expect_load_error([] { geometry::NpzArchive npz(test::geometry_fixture("betas.npy")); }, "betas.npy",
                          "", "cannot open as an .npz");
  // Corrupt deflated bytes inside an otherwise intact archive: the CRC check catches it.
  const auto dir = test::temp_dir("npz-crc");
  const auto copy = dir / "corrupt.npz";
  std::filesystem::copy_file(test::geometry_fixture("smplx_f32_c_deflated.npz"), copy);
  {
    std::fstream f(copy, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(200);  // inside the first entry's compressed data
    const char junk[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
    f.write(junk, sizeof(junk));
  }
  const geometry::NpzArchive corrupt(copy);
  try {
    corrupt.read("v_template");
    ADD_FAILURE() << "a corrupt entry was read without error";
  } catch (const geometry::LoadError& e) {
    EXPECT_EQ(e.field(), "v_template");
    EXPECT_NE(e.file().find("corrupt.npz"), std::string::npos);
  }
}
