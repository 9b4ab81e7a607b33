#include "host/stages/edit_texture.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/io/image_io.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "host/base/atomic_file.hpp"
#include "host/stages/train_texture.hpp"
#include "render/color_field.hpp"
#include "render/ground_truth.hpp"
#include "render/texture_step.hpp"

namespace ctrlavatar::render {
namespace fs = std::filesystem;
using geometry::LoadError;
using nlohmann::json;

namespace {

// The canonical mesh M_o the manifest names (train-geometry writes it).
geometry::TriangleMesh read_canonical(const fs::path& avatar) {
  const geometry::AvatarManifest m = geometry::read_avatar_manifest(avatar);
  const fs::path file = avatar / m.canonical_mesh;
  if (m.canonical_mesh.empty() || !fs::exists(file))
    throw LoadError((avatar / geometry::kAvatarManifest).string(), "canonical_mesh",
                    "no canonical mesh (train-geometry writes it)");
  return geometry::read_ply(file);
}

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw LoadError(file.string(), "file", "cannot be read");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The field of the avatar's texture run with its current checkpoint loaded (into `adam`'s store).
struct LoadedField {
  TextureRun run;
  std::unique_ptr<ColourField> field;
};
LoadedField load_field(ocl::Context& ctx, const fs::path& avatar) {
  LoadedField f;
  f.run = load_texture_run(avatar);
  f.field = std::make_unique<ColourField>(ctx, nn::MlpConfig::from_json(f.run.preset.network));
  return f;
}

RasterImages render_with(ocl::Context& ctx, const geometry::TriangleMesh& canonical,
                         const std::vector<float>& colours, const std::vector<Camera>& cameras) {
  RasterMesh m;
  m.positions = canonical.positions;
  m.triangles = canonical.triangles;
  m.channels = 3;
  m.attributes = colours;
  Rasterizer raster(ctx);
  raster.set_mesh(m);
  return raster.render(cameras, {1.0f, 1.0f, 1.0f});
}

}  // namespace

std::vector<std::string> edit_view_names() { return {"front", "back", "left", "right"}; }

Camera canonical_view(const fs::path& avatar, const std::string& name, int resolution) {
  if (resolution < 8 || resolution > 4096)
    throw std::invalid_argument("edit-texture: resolution must be in [8, 4096]");
  const geometry::TriangleMesh canonical = read_canonical(avatar);
  float lo[3], hi[3];
  geometry::bounds(canonical, lo, hi);
  for (const Camera& c : texture_views(lo, hi, resolution, 0.0))
    if (c.name == name) return c;
  throw std::invalid_argument("edit-texture: no view '" + name + "' (front, back, left, right)");
}

std::vector<float> current_texture_colours(ocl::Context& ctx, const fs::path& avatar) {
  const geometry::TriangleMesh canonical = read_canonical(avatar);
  LoadedField f = load_field(ctx, avatar);
  nn::Adam adam(ctx, f.field->store(), nn::AdamOptions{});
  f.field->load(ctx, f.run.checkpoint, adam);
  return f.field->forward(ctx, canonical.positions, canonical_normals(canonical));
}

RasterImages render_canonical(ocl::Context& ctx, const fs::path& avatar, const std::vector<Camera>& cameras) {
  return render_with(ctx, read_canonical(avatar), current_texture_colours(ctx, avatar), cameras);
}

void render_texture_view(ocl::Context& ctx, const fs::path& avatar, const std::string& view,
                         const fs::path& out, int resolution) {
  if (resolution == 0) resolution = load_texture_run(avatar).preset.resolution;
  const RasterImages img = render_canonical(ctx, avatar, {canonical_view(avatar, view, resolution)});
  geometry::RgbImage png;
  png.width = img.width;
  png.height = img.height;
  png.rgb.resize(size_t(img.width) * size_t(img.height) * 3);
  for (size_t i = 0; i < png.rgb.size(); ++i)
    png.rgb[i] = std::uint8_t(std::lround(std::clamp(img.image[i], 0.0f, 1.0f) * 255.0f));
  // OpenImageIO picks the format by the extension: the temporary name keeps ".png".
  const fs::path tmp = unique_temporary_path(out).string() + ".png";
  if (!out.parent_path().empty()) fs::create_directories(out.parent_path());
  geometry::write_png(png, tmp);
  fs::rename(tmp, out);
}

