// `ctrlavatar report DIR` end to end: an empty folder gives exit status 0 and lists what is not
// built; a failed acceptance check or an unreadable file gives 1 (the report still written); a
// missing folder is an error naming it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {
std::string cli() { return CTRLAVATAR_CLI; }
void write(const std::filesystem::path& p, const std::string& text) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}
}  // namespace

TEST(ReportCli, ExitStatusFollowsChecksAndProblems) {
  const auto dir = test::temp_dir("report-cli");
  std::string out;
  ASSERT_EQ(test::run_command(cli() + " report " + dir.string(), out), 0) << out;
  EXPECT_NE(out.find("not built: subject/"), std::string::npos) << out;
  EXPECT_TRUE(std::filesystem::is_regular_file(dir / "report.md"));
  EXPECT_TRUE(std::filesystem::is_regular_file(dir / "report.html"));

  write(dir / "eval/metrics.json", R"({"rows": {"avatar": {"all": {"cd_mm": 4.0, "nc": 0.95}}}})");
  ASSERT_EQ(test::run_command(cli() + " report " + dir.string(), out), 0) << out;
  EXPECT_NE(out.find("pass: test-frame mean CD (mm) 4 <= 6"), std::string::npos) << out;

  write(dir / "eval/metrics.json", R"({"rows": {"avatar": {"all": {"cd_mm": 8.0, "nc": 0.95}}}})");
  EXPECT_EQ(test::run_command(cli() + " report " + dir.string(), out), 1) << out;
  EXPECT_NE(out.find("FAIL: test-frame mean CD (mm) 8 <= 6"), std::string::npos) << out;

  write(dir / "eval/metrics.json", "{");
  EXPECT_EQ(test::run_command(cli() + " report " + dir.string(), out), 1) << out;
  EXPECT_NE(out.find("unreadable: eval/metrics.json: is not valid JSON"), std::string::npos) << out;

  EXPECT_NE(test::run_command(cli() + " report " + (dir / "missing").string(), out), 0);
  EXPECT_NE(out.find("missing: not a folder"), std::string::npos) << out;
}
