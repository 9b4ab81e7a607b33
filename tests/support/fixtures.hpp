#pragma once
// Where the generated fixtures and the shared CC0 data live, with skips when they are absent.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/support/test_context.hpp"

namespace ctrlavatar::test {

inline std::filesystem::path geometry_fixture(const std::string& name) {
  return std::filesystem::path(CTRLAVATAR_GEOMETRY_FIXTURES) / name;
}
inline bool have_geometry_fixtures() { return std::string(CTRLAVATAR_GEOMETRY_FIXTURES).size() > 0; }
inline std::filesystem::path shared_data(const std::string& relative) {
  const auto dir = shared_dir();
  return dir.empty() ? std::filesystem::path() : dir / "data" / relative;
}

}  // namespace ctrlavatar::test

#define REQUIRE_GEOMETRY_FIXTURES()                \
  if (!ctrlavatar::test::have_geometry_fixtures()) \
  GTEST_SKIP() << "no numpy: SMPL-X fixtures were not generated"
#define REQUIRE_SHARED(path)                                         \
  if (ctrlavatar::test::shared_data(path).empty() ||                 \
      !std::filesystem::exists(ctrlavatar::test::shared_data(path))) \
  GTEST_SKIP() << "../shared/data/" << path << " is absent"

#include "geometry/io/load_error.hpp"

namespace ctrlavatar::test {

// Runs `f`, which must throw geometry::LoadError whose file contains `file_part`, whose field is
// `field`, and whose message contains `problem`.
template <class F>
void expect_load_error(F&& f, const std::string& file_part, const std::string& field,
                       const std::string& problem) {
  try {
    f();
    ADD_FAILURE() << "no LoadError thrown (expected field '" << field << "': " << problem << ")";
  } catch (const geometry::LoadError& e) {
    EXPECT_NE(e.file().find(file_part), std::string::npos)
        << "file '" << e.file() << "' lacks '" << file_part << "'; " << e.what();
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_NE(std::string(e.what()).find(problem), std::string::npos)
        << "message lacks '" << problem << "': " << e.what();
  }
}

}  // namespace ctrlavatar::test
