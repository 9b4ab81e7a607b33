// Prints hashes of five texture steps (parameters and the last render), so test_render_texture_step
// can compare runs under POCL_MAX_PTHREAD_COUNT=1 and =2 (PoCL reads it at start-up: one process each).
#include <cstdio>

#include "tests/render/raster_scenes.hpp"
#include "tests/render/texture_scene.hpp"

int main() {
  using namespace ctrlavatar;
  auto& ctx = test::context();
  test::Scene s = test::make_scene();
  render::ColourField f(ctx, test::small_config());
  f.initialize(ctx, 4);
  render::TextureStep step(ctx, f, s.x, s.n, s.tris);
  for (int i = 0; i < 5; ++i) step.step(ctx, s.frame);
  std::printf("params=%016llx image=%016llx\n",
              static_cast<unsigned long long>(test::fnv(f.store().download_params(ctx.queue()))),
              static_cast<unsigned long long>(test::fnv(step.last_images(ctx))));
  std::printf("compute_units=%u\n", ctx.device().compute_units);
  return 0;
}
