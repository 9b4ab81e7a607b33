// host/stages/report: an empty folder names every part as not built (and shows no picture); a
// folder with parts shows them by relative paths that exist, draws a loss plot from loss.jsonl,
// checks the acceptance thresholds both ways, reports unreadable files, embeds the glb for the
// viewer (the base64 decodes to the same bytes) and says so when three.js is missing.
#include "host/stages/report.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "geometry/io/image_io.hpp"

namespace fs = std::filesystem;
using namespace ctrlavatar;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("ctrlavatar_report_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void write(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void small_png(const fs::path& path) {
  fs::create_directories(path.parent_path());
  geometry::RgbImage image{4, 3, std::vector<uint8_t>(4 * 3 * 3, 128)};
  geometry::write_png(image, path);
}

std::string decode_base64(const std::string& text) {
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  uint32_t buffer = 0;
  int bits = 0;
  for (char c : text) {
    if (c == '=') break;
    const size_t v = alphabet.find(c);
    if (v == std::string::npos) continue;
    buffer = (buffer << 6) | static_cast<uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>((buffer >> bits) & 0xFF);
    }
  }
  return out;
}

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

const char* kMetrics = R"({"format": "ctrlavatar-eval", "version": 1, "frames": ["f0003"],
  "rows": [{"name": "avatar", "regions": {"all": {"cd_mm": 5.25, "cd_max_mm": 31.0, "nc": 0.951, "iou": 0.97},
                                          "hands": {"cd_mm": 9.0, "cd_max_mm": 20.0, "nc": 0.8, "iou": null}}},
           {"name": "oracle", "regions": {"all": {"cd_mm": 1.0, "cd_max_mm": 5.0, "nc": 0.99, "iou": 0.99}}}]})";

}  // namespace

TEST(Report, EmptyFolderNamesEveryPartAsNotBuilt) {
  const fs::path dir = fresh_dir("empty");
  ReportRequest request;
  request.dir = dir;
  const ReportSummary s = write_report(request);
  EXPECT_TRUE(s.shown.empty());
  EXPECT_TRUE(s.problems.empty());
  EXPECT_TRUE(s.checks.empty());
  EXPECT_FALSE(s.viewer);
  const std::string md = read(dir / "report.md"), html = read(dir / "report.html");
  // device, timings, subject, avatar, avatar_no_idn, eval, texture, animation, export.
  ASSERT_EQ(s.not_built.size(), 9u);
  for (const std::string& line : s.not_built) {
    EXPECT_NE(md.find("**not built:** " + line), std::string::npos) << line;
    EXPECT_NE(html.find("not built: "), std::string::npos);
  }
  for (const char* stage :
       {"ctrlavatar synth", "ctrlavatar train-geometry --no-idn", "the evaluation stage", "the export stage"})
    EXPECT_NE(md.find(stage), std::string::npos) << stage;
  EXPECT_EQ(md.find("!["), std::string::npos) << "a picture in a report of nothing";
  EXPECT_EQ(html.find("<img"), std::string::npos);
  EXPECT_EQ(html.find("<canvas"), std::string::npos);
}

