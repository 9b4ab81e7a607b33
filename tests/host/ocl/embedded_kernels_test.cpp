#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "host/ocl/kernel_sources.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

TEST(EmbeddedKernels, EveryKernelFileIsEmbeddedWithIncludesExpanded) {
  const auto& all = kernels::embedded_kernels();
  ASSERT_GE(all.size(), 3u);
  for (const auto& k : all) {
    EXPECT_EQ(k.source.find("#include"), std::string_view::npos) << k.name;
    // The embedded text starts at the original file and line.
    EXPECT_EQ(k.source.rfind("#line 1 \"" + std::string(k.name) + "\"", 0), 0u) << k.name;
  }
  const auto reduce = kernels::source("ocl_reduce.cl");
  EXPECT_NE(reduce.find("inline float hsum16"), std::string_view::npos)
      << "common.cl not expanded into ocl_reduce.cl";
  EXPECT_NE(reduce.find("#line 1 \"common.cl\""), std::string_view::npos);
}

TEST(EmbeddedKernels, EmbeddedTextMatchesTheFileOnDisk) {
  // What was embedded is the current kernels/ocl_reduce.cl (the build re-embeds on every change).
  std::ifstream in(std::string(CTRLAVATAR_SOURCE_DIR) + "/kernels/ocl_reduce.cl");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string line;
  std::istringstream file(ss.str());
  const auto embedded = std::string(kernels::source("ocl_reduce.cl"));
  while (std::getline(file, line)) {
    if (line.rfind("#include", 0) == 0) continue;
    EXPECT_NE(embedded.find(line), std::string::npos) << line;
  }
}

TEST(EmbeddedKernels, UnknownFileNamesTheKnownOnes) {
  try {
    kernels::source("nope.cl");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("ocl_reduce.cl"), std::string::npos) << e.what();
  }
}

TEST(EmbeddedKernels, EveryEmbeddedFileBuildsOnTheDevice) {
  auto& ctx = test::context();
  for (const auto& k : kernels::embedded_kernels()) {
    const auto& prog = ctx.program(k.name);
    // Files of shared helpers (common.cl, deform_small_linalg.cl) build but define no kernel.
    const bool defines_kernels = k.source.find("__kernel") != std::string_view::npos;
    EXPECT_EQ(!prog.kernel_names().empty(), defines_kernels) << k.name;
  }
}

}  // namespace
