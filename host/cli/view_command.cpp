// `ctrlavatar view BODY [--pose FILE --frame N] --png OUT.png`: a front and side picture of a body
// model in a pose, for checking a load or a retarget by eye (host/stages/view.hpp).
#include <iostream>

#include "host/stages/view.hpp"
#include "host/cli/commands.hpp"

namespace ctrlavatar::cli {

void add_view_command(CLI::App& app, const GlobalOptions&, Action& action) {
  auto* cmd = app.add_subcommand("view", "draw a body model (SMPL-X .npz, skinned .glb/.gltf, or builtin) in a pose as a PNG");
  static geometry::BodyViewRequest request;
  static std::string png, size = "800x600", up;
  cmd->add_option("BODY", request.body, "the body model: SMPL-X .npz, a skinned .glb/.gltf, or builtin (the built-in body)")->required();
  cmd->add_option("--pose", request.pose, "SMPL-X motion (.npy, .npz, .json) or a .bvh retargeted to SMPL-X");
  cmd->add_option("--frame", request.frame, "which frame of the pose file (default 0)");
  cmd->add_option("--up", up, "the capture frame of a pose file that does not say (.npy): Y or Z")
      ->check(CLI::IsMember({"Y", "Z", "y", "z"}));
  cmd->add_option("--time", request.animation_time, "glTF bodies: seconds into their first animation");
  cmd->add_option("--skin", request.skin, "glTF: which skin, by name (default: the first)");
  cmd->add_option("--map", request.joint_map, "glTF + pose file: the SMPL-X to rig joint map (joints.json)");
  cmd->add_option("--png", png, "where to write the picture")->required();
  cmd->add_option("--size", size, "width x height of the picture (default 800x600)");
  cmd->callback([&action] {
    action = [] {
      if (!up.empty()) request.pose_up = (up == "Z" || up == "z") ? geometry::UpAxis::Z : geometry::UpAxis::Y;
      int w = 0, h = 0;
      if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16 || w > 8192 || h > 8192) {
        std::cerr << "ctrlavatar view: --size must be WIDTHxHEIGHT between 16 and 8192, not '" << size << "'\n";
        return 2;
      }
      request.image.width = w;
      request.image.height = h;
      const auto view = geometry::render_body_view(request);
      geometry::write_png(view.image, png);
      std::cout << view.summary << "\nwrote " << png << '\n';
      return 0;
    };
  });
}

}  // namespace ctrlavatar::cli
