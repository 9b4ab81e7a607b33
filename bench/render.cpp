// The rasterizer (render/rasterizer.hpp): forward (render) and backward (to vertex colours and
// texels) of a 100k-triangle torus with a 512² texture in the reference's 4 orthographic views at
// 512² and 1024², beside a plain C++ host rasterizer of the same output on the same cores (one
// thread per view, as many threads as cores) and the bandwidth of writing the outputs.
// Times are wall times of the whole call (uploads of the cameras, downloads of every output),
// device kernel time is its own row. Mtri/s and Mpix/s are printed under the table.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <thread>

#include "bench/harness.hpp"
#include "geometry/mesh/analytic_meshes.hpp"
#include "render/rasterizer.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::render;

namespace {

// dL/dA and dL/dtexels by plain loops over the pixels of the given views (what the device's
// backward computes, in another order).
void host_backward(const RasterImages& img, const RasterMesh& m, const RasterTexture& tex,
                   const std::vector<float>& g, int view_begin, int view_end, std::vector<float>& ga,
                   std::vector<float>& gt) {
  const int C = m.channels, CT = tex.channels, CO = C + CT;
  ga.assign(m.attributes.size(), 0.0f);
  gt.assign(tex.texels.size(), 0.0f);
  const size_t per_view = static_cast<size_t>(img.width) * img.height;
  for (size_t p = per_view * view_begin; p < per_view * view_end; ++p) {
    const int t = img.ids[p];
    if (t < 0) continue;
    const float b1 = img.barys[2 * p], b2 = img.barys[2 * p + 1], b[3] = {1.0f - b1 - b2, b1, b2};
    const uint32_t* v = &m.triangles[3 * static_cast<size_t>(t)];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < C; ++k) ga[v[i] * C + k] += b[i] * g[p * CO + k];
    const float u = b[0] * m.uvs[2 * v[0]] + b[1] * m.uvs[2 * v[1]] + b[2] * m.uvs[2 * v[2]];
    const float w = b[0] * m.uvs[2 * v[0] + 1] + b[1] * m.uvs[2 * v[1] + 1] + b[2] * m.uvs[2 * v[2] + 1];
    const float s = u * tex.width - 0.5f, tt = (1.0f - w) * tex.height - 0.5f;
    const float fs = std::floor(s), ft = std::floor(tt), as = s - fs, at = tt - ft;
    const int x0 = std::clamp(static_cast<int>(fs), 0, tex.width - 1),
              x1 = std::clamp(static_cast<int>(fs) + 1, 0, tex.width - 1);
    const int y0 = std::clamp(static_cast<int>(ft), 0, tex.height - 1),
              y1 = std::clamp(static_cast<int>(ft) + 1, 0, tex.height - 1);
    const int idx[4] = {y0 * tex.width + x0, y0 * tex.width + x1, y1 * tex.width + x0, y1 * tex.width + x1};
    const float wt[4] = {(1 - as) * (1 - at), as * (1 - at), (1 - as) * at, as * at};
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < CT; ++k) gt[static_cast<size_t>(idx[j]) * CT + k] += wt[j] * g[p * CO + C + k];
  }
}