TEST(Report, ShowsPartsByRelativePathsAndChecksThresholds) {
  const fs::path dir = fresh_dir("parts");
  write(dir / "subject/subject.json", R"({"format": "ctrlavatar-subject", "body_model": {"type": "builtin"},
    "frames": [{"name": "a"}, {"name": "b"}], "split": {"train": ["a"], "test": ["b"]}})");
  small_png(dir / "subject/contact_sheet.png");
  write(dir / "subject/ground_truth/canonical.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 123\nproperty float x\nelement face "
        "45\nend_header\n");
  write(dir / "avatar/avatar.json",
        R"({"format": "ctrlavatar-avatar", "idn": true, "networks": {"occupancy": "occupancy.ckpt"}})");
  write(dir / "avatar/loss.jsonl",
        "{\"step\": 0, \"total\": 2.0}\n{\"step\": 10, \"total\": 1.0}\n{\"step\": 20, \"tot");
  write(dir / "eval/metrics.json", kMetrics);
  for (int i = 0; i < 20; ++i)
    small_png(dir / "animation/frames" / ("f" + std::to_string(1000 + i) + ".png"));
  small_png(dir / "texture/renders/front.png");
  write(dir / "timings.json", R"({"stages": {"synth": 10.5, "train-geometry": 100}})");
  write(dir / "device.json", R"({"device": "pthread-AMD EPYC", "peak_gflops": 150.5, "bandwidth_gbs": 20})");

  ReportRequest request;
  request.dir = dir;
  request.three_dir = dir / "no-three-here";
  const ReportSummary s = write_report(request);
  EXPECT_TRUE(s.problems.empty()) << s.problems.front();
  const std::string md = read(dir / "report.md"), html = read(dir / "report.html");

  // Every picture is a relative path to a file that exists under DIR.
  const std::regex picture(R"(!\[[^\]]*\]\(([^)]+)\))");
  size_t pictures = 0;
  for (auto it = std::sregex_iterator(md.begin(), md.end(), picture); it != std::sregex_iterator();
       ++it, ++pictures) {
    const fs::path p = (*it)[1].str();
    EXPECT_TRUE(p.is_relative()) << p;
    EXPECT_TRUE(fs::is_regular_file(dir / p)) << p;
  }
  // contact sheet, the drawn loss plot, 1 render, 8 of the 20 animation frames.
  EXPECT_EQ(pictures, 11u);
  EXPECT_EQ(count(html, "<img "), 11u);
  EXPECT_TRUE(fs::is_regular_file(dir / "report_assets/avatar_loss.png"));
  EXPECT_NE(md.find("animation/frames/f1000.png"), std::string::npos) << "the first frame";
  EXPECT_NE(md.find("animation/frames/f1019.png"), std::string::npos) << "the last frame";
  EXPECT_NE(md.find("123 vertices, 45 faces"), std::string::npos);
  EXPECT_NE(md.find("| total | 110.5 |"), std::string::npos);
  EXPECT_NE(md.find("| device | pthread-AMD EPYC |"), std::string::npos);
  EXPECT_NE(md.find("| networks.occupancy | occupancy.ckpt |"), std::string::npos);
  EXPECT_NE(md.find("| avatar | 5.25 | 31.00 | 0.951 | 0.970 | 9.00 | 20.00 | 0.800 | — |"),
            std::string::npos)
      << md;

  // Parts still missing: avatar_no_idn, avatar's canonical.ply, texture loss, export; the viewer is not
  // there.
  EXPECT_FALSE(s.viewer);
  EXPECT_NE(md.find("**not built:** avatar_no_idn/"), std::string::npos);
  EXPECT_NE(md.find("**not built:** avatar/canonical.ply"), std::string::npos);
  EXPECT_NE(md.find("**not built:** texture/loss.jsonl"), std::string::npos);
  EXPECT_NE(md.find("**not built:** export/avatar.glb"), std::string::npos);

  ASSERT_EQ(s.checks.size(), 2u);
  EXPECT_TRUE(s.checks[0].pass);
  EXPECT_DOUBLE_EQ(s.checks[0].value, 5.25);
  EXPECT_TRUE(s.checks[1].pass);
  EXPECT_NE(md.find("| test-frame mean CD (mm) | 5.25 | <= 6.00 | pass |"), std::string::npos);

  // The same folder with a worse avatar fails both checks.
  std::string worse = kMetrics;
  worse.replace(worse.find("5.25"), 4, "6.50");
  worse.replace(worse.find("0.951"), 5, "0.920");
  write(dir / "eval/metrics.json", worse);
  const ReportSummary bad = write_report(request);
  ASSERT_EQ(bad.checks.size(), 2u);
  EXPECT_FALSE(bad.checks[0].pass);
  EXPECT_FALSE(bad.checks[1].pass);
  EXPECT_NE(read(dir / "report.md").find("| test-frame NC | 0.920 | >= 0.930 | FAIL |"), std::string::npos);
  EXPECT_NE(read(dir / "report.html").find("<td class=\"fail\">FAIL</td>"), std::string::npos);
}

TEST(Report, TheFoldRegionAndTheCanonicalMeshAreCheckedToo) {
  const fs::path dir = fresh_dir("canonical");
  std::string metrics = kMetrics;
  metrics.insert(metrics.rfind('}'), R"(, "folds": {"avatar_mm": 2.0, "baseline_mm": 2.5, "oracle_mm": 4.0,
    "removed_fraction_of_oracle": 0.5},
    "canonical": {"avatar": {"kept_area_fraction": 0.995, "euler_characteristic": 2,
      "hands": {"left": {"fingers_apart": 5}, "right": {"fingers_apart": 3}},
      "thresholds": {"min_kept_area_fraction": 0.99, "euler_characteristic": 2, "fingers_per_hand": 5}}})");
  write(dir / "eval/metrics.json", metrics);
  ReportRequest request;
  request.dir = dir;
  request.three_dir = dir / "no-three-here";
  const ReportSummary s = write_report(request);
  ASSERT_EQ(s.checks.size(), 8u);
  const std::vector<bool> pass = {true, true, true, true, true, true, true, false};
  for (size_t i = 0; i < pass.size(); ++i) EXPECT_EQ(s.checks[i].pass, pass[i]) << s.checks[i].name;
  const std::string md = read(dir / "report.md");
  EXPECT_NE(
      md.find("| fold region: share of the oracle's (pure LBS) distance removed | 0.50 | >= 0.30 | pass |"),
      std::string::npos);
  EXPECT_NE(md.find("| fold region: avatar − --no-idn baseline (mm) | -0.50 | < 0.00 | pass |"),
            std::string::npos);
  EXPECT_NE(md.find("| canonical mesh: Euler characteristic | 2 | == 2 | pass |"), std::string::npos);
  EXPECT_NE(md.find("| canonical mesh: right hand, fingers apart beyond the knuckles | 3 | >= 5 | FAIL |"),
            std::string::npos);

  // An avatar worse than its baseline in the fold region, with a handle (Euler 0) and 2% lost.
  metrics.replace(metrics.find("\"baseline_mm\": 2.5"), 18, "\"baseline_mm\": 1.5");
  metrics.replace(metrics.find("\"euler_characteristic\": 2,"), 26, "\"euler_characteristic\": 0,");
  metrics.replace(metrics.find("0.995"), 5, "0.980");
  write(dir / "eval/metrics.json", metrics);
  const ReportSummary bad = write_report(request);
  ASSERT_EQ(bad.checks.size(), 8u);
  EXPECT_FALSE(bad.checks[3].pass) << bad.checks[3].name;
  EXPECT_FALSE(bad.checks[4].pass) << bad.checks[4].name;
  EXPECT_FALSE(bad.checks[5].pass) << bad.checks[5].name;
}

