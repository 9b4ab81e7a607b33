// `ctrlavatar edit-texture AVATAR --render-view front --out front.png`: the canonical avatar with
// its current colours from a standard view (the picture to paint on).
// `ctrlavatar edit-texture AVATAR --view front --image edited.png [--view ... --image ...] [--steps N]`:
// fine-tune the colour field from the painted views (host/stages/edit_texture.hpp).
#include <iostream>

#include "host/base/errors.hpp"
#include "host/cli/commands.hpp"
#include "host/stages/edit_texture.hpp"

namespace ctrlavatar::cli {

Run add_edit_texture(CLI::App& cmd) {
  struct Options {
    render::EditTextureRequest request;
    std::vector<std::string> views;
    std::vector<std::string> images;
    std::string render_view;
    std::string out;
    int resolution = 0;
  };
  auto options = std::make_shared<Options>();
  auto& o = *options;
  cmd.add_option("AVATAR", o.request.avatar, "the avatar folder, with a trained texture (train-texture)")
      ->required();
  cmd.add_option("--view", o.views,
                 "a standard view an edited image shows: front|back|left|right (repeat, one per --image)")
      ->check(CLI::IsMember(render::edit_view_names()));
  cmd.add_option("--image", o.images,
                 "the edited render of that view (a PNG --render-view wrote, painted on)");
  cmd.add_option("--steps", o.request.steps, "fine-tuning steps (default 100)");
  cmd.add_flag("!--no-hold", o.request.hold_other_views,
               "do not hold the views not edited to their current renders");
  cmd.add_option("--render-view", o.render_view, "write the current colours from this view to --out and stop")
      ->check(CLI::IsMember(render::edit_view_names()));
  cmd.add_option("--out", o.out, "where --render-view writes its PNG");
  cmd.add_option("--resolution", o.resolution,
                 "--render-view's size in pixels (default: the texture preset's)");
  return [options](const GlobalOptions& g) {
    auto& opt = *options;
    if (!opt.render_view.empty()) {
      if (opt.out.empty()) throw ArgumentError("edit-texture: --render-view needs --out FILE.png");
      auto ctx = g.context();
      render::render_texture_view(*ctx, opt.request.avatar, opt.render_view, opt.out, opt.resolution);
      std::cout << "wrote " << opt.out << '\n';
      return 0;
    }
    if (opt.views.empty())
      throw ArgumentError("edit-texture: give --view V --image FILE (or --render-view V --out FILE)");
    if (opt.views.size() != opt.images.size())
      throw ArgumentError("edit-texture: " + std::to_string(opt.views.size()) + " --view but " +
                          std::to_string(opt.images.size()) + " --image: give one image per view");
    for (size_t i = 0; i < opt.views.size(); ++i) opt.request.edits.emplace_back(opt.views[i], opt.images[i]);
    auto ctx = g.context();
    const auto report = render::edit_texture(*ctx, opt.request, std::cout);
    std::cout << report.summary << "\nwrote " << report.checkpoint.string() << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
