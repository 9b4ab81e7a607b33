// Prints hashes of a render and its backward, so test_rasterizer can compare runs under
// POCL_MAX_PTHREAD_COUNT=1 and =2 (PoCL reads the variable at start-up: one process each).
#include <cstdio>

#include "host/ocl/context.hpp"
#include "tests/render/raster_scenes.hpp"

int main() {
  using namespace ctrlavatar;
  auto ctx = ocl::Context::create();
  render::Rasterizer r(*ctx);
  r.set_mesh(test::random_soup(3000, 3, 11, 0.1f));
  r.set_texture(test::random_texture(37, 29, 2, 12));
  const auto img = r.render(test::mixed_cameras(131, 97), {0.5f, 1.0f, 0.25f, 0.75f, 1.0f});
  std::vector<float> g(img.image.size());
  for (size_t i = 0; i < g.size(); ++i) g[i] = static_cast<float>((i * 2654435761u) % 1000) * 1e-3f - 0.5f;
  const auto grad = r.backward(g);
  std::printf("image=%016llx ids=%016llx grads=%016llx\n",
              static_cast<unsigned long long>(test::fnv(img.image)),
              static_cast<unsigned long long>(test::fnv(img.ids, test::fnv(img.barys, test::fnv(img.depth)))),
              static_cast<unsigned long long>(test::fnv(grad.attributes, test::fnv(grad.texture))));
  std::printf("compute_units=%u\n", ctx->device().compute_units);
  return 0;
}
