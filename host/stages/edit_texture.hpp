#pragma once
// `ctrlavatar edit-texture AVATAR`: the paper's texture-editing application. The user paints on a
// render of the avatar and the colour field is fine-tuned from the painted views, so the edit lives
// on the 3D surface and follows every pose.
//
//   the picture   the canonical mesh M_o (x_o, no posing) coloured by the current field, from one of
//                 the four standard views (render/ground_truth.hpp texture_views, fitted to M_o's
//                 box, half_window 0) at N×N pixels, white background: `--render-view V --out F.png`
//   the edit      for every (view, image) pair the same camera at the image's size (square), and
//                 the texture stage's loss (render/texture_step.hpp: 100·L1 + 50·(1 − SSIM) over the
//                 view, the painted PNG the target) for `steps` Adam steps from the avatar's field
//                 (its Adam state too). Unpainted pixels carry the old colours, so L1 holds them;
//                 the standard views NOT edited join the frame with the field's pre-edit renders as
//                 their targets, so the surface they see holds too (hold_other_views), except on
//                 the painted triangles (under pixels changed by > 8/255 in an edited view): there
//                 the target is the triangle's mean painted colour.
//   the result    the field re-evaluated on M_o → AVATAR/canonical_colors.ply; the field →
//                 texture/edit/field-NNN.ckpt and texture.json's "edit" names it. Before that the
//                 old texture.json and canonical_colors.ply are copied to texture/before-edit/ (copy
//                 them back to undo: the checkpoints they name are never deleted). All atomic.
#include <filesystem>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "host/ocl/context.hpp"
#include "render/camera.hpp"
#include "render/rasterizer.hpp"

namespace ctrlavatar::render {

// The standard views' names (front, back, left, right).
std::vector<std::string> edit_view_names();
// The camera of view `name` at resolution² on the avatar's canonical mesh (std::invalid_argument
// for an unknown name).
Camera canonical_view(const std::filesystem::path& avatar, const std::string& name, int resolution);

// The field's current per-vertex colours on the canonical mesh (V×3 in (0, 1)).
std::vector<float> current_texture_colours(ocl::Context& ctx, const std::filesystem::path& avatar);

// The canonical mesh with the current colours in `cameras` (one RasterImages, white background).
RasterImages render_canonical(ocl::Context& ctx, const std::filesystem::path& avatar,
                              const std::vector<Camera>& cameras);

struct EditTextureRequest {
  std::filesystem::path avatar;
  std::vector<std::pair<std::string, std::filesystem::path>> edits;  // (view, edited PNG)
  size_t steps = 100;
  bool hold_other_views = true;  // the standard views not edited keep their pre-edit renders as targets
};

struct EditTextureReport {
  size_t steps = 0;
  double first_loss = 0, last_loss = 0, seconds = 0;
  std::filesystem::path checkpoint, before;
  std::string summary;
};

EditTextureReport edit_texture(ocl::Context& ctx, const EditTextureRequest& request, std::ostream& progress);

// `--render-view V --out F.png` (resolution 0: the texture preset's): writes the picture to paint on.
void render_texture_view(ocl::Context& ctx, const std::filesystem::path& avatar, const std::string& view,
                         const std::filesystem::path& out, int resolution = 0);

}  // namespace ctrlavatar::render