TEST(Report, UnreadableFilesAreNamedAndTheReportIsStillWritten) {
  const fs::path dir = fresh_dir("broken");
  write(dir / "eval/metrics.json", "{\"rows\": [");
  write(dir / "timings.json", "{\"stages\": {\"synth\": \"soon\"}}");
  write(dir / "avatar/loss.jsonl", "{\"step\": 0, \"total\": 1}\nnot json\n{\"step\": 2, \"total\": 1}\n");
  write(dir / "export/avatar.glb", "PNG pretending");
  ReportRequest request;
  request.dir = dir;
  const ReportSummary s = write_report(request);
  ASSERT_EQ(s.problems.size(), 4u);
  const std::string md = read(dir / "report.md");
  for (const char* file : {"eval/metrics.json: is not valid JSON", "timings.json: no stage",
                           "avatar/loss.jsonl", "export/avatar.glb: is not a binary glTF"})
    EXPECT_NE(md.find(std::string("**unreadable:** ") + file), std::string::npos) << file;
  EXPECT_NE(md.find("line 2"), std::string::npos) << "the bad jsonl line is named";
  EXPECT_TRUE(fs::is_regular_file(dir / "report.html"));
}

TEST(Report, EmbedsTheGlbForTheViewer) {
  const fs::path dir = fresh_dir("viewer");
  const fs::path three = dir / "three";
  write(three / "three.min.js", "var THREE = {};\n");
  write(three / "examples/js/loaders/GLTFLoader.js", "THREE.GLTFLoader = function () {};\n");
  ReportRequest request;
  request.dir = dir;
  request.three_dir = three;
  // Lengths 13, 14 and 15: every base64 padding case.
  for (const std::string& glb :
       {std::string("glTF\x02\0\0\0\x0d\0\0\0\xff", 13), std::string("glTF\x02\0\0\0\x0e\0\0\0\x80\x01", 14),
        std::string("glTF\x02\0\0\0\x0f\0\0\0abc", 15)}) {
    write(dir / "export/avatar.glb", glb);
    const ReportSummary s = write_report(request);
    EXPECT_TRUE(s.viewer);
    const std::string html = read(dir / "report.html");
    const std::string open = "<script type=\"application/octet-stream\" id=\"avatar-glb\">";
    const size_t begin = html.find(open);
    ASSERT_NE(begin, std::string::npos);
    const size_t end = html.find("</script>", begin);
    EXPECT_EQ(decode_base64(html.substr(begin + open.size(), end - begin - open.size())), glb);
    EXPECT_NE(html.find("<script src=\"report_assets/three.min.js\"></script>"), std::string::npos);
    EXPECT_EQ(read(dir / "report_assets/GLTFLoader.js"), read(three / "examples/js/loaders/GLTFLoader.js"));
    EXPECT_NE(html.find("AnimationMixer"), std::string::npos);
  }
  // Without three.js the viewer is a not-built line, the glb still listed.
  fs::remove_all(three);
  const ReportSummary s = write_report(request);
  EXPECT_FALSE(s.viewer);
  EXPECT_NE(read(dir / "report.md").find("**not built:** the interactive viewer"), std::string::npos);
  EXPECT_NE(read(dir / "report.md").find("| export/avatar.glb | 15 B |"), std::string::npos);
}

TEST(Report, RefusesAMissingFolder) {
  ReportRequest request;
  request.dir = fs::temp_directory_path() / "ctrlavatar_report_test_no_such_folder";
  EXPECT_THROW(write_report(request), std::invalid_argument);
}

namespace {
// The scratch folders go when the tests end.
struct RemoveScratch : ::testing::Environment {
  void TearDown() override {
    fs::remove_all(fs::temp_directory_path() / ("ctrlavatar_report_test_" + std::to_string(::getpid())));
  }
};
const auto* const kRemoveScratch = ::testing::AddGlobalTestEnvironment(new RemoveScratch);
}  // namespace
