// `ctrlavatar view BODY [--motion FILE --frame N] --out OUT.png`: a front and side picture of a body
// model in a pose, for checking a load or a retarget by eye (host/stages/view.hpp).
#include <iostream>

#include "host/stages/view.hpp"
#include "host/cli/commands.hpp"

namespace ctrlavatar::cli {

namespace {

struct ViewOptions {
  geometry::BodyViewRequest request;
  std::filesystem::path out;
  bool own_poses = false;
};

}  // namespace

Run add_view(CLI::App& cmd) {
  auto o = std::make_shared<ViewOptions>();
  auto& r = o->request;
  cmd.add_option("BODY", r.body,
                 "the body model: SMPL-X .npz, a skinned .glb/.gltf, or builtin (the built-in body)")
      ->required();
  cmd.add_option("--motion,--pose", r.pose,
                 "SMPL-X motion (.npy, .npz, .json), a single pose file (a subject's poses/fNNNN.json), or a "
                 ".bvh retargeted to SMPL-X");
  cmd.add_option("--frame", r.frame, "which frame of the motion (default 0)");
  add_up_axis_option(cmd, "--motion-up,--up", r.pose_up,
                     "the capture frame of a motion that does not say (.npy, a subject's pose): Y or Z");
  cmd.add_option("--time", r.animation_time, "glTF bodies: seconds into their first animation");
  cmd.add_option("--skin", r.skin, "glTF: which skin, by name (default: the first)");
  cmd.add_option("--map", r.joint_map, "glTF + motion: the SMPL-X to rig joint map (joints.json)");
  add_own_poses_flag(cmd, o->own_poses, "glTF + motion");
  cmd.add_option("--out,--png", o->out, "where to write the picture (.png)")->required();
  add_image_size_option(cmd, "--size", r.image.width, r.image.height,
                        "width x height of the picture (default 800x600)");
  return [o](const GlobalOptions&) {
    o->request.scale_translation = !o->own_poses;
    const auto view = geometry::render_body_view(o->request);
    geometry::write_png(view.image, o->out);
    std::cout << view.summary << "\nwrote " << o->out.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