template <class F>
void on_threads(int n, F&& f) {
  const int threads = std::max(1, std::min<int>(n, static_cast<int>(std::thread::hardware_concurrency())));
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      for (int i = t; i < n; i += threads) f(i);
    });
  for (auto& th : pool) th.join();
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt =
      bench::parse_options(argc, argv, "bench_render: the rasterizer forward and backward, device and host");
  try {
    auto ctx = ocl::Context::create(opt.device);
    bench::Report report("bench_render", ctx->device());
    const auto torus = opt.quick ? geometry::torus(0.6, 0.25, 48, 24) : geometry::torus(0.6, 0.25, 400, 128);
    RasterMesh mesh;
    mesh.positions = torus.positions;
    mesh.triangles = torus.triangles;
    mesh.channels = 3;
    const size_t V = mesh.vertex_count(), T = mesh.triangle_count();
    for (size_t i = 0; i < V; ++i) {
      const float* p = &mesh.positions[3 * i];
      mesh.attributes.insert(mesh.attributes.end(),
                             {0.5f + 0.5f * p[0], 0.5f + 0.5f * p[1], 0.5f + 0.5f * p[2]});
      mesh.uvs.insert(mesh.uvs.end(), {0.5f + 0.4f * p[0], 0.5f + 0.4f * p[1]});
    }
    RasterTexture tex;
    tex.width = tex.height = opt.quick ? 64 : 512;
    tex.channels = 3;
    tex.texels.resize(static_cast<size_t>(tex.width) * tex.height * 3);
    for (size_t i = 0; i < tex.texels.size(); ++i)
      tex.texels[i] = static_cast<float>((i * 2654435761u) % 997) / 997.0f;
    const std::vector<float> bg(6, 1.0f);
    Rasterizer r(*ctx);
    r.set_mesh(mesh);
    r.set_texture(tex);
    std::vector<std::string> rates;
    for (int res : opt.quick ? std::vector<int>{96} : std::vector<int>{512, 1024}) {
      const auto cams = reference_views(Eigen::Vector3d::Zero(), res, 0.9);
      const int views = static_cast<int>(cams.size());
      const double pixels = double(res) * res * views, tris = double(T) * views;
      const std::string size =
          std::to_string(T) + " tri, " + std::to_string(views) + " x " + std::to_string(res) + "²";
      const double out_bytes = pixels * (6 + 4) * 4.0;  // image (6 channels), id, (b1, b2), depth
      RasterImages dev;
      std::vector<double> kernel_ms;
      const double fwd_ms = bench::median_host_ms(
          [&] {
            dev = r.render(cams, bg);
            kernel_ms.push_back(r.last_forward_ms());
          },
          opt.warmup, opt.repeats);
      std::sort(kernel_ms.begin(), kernel_ms.end());
      std::vector<RasterImages> host(views);
      const double host_ms = bench::median_host_ms(
          [&] { on_threads(views, [&](int v) { host[v] = rasterize_host(mesh, tex, {cams[v]}, bg); }); }, 1,
          std::min(opt.repeats, 3));
      bool same = true;
      const size_t per_view = static_cast<size_t>(res) * res;
      for (int v = 0; v < views; ++v)
        for (size_t p = 0; p < per_view; ++p) {
          same = same && host[v].ids[p] == dev.ids[v * per_view + p];
          for (int k = 0; k < 6; ++k)
            same =
                same && std::abs(host[v].image[6 * p + k] - dev.image[(v * per_view + p) * 6 + k]) <= 1e-5f;
        }
      bench::Row row{"raster forward", size, "device", 0, out_bytes, fwd_ms, "raster forward host", 0, same};
      bench::Row krow{"raster forward kernels", size, "device", 0, out_bytes, kernel_ms[kernel_ms.size() / 2],
                      "raster forward host",    0,    same};
      bench::Row hrow{"raster forward host", size, "host", 0, out_bytes, host_ms, "", 0, true};
      row.reference_rate = krow.reference_rate = hrow.gbps();
      report.add(row), report.add(krow), report.add(hrow);

      std::vector<float> g(dev.image.size());
      for (size_t i = 0; i < g.size(); ++i) g[i] = static_cast<float>((i * 40503u) % 1000) * 1e-3f - 0.5f;
      RasterGradients grad;
      std::vector<double> bk_ms;
      const double bwd_ms = bench::median_host_ms(
          [&] {
            grad = r.backward(g);
            bk_ms.push_back(r.last_backward_ms());
          },
          opt.warmup, opt.repeats);
      std::sort(bk_ms.begin(), bk_ms.end());
      std::vector<std::vector<float>> ga(views), gt(views);
      const double hb_ms = bench::median_host_ms(
          [&] {
            on_threads(views, [&](int v) { host_backward(dev, mesh, tex, g, v, v + 1, ga[v], gt[v]); });
            for (int v = 1; v < views; ++v) {
              for (size_t i = 0; i < ga[0].size(); ++i) ga[0][i] += ga[v][i];
              for (size_t i = 0; i < gt[0].size(); ++i) gt[0][i] += gt[v][i];
            }
          },
          1, std::min(opt.repeats, 3));
      double worst = 0;
      for (size_t i = 0; i < ga[0].size(); ++i)
        worst = std::max(
            worst, std::abs(double(ga[0][i]) - grad.attributes[i]) / (1.0 + std::abs(double(ga[0][i]))));
      for (size_t i = 0; i < gt[0].size(); ++i)
        worst = std::max(worst,
                         std::abs(double(gt[0][i]) - grad.texture[i]) / (1.0 + std::abs(double(gt[0][i]))));
      const double in_bytes = pixels * (6 + 3) * 4.0;  // dL/dimage, id, (b1, b2) read
      bench::Row brow{"raster backward",      size, "device",    0, in_bytes, bwd_ms,
                      "raster backward host", 0,    worst < 1e-3};
      bench::Row bkrow{"raster backward kernels", size, "device",    0, in_bytes, bk_ms[bk_ms.size() / 2],
                       "raster backward host",    0,    worst < 1e-3};
      bench::Row hbrow{"raster backward host", size, "host", 0, in_bytes, hb_ms, "", 0, true};
      brow.reference_rate = bkrow.reference_rate = hbrow.gbps();
      report.add(brow), report.add(bkrow), report.add(hbrow);
      char line[256];
      std::snprintf(line, sizeof line, "%4d²: %zu (triangle, tile) entries, %.1f per 8x8 tile", res,
                    r.last_list_entries(),
                    double(r.last_list_entries()) / (views * ((res + 7) / 8) * ((res + 7) / 8)));
      rates.push_back(line);
      for (const auto* x : {&row, &krow, &hrow, &brow, &bkrow, &hbrow}) {
        std::snprintf(line, sizeof line, "%-24s %-7s %4d²: %8.2f Mtri/s %8.1f Mpix/s", x->kernel.c_str(),
                      x->where.c_str(), res, tris / (x->ms * 1e3), pixels / (x->ms * 1e3));
        rates.push_back(line);
      }
      if (!same || !(worst < 1e-3)) {
        std::cerr << "bench_render: device and host disagree at " << res << "² (gradient error " << worst
                  << ")\n";
        report.print(std::cout);
        return 1;
      }
    }
    report.print(std::cout);
    for (const auto& l : rates) std::cout << l << '\n';
    if (!opt.json.empty()) report.write_json(opt.json);
  } catch (const std::exception& e) {
    std::cerr << "bench_render: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
