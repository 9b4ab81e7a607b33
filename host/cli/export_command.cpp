// `ctrlavatar export BODY|AVATAR [--motion FILE] [--max-vertices N] [--atlas|--no-atlas] [--atlas-size N]
// [--atlas-from canonical|field|vertices] [--atlas-lattice N] --out body.glb`: an engine-ready skinned
// glTF 2.0 binary of a body (builtin or an SMPL-X .npz) or a trained avatar folder playing a motion
// (host/stages/export.hpp). Prints the top-4 truncation cost and the played-back distance per K.
#include <iostream>

#include "host/cli/commands.hpp"
#include "host/stages/export.hpp"

namespace ctrlavatar::cli {

namespace {

struct ExportOptions {
  geometry::ExportRequest request;
  double mean_mm = 1.0, max_mm = 5.0;
  bool atlas = false, no_atlas = false;
  std::string atlas_from;
};

}  // namespace

Run add_export(CLI::App& cmd) {
  auto o = std::make_shared<ExportOptions>();
  auto& r = o->request;
  cmd.add_option("BODY", r.body,
                 "what to export: builtin (the built-in body), an SMPL-X .npz body, or an avatar folder "
                 "(with avatar.json)")
      ->required();
  cmd.add_option("--motion", r.motion,
                 "SMPL-X motion (.npy, .npz, .json), a single pose file, or a .bvh retargeted to SMPL-X "
                 "(default: the rest pose)");
  add_up_axis_option(cmd, "--motion-up", r.motion_up,
                     "the capture frame of a motion that does not say (.npy): Y or Z");
  add_own_poses_flag(cmd, r.own_poses, "a glTF-rig avatar");
  cmd.add_option("--max-vertices", r.max_vertices,
                 "decimate to at most this many vertices for real-time use (default: keep all)");
  cmd.add_option("--fps", r.fps, "frames per second when the motion does not say (default 30)")
      ->check(CLI::PositiveNumber);
  cmd.add_option("--max-morphs", r.morph.max_targets,
                 "at most this many corrective morph targets (default 8, the most players blend)")
      ->check(CLI::Range(0, 8));
  cmd.add_option("--tolerance-mean-mm", o->mean_mm,
                 "mean played-back distance to our posing that picks K (default 1 mm)")
      ->check(CLI::PositiveNumber);
  cmd.add_option("--tolerance-max-mm", o->max_mm, "largest played-back distance that picks K (default 5 mm)")
      ->check(CLI::PositiveNumber);
  cmd.add_option("--out", r.out, "the glTF binary to write (.glb)")->required();
  auto* on =
      cmd.add_flag("--atlas", o->atlas,
                   "bake a base-colour texture atlas (default: on for an avatar with canonical_colors.ply)");
  cmd.add_flag("--no-atlas", o->no_atlas, "vertex colours only, no texture")->excludes(on);
  cmd.add_option(
         "--atlas-size", r.atlas_size,
         "the atlas's width = height in texels (default: the smallest power of two with 32-texel cells)")
      ->check(CLI::Range(64, 16384));
  cmd.add_option(
         "--atlas-from", o->atlas_from,
         "what an avatar's atlas samples on the canonical mesh: canonical (its colours, as our renders "
         "show them; the default), field (the colour field itself, between the vertices too) or "
         "vertices (the export's own vertex colours)")
      ->check(CLI::IsMember({"canonical", "field", "vertices"}));
  cmd.add_option("--atlas-lattice", r.atlas_lattice,
                 "the atlas's samples per face edge (default: as dense as the canonical mesh's vertices, at "
                 "most 8)")
      ->check(CLI::Range(1, 64));
  return [o](const GlobalOptions& g) {
    if (o->atlas_from == "canonical") o->request.atlas_source = geometry::AtlasSource::kCanonical;
    if (o->atlas_from == "field") o->request.atlas_source = geometry::AtlasSource::kField;
    if (o->atlas_from == "vertices") o->request.atlas_source = geometry::AtlasSource::kVertices;
    if (o->atlas) o->request.atlas = true;
    if (o->no_atlas) o->request.atlas = false;
    o->request.morph.mean_tolerance = o->mean_mm * 1e-3;
    o->request.morph.max_tolerance = o->max_mm * 1e-3;
    // An avatar is posed on the device; a body on the host.
    const auto report = geometry::is_avatar_folder(o->request.body)
                            ? geometry::export_avatar_glb(*g.context(), o->request)
                            : geometry::export_body_glb(o->request);
    std::cout << report.summary << "\nwrote " << o->request.out.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