EditTextureReport edit_texture(ocl::Context& ctx, const EditTextureRequest& request, std::ostream& progress) {
  const auto start = std::chrono::steady_clock::now();
  if (request.edits.empty())
    throw std::invalid_argument("edit-texture: no --view/--image pair to learn from");
  if (request.steps == 0 || request.steps > 100000)
    throw std::invalid_argument("edit-texture: --steps must be in [1, 100000]");
  const geometry::TriangleMesh canonical = read_canonical(request.avatar);
  const std::vector<float> normals = canonical_normals(canonical);

  // The edited views: each image at its own size, all the same size (one frame of N views).
  TextureFrame frame;
  frame.name = "edit";
  int size = 0;
  for (const auto& [view, file] : request.edits) {
    const geometry::RgbImage img = geometry::read_rgb_image(file);
    if (img.width != img.height)
      throw LoadError(file.string(), "size",
                      std::to_string(img.width) + "×" + std::to_string(img.height) +
                          " is not square (edit the picture --render-view writes)");
    if (size == 0) size = img.width;
    if (img.width != size)
      throw LoadError(
          file.string(), "size",
          "is " + std::to_string(img.width) + "², the first image is " + std::to_string(size) + "²");
    frame.cameras.push_back(canonical_view(request.avatar, view, size));
    for (uint8_t v : img.rgb) frame.images.push_back(float(v) / 255.0f);
  }
  frame.positions = canonical.positions;

  LoadedField f = load_field(ctx, request.avatar);
  TextureStepOptions options;
  options.lr = f.run.preset.lr;  // no VGG: the painted views are compared pixel by pixel
  TextureStep stepper(ctx, *f.field, canonical.positions, normals, canonical.triangles, options);
  const std::uint64_t at = f.field->load(ctx, f.run.checkpoint, stepper.adam());

  // The standard views nobody painted hold the surface they see: their targets are the field's own
  // renders before the edit (without them the back and sides drift, measured in the test).
  size_t held = 0, painted = 0;
  if (request.hold_other_views) {
    std::vector<Camera> others;
    for (const std::string& v : edit_view_names()) {
      bool edited = false;
      for (const auto& e : request.edits) edited = edited || e.first == v;
      if (!edited) others.push_back(canonical_view(request.avatar, v, size));
    }
    if (!others.empty()) {
      const std::vector<float> colours = f.field->forward(ctx, canonical.positions, normals);
      // The painted triangles: those under pixels the user changed (by more than 8/255 in a
      // channel) in an edited view, each with the mean painted colour of its changed pixels.
      // Where a held view sees one, its target is that colour, not the old one (else the held
      // views fight the edit at its edges, seen edge-on from the sides).
      const size_t E = request.edits.size(), px = size_t(size) * size_t(size);
      const std::vector<Camera> edited(frame.cameras.begin(), frame.cameras.begin() + long(E));
      const RasterImages was = render_with(ctx, canonical, colours, edited);
      std::map<int32_t, std::array<double, 4>> paint;  // triangle → (Σr, Σg, Σb, n)
      for (size_t p = 0; p < E * px; ++p) {
        const int32_t id = was.ids[p];
        if (id < 0) continue;
        double change = 0;
        for (size_t c = 0; c < 3; ++c)
          change =
              std::max(change, std::fabs(double(frame.images[3 * p + c]) - double(was.image[3 * p + c])));
        if (change <= 8.0 / 255.0) continue;
        auto& a = paint[id];
        for (size_t c = 0; c < 3; ++c) a[c] += frame.images[3 * p + c];
        a[3] += 1;
      }
      RasterImages keep = render_with(ctx, canonical, colours, others);
      for (size_t p = 0; p < keep.ids.size(); ++p) {
        const auto it = paint.find(keep.ids[p]);
        if (it == paint.end()) continue;
        for (size_t c = 0; c < 3; ++c) keep.image[3 * p + c] = float(it->second[c] / it->second[3]);
      }
      painted = paint.size();
      frame.images.insert(frame.images.end(), keep.image.begin(), keep.image.end());
      frame.cameras.insert(frame.cameras.end(), others.begin(), others.end());
      held = others.size();
    }
  }

  EditTextureReport report;
  for (size_t s = 0; s < request.steps; ++s) {
    const TextureTerms t = stepper.step(ctx, frame);
    if (s == 0) report.first_loss = t.total;
    report.last_loss = t.total;
    if ((s + 1) % 25 == 0 || s + 1 == request.steps)
      progress << "edit step " << (s + 1) << "/" << request.steps << "  loss " << t.total << " (L1 " << t.l1
               << " SSIM " << t.ssim << ")" << std::endl;
  }
  report.steps = request.steps;

  // Keep the state before the edit, then write the new one (checkpoint, colours, manifest last).
  const fs::path texture = request.avatar / "texture";
  report.before = texture / "before-edit";
  fs::create_directories(report.before);
  write_file_atomically(report.before / "texture.json", read_bytes(f.run.manifest_file));
  const fs::path colours_file = request.avatar / "canonical_colors.ply";
  if (fs::exists(colours_file))
    write_file_atomically(report.before / "canonical_colors.ply", read_bytes(colours_file));

  json manifest = f.run.manifest;
  const size_t number = manifest.contains("edit") ? manifest["edit"].value("number", size_t(0)) + 1 : 1;
  char name[64];
  std::snprintf(name, sizeof name, "edit/field-%03zu.ckpt", number);
  report.checkpoint = texture / name;
  fs::create_directories(report.checkpoint.parent_path());
  f.field->save(ctx, report.checkpoint, stepper.adam());
  write_canonical_colours(colours_file, canonical, normals,
                          f.field->forward(ctx, canonical.positions, normals));
  json views = json::array();
  for (const auto& [view, file] : request.edits)
    views.push_back({{"view", view}, {"image", fs::absolute(file).lexically_normal().string()}});
  manifest["edit"] = {{"number", number},
                      {"checkpoint", name},
                      {"steps", request.steps},
                      {"from_adam_step", at},
                      {"views", views},
                      {"held_views", held},
                      {"painted_triangles", painted},
                      {"resolution", size},
                      {"first_loss", report.first_loss},
                      {"last_loss", report.last_loss},
                      {"before", "before-edit"}};
  write_file_atomically(f.run.manifest_file, manifest.dump(2) + "\n");

  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::ostringstream s;
  s << "edit-texture: " << request.steps << " steps on " << request.edits.size() << " view(s) at " << size
    << "², loss " << report.first_loss << " → " << report.last_loss << ", " << report.seconds
    << " s; the old state is in " << report.before.string();
  report.summary = s.str();
  return report;
}

}  // namespace ctrlavatar::render
