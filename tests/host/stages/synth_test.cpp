// The synth stage: a tiny subject on the built-in body, the same seed the same bytes, another seed
// other bytes, nothing left behind, the files readable as what they claim; and the check stage on
// it. (The generator's promises: tests/geometry/synth/subject_synthesizer_test.cpp.)
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "host/stages/check.hpp"
#include "host/stages/synth.hpp"
#include "geometry/body/body_loader.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/synth/garment_binding_io.hpp"
#include "geometry/io/obj_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/synth/synth_motion.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using geometry::SmplxPose;

namespace {

std::map<std::string, std::string> folder_bytes(const std::filesystem::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.is_regular_file()) {
      std::ifstream in(e.path(), std::ios::binary);
      std::ostringstream ss;
      ss << in.rdbuf();
      out[std::filesystem::relative(e.path(), dir).string()] = ss.str();
    }
  return out;
}

}  // namespace

// Same seed, same bytes; another seed, other bytes; `check` clean. (Unmeasured, for speed: the
// CLI test runs the measured stage.)
TEST(Synth, TinySubjectIsDeterministicAndChecked) {
  const auto dir = test::temp_dir("synth");
  SynthRequest r;
  r.seed = 7;
  std::ostringstream log;
  for (const char* name : {"a", "b"}) {
    r.out = dir / name;
    synthesize(r, nullptr, log);
  }
  r.seed = 8;
  r.out = dir / "c";
  synthesize(r, nullptr, log);
  std::printf("%s", log.str().c_str());

  const auto a = folder_bytes(dir / "a"), b = folder_bytes(dir / "b"), c = folder_bytes(dir / "c");
  ASSERT_GE(
      a.size(),
      15u);  // subject.json, 4 scans, 4 poses, 6 ground truth (atlas, mtl, obj, ply, 2 json), contact sheet
  EXPECT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(bytes == b.at(name)) << name << " differs between two runs with the same seed";
  }
  for (const char* name : {"ground_truth/atlas.png", "scans/f0003.ply", "poses/f0002.json",
                           "ground_truth/canonical.obj", "contact_sheet.png"})
    EXPECT_FALSE(a.at(name) == c.at(name)) << name << " is the same for another seed";
  EXPECT_FALSE(std::filesystem::exists(dir / (".a.tmp-" + std::to_string(::getpid()))))
      << "temporary folder left behind";

  const auto problems = check_subject(dir / "a");
  for (const auto& p : problems) ADD_FAILURE() << p.text();
  // Scans are welded binary PLY with posed normals and vertex colours, on the canonical surface's
  // vertices and faces; the ground truth carries the atlas through its per-corner uvs.
  const geometry::TriangleMesh scan = geometry::read_ply(dir / "a/scans/f0001.ply");
  const geometry::TriangleMesh canonical = geometry::read_ply(dir / "a/ground_truth/canonical.ply");
  EXPECT_EQ(scan.vertex_count(), canonical.vertex_count());
  EXPECT_EQ(scan.triangles, canonical.triangles);
  EXPECT_EQ(scan.colors, canonical.colors);
  EXPECT_EQ(scan.colors.size(), 3 * scan.vertex_count());
  ASSERT_EQ(scan.normals.size(), 3 * scan.vertex_count());
  for (size_t i = 0; i < scan.vertex_count(); i += 97) {
    const double len = std::hypot(scan.normals[3 * i], scan.normals[3 * i + 1], scan.normals[3 * i + 2]);
    EXPECT_NEAR(len, 1.0, 1e-4) << "normal of vertex " << i;
  }
  const geometry::TriangleMesh textured = geometry::read_obj(dir / "a/ground_truth/canonical.obj");
  EXPECT_EQ(textured.triangle_count(), canonical.triangle_count());
  EXPECT_EQ(textured.uvs.size(), 2 * textured.vertex_count());
  EXPECT_TRUE(std::filesystem::exists(textured.texture_path)) << textured.texture_path;
  const Subject subject = read_subject(dir / "a");
  EXPECT_EQ(subject.frames.size(), 4u);
  EXPECT_EQ(subject.body.type, "builtin");
  // The shape coefficients the body has (the built-in body: 2), not SMPL-X's 10.
  EXPECT_EQ(subject.betas.size(), geometry::load_body("builtin").body.shape.count());

  // Asking again without --overwrite is refused and leaves the subject alone.
  r.out = dir / "a";
  EXPECT_THROW(synthesize(r, nullptr, log), std::invalid_argument);
  EXPECT_TRUE(folder_bytes(dir / "a") == a);

  // The check stage: the subject is clean; with a scan gone it names the file and fails, and a
  // scan that is only degenerate is a warning, an error under strict.
  CheckRequest check;
  check.folder = dir / "b";
  CheckReport clean = check_dataset(check);
  EXPECT_EQ(clean.errors, 0u);
  EXPECT_EQ(clean.exit_status(), 0);
  std::filesystem::remove(dir / "b/scans/f0002.ply");
  const CheckReport missing = check_dataset(check);
  EXPECT_GE(missing.errors, 1u);
  EXPECT_EQ(missing.exit_status(), 1);
  bool named = false;
  for (const auto& p : missing.problems) named |= p.text().find("f0002.ply") != std::string::npos;
  EXPECT_TRUE(named) << "no problem names the missing scan";
  {
    std::ofstream garbage(dir / "b/scans/f0002.ply", std::ios::binary);
    garbage << "ply\nformat nonsense\n";
  }
  EXPECT_GE(check_dataset(check).errors, 1u);
  check.read_scans = false;  // the manifest and poses alone: the scan exists, it is not parsed
  EXPECT_EQ(check_dataset(check).errors, 0u);
  geometry::TriangleMesh degenerate = geometry::read_ply(dir / "b/scans/f0001.ply");
  degenerate.triangles.insert(degenerate.triangles.end(), {0, 0, 1});
  geometry::write_ply(dir / "b/scans/f0002.ply", degenerate);
  check.read_scans = true;
  const CheckReport warned = check_dataset(check);
  EXPECT_EQ(warned.errors, 0u);
  EXPECT_GE(warned.warnings, 1u);
  EXPECT_EQ(warned.exit_status(), 0);
  check.strict = true;
  EXPECT_EQ(check_dataset(check).exit_status(), 1);
}
