// bench_nn: the five reference networks (nn/configs/*.json) forward and forward+backward+Adam on
// the device, on the tiled path (nn/gemm.hpp) and the CLBlast-per-layer path, beside an Eigen
// implementation of the same MLP on the host (same encoding, weight norm, Softplus(100), skips,
// Adam; 2 std::threads over the points, Eigen single-threaded inside each), the in-project FMA
// peak measured in the same run (bench_roofline.cl fma_peak, -DVEC=16), and PyTorch when its JSON
// (bench/peers/torch_mlp.py) is found. FLOPs by nn/flops.hpp: 2·in·out per Linear per point,
// forward + backward = 3 × forward, elementwise work not counted.
//
// Every size is processed in batches of kBatch points (forward: one after another; training:
// gradients accumulated over the batches, then one Adam step), the same for every peer.
// --profile: instead of the table, one training step (2^16 points, forward + backward + Adam) per
// network with every nn launch's device time (nn/profile.hpp), summed per kind of work.
// --quick: 2^11 points, few repeats; the device outputs and parameter gradients are checked
// against the Eigen implementation (the check CTest runs).
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/harness.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/flops.hpp"
#include "nn/fused_mlp.hpp"
#include "nn/gemm.hpp"
#include "nn/mlp.hpp"
#include "nn/optimizer.hpp"
#include "nn/profile.hpp"

using namespace ctrlavatar;

namespace {

constexpr size_t kBatch = size_t(1) << 15;
constexpr int kThreads = 2;

using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::vector<float> uniform(size_t n, unsigned seed, float lo, float hi) {
  std::vector<float> v(n);
  unsigned s = seed * 2654435761u + 12345u;
  for (auto& x : v) {
    s = s * 1664525u + 1013904223u;
    x = lo + (hi - lo) * float((s >> 8) & 0xffffff) / float(0x1000000);
  }
  return v;
}

// ---- the Eigen MLP: the same network and parameter layout as nn::Mlp ------------------------
struct EigenLayer {
  size_t in = 0, out = 0, w_off = 0, g_off = 0, b_off = 0;
  bool skip = false;
};

class EigenMlp {
 public:
  EigenMlp(const nn::Mlp& mlp) : cfg_(mlp.config()) {
    const auto shapes = cfg_.layer_shapes();
    for (size_t l = 0; l < shapes.size(); ++l) {
      const auto& lin = *mlp.linears()[l];
      layers_.push_back({shapes[l].first, shapes[l].second, lin.weight_offset(), lin.g_offset(),
                         lin.bias_offset(), cfg_.is_skip(l)});
    }
    d0_ = cfg_.encoded_input();
  }

  // Effective weights from the parameters (weight norm per output row), once per call as the device does.
  void set_params(const std::vector<float>& p) {
    params_ = p;
    W_.clear();
    for (const auto& L : layers_) {
      Mat W = Eigen::Map<const Mat>(p.data() + L.w_off, L.out, L.in);
      if (cfg_.weight_norm)
        for (size_t o = 0; o < L.out; ++o) W.row(o) *= p[L.g_off + o] / W.row(o).norm();
      W_.push_back(std::move(W));
    }
  }

  struct Cache {
    Mat E;
    std::vector<Mat> H, Z;  // input and pre-activation of every layer
    Mat Y;
  };

  void forward(const Mat& X, Cache& c) const {
    const size_t P = X.rows(), d = cfg_.input;
    c.E.resize(P, d0_);
    c.E.leftCols(d) = X;
    for (size_t f = 0; f < cfg_.frequencies; ++f) {
      const float w = float(1u << f);
      c.E.middleCols((1 + 2 * f) * d, d) = (w * X.array()).sin().matrix();
      c.E.middleCols((2 + 2 * f) * d, d) = (w * X.array()).cos().matrix();
    }
    c.H.resize(layers_.size());
    c.Z.resize(layers_.size());
    const float r2 = 1.0f / std::sqrt(2.0f);
    Mat h = c.E;
    for (size_t l = 0; l < layers_.size(); ++l) {
      const auto& L = layers_[l];
      if (L.skip) {
        Mat cat(P, L.in);
        cat.leftCols(L.in - d0_) = r2 * h;
        cat.rightCols(d0_) = r2 * c.E;
        h = std::move(cat);
      }
      c.H[l] = std::move(h);
      Mat z = c.H[l] * W_[l].transpose();
      z.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(params_.data() + L.b_off, L.out);
      c.Z[l] = z;
      if (l + 1 < layers_.size())
        h = act(z);
      else
        h = std::move(z);
    }
    if (cfg_.output_activation == nn::ActivationKind::Sigmoid)
      h = (1.0f / (1.0f + (-h.array()).exp())).matrix();
    c.Y = std::move(h);
  }

  // Adds this batch's parameter gradients (store layout, before weight norm: dW of the
  // effective weights, converted by finish_grads) into dW/db.
  void backward(const Cache& c, const Mat& dY, std::vector<Mat>& dW,
                std::vector<Eigen::RowVectorXf>& db) const {
    Mat d = dY;
    if (cfg_.output_activation == nn::ActivationKind::Sigmoid)
      d = (d.array() * c.Y.array() * (1.0f - c.Y.array())).matrix();
    Mat dE = Mat::Zero(c.E.rows(), d0_);
    const float r2 = 1.0f / std::sqrt(2.0f);
    for (size_t l = layers_.size(); l-- > 0;) {
      const auto& L = layers_[l];
      if (l + 1 < layers_.size()) d = (d.array() * dact(c.Z[l]).array()).matrix();
      dW[l].noalias() += d.transpose() * c.H[l];
      db[l] += d.colwise().sum();
      if (l == 0) break;  // parameter gradients only, as every peer: no gradient of the network input
      Mat dh = d * W_[l];
      if (L.skip) {
        dE += r2 * dh.rightCols(d0_);
        dh = (r2 * dh.leftCols(L.in - d0_)).eval();
      }
      d = std::move(dh);
    }
    (void)dE;  // the skips' share of the encoded input's gradient: not needed for the parameters
  }

  // Store-layout gradients from the effective-weight gradients.
  std::vector<float> finish_grads(const std::vector<Mat>& dW,
                                  const std::vector<Eigen::RowVectorXf>& db) const {
    std::vector<float> g(params_.size(), 0.0f);
    for (size_t l = 0; l < layers_.size(); ++l) {
      const auto& L = layers_[l];
      for (size_t o = 0; o < L.out; ++o) {
        g[L.b_off + o] = db[l][o];
        if (!cfg_.weight_norm) {
          for (size_t i = 0; i < L.in; ++i) g[L.w_off + o * L.in + i] = dW[l](o, i);
          continue;
        }
        Eigen::Map<const Eigen::RowVectorXf> v(params_.data() + L.w_off + o * L.in, L.in);
        const float ss = v.squaredNorm(), n = std::sqrt(ss), s = dW[l].row(o).dot(v);
        const float gg = params_[L.g_off + o];
        g[L.g_off + o] = s / n;
        for (size_t i = 0; i < L.in; ++i) g[L.w_off + o * L.in + i] = gg / n * (dW[l](o, i) - s / ss * v[i]);
      }
    }
    return g;
  }

  std::vector<Mat> zero_dW() const {
    std::vector<Mat> d;
    for (const auto& L : layers_) d.push_back(Mat::Zero(L.out, L.in));
    return d;
  }
  std::vector<Eigen::RowVectorXf> zero_db() const {
    std::vector<Eigen::RowVectorXf> d;
    for (const auto& L : layers_) d.push_back(Eigen::RowVectorXf::Zero(L.out));
    return d;
  }

 private:
  Mat act(const Mat& z) const {
    const float b = cfg_.beta;
    switch (cfg_.activation) {
      case nn::ActivationKind::Softplus:
        return ((b * z.array()).max(0.0f) + (-(b * z.array()).abs()).exp().log1p()).matrix() / b;
      case nn::ActivationKind::ReLU:
        return z.array().max(0.0f).matrix();
      default:
        throw std::runtime_error("bench_nn: the Eigen MLP implements softplus and relu");
    }
  }
  Mat dact(const Mat& z) const {
    const float b = cfg_.beta;
    if (cfg_.activation == nn::ActivationKind::Softplus)
      return (1.0f / (1.0f + (-(b * z.array())).exp())).matrix();
    return (z.array() > 0.0f).cast<float>().matrix();
  }

  nn::MlpConfig cfg_;
  std::vector<EigenLayer> layers_;
  size_t d0_ = 0;
  std::vector<float> params_;
  std::vector<Mat> W_;
};

// Host Adam with the device's formula (kernels/nn_adam.cl), no clipping.
struct HostAdam {
  std::vector<float> m, v;
  int t = 0;
  void step(std::vector<float>& p, const std::vector<float>& g, float lr = 1e-3f) {
    if (m.empty()) m.assign(p.size(), 0.0f), v.assign(p.size(), 0.0f);
    ++t;
    const float b1 = 0.9f, b2 = 0.999f, bc1 = 1 - std::pow(b1, float(t)), bc2 = 1 - std::pow(b2, float(t));
    for (size_t i = 0; i < p.size(); ++i) {
      m[i] = b1 * m[i] + (1 - b1) * g[i];
      v[i] = b2 * v[i] + (1 - b2) * g[i] * g[i];
      p[i] -= lr * (m[i] / bc1) / (std::sqrt(v[i] / bc2) + 1e-8f);
    }
  }
};

// The Eigen peer over P points: batches of kBatch, each split over kThreads threads.
struct EigenRunner {
  EigenMlp& net;
  const std::vector<float>& x;   // P × input
  const std::vector<float>& dy;  // kBatch × output, the same for every batch
  size_t input, output;
  std::vector<EigenMlp::Cache> caches = std::vector<EigenMlp::Cache>(kThreads);

  // Rows [0, n) split evenly over kThreads threads: f(thread, lo, hi) on each, joined.
  template <class F>
  static void on_thread_slices(size_t n, F&& f) {
    std::vector<std::thread> pool;
    for (int t = 0; t < kThreads; ++t)
      pool.emplace_back([&, t] { f(t, n * t / kThreads, n * (t + 1) / kThreads); });
    for (auto& th : pool) th.join();
  }
  Mat slice(const std::vector<float>& v, size_t row0, size_t rows, size_t cols) const {
    return Eigen::Map<const Mat>(v.data() + row0 * cols, rows, cols);
  }
  // Forward over [0, P); returns the outputs of the first batch.
  Mat forward(size_t P) {
    Mat first;
    for (size_t b0 = 0; b0 < P; b0 += kBatch) {
      const size_t n = std::min(kBatch, P - b0);
      on_thread_slices(
          n, [&](int t, size_t lo, size_t hi) { net.forward(slice(x, b0 + lo, hi - lo, input), caches[t]); });
      if (b0 == 0) {
        first.resize(n, output);
        size_t r = 0;
        for (int t = 0; t < kThreads; ++t) {
          first.middleRows(r, caches[t].Y.rows()) = caches[t].Y;
          r += caches[t].Y.rows();
        }
      }
    }
    return first;
  }
  // Forward + backward over [0, P); returns the store-layout gradients.
  std::vector<float> train(size_t P) {
    std::vector<std::vector<Mat>> dW(kThreads);
    std::vector<std::vector<Eigen::RowVectorXf>> db(kThreads);
    for (int t = 0; t < kThreads; ++t) dW[t] = net.zero_dW(), db[t] = net.zero_db();
    for (size_t b0 = 0; b0 < P; b0 += kBatch) {
      const size_t n = std::min(kBatch, P - b0);
      on_thread_slices(n, [&](int t, size_t lo, size_t hi) {
        net.forward(slice(x, b0 + lo, hi - lo, input), caches[t]);
        net.backward(caches[t], slice(dy, lo, hi - lo, output), dW[t], db[t]);
      });
    }
    for (int t = 1; t < kThreads; ++t)
      for (size_t l = 0; l < dW[0].size(); ++l) dW[0][l] += dW[t][l], db[0][l] += db[t][l];
    return net.finish_grads(dW[0], db[0]);
  }
};

// ---- the device runs ----
struct DeviceRunner {
  ocl::Context& ctx;
  nn::Mlp& mlp;
  nn::ParameterStore& store;
  nn::Adam& adam;
  std::vector<nn::Tensor> xs;  // the batches
  nn::Tensor dy;

  void forward() {
    for (auto& x : xs) mlp.forward(ctx, x);
  }
  void train(bool step) {
    store.zero_grad(ctx.queue());
    for (auto& x : xs) {
      mlp.forward(ctx, x);
      mlp.backward(ctx, dy);
    }
    if (step) adam.step(ctx);
  }
};

double max_abs(const std::vector<float>& v) {
  double m = 0;
  for (float x : v) m = std::max(m, double(std::fabs(x)));
  return m;
}

// |a − b| ≤ tol·(max|b| + |b|) everywhere, else throws naming the first element.
void check_close(const std::vector<float>& got, const std::vector<float>& want, double tol,
                 const std::string& what) {
  if (got.size() != want.size()) throw std::runtime_error(what + ": size differs");
  const double scale = max_abs(want);
  for (size_t i = 0; i < got.size(); ++i)
    if (!(std::fabs(got[i] - want[i]) <= tol * (scale + std::fabs(want[i]))))
      throw std::runtime_error(what + ": element " + std::to_string(i) + " is " + std::to_string(got[i]) +
                               ", the Eigen MLP has " + std::to_string(want[i]));
}

std::string pow2(size_t n) {
  int e = 0;
  while ((size_t(1) << e) < n) ++e;
  return (size_t(1) << e) == n ? "2^" + std::to_string(e) : std::to_string(n);
}

// One training step per network with per-kernel device times: where the time goes.
int run_profile(ocl::Context& ctx, const std::vector<std::string>& nets, size_t P) {
  auto& q = ctx.queue();
  struct Cat {
    int launches = 0;
    double ms = 0, flops = 0, bytes = 0;
  };
  std::ostringstream summary;
  summary << std::fixed;
  std::map<std::string, std::map<std::string, double>> share;  // category → net → % of kernel time
  std::vector<std::string> order;
  for (const auto& name : nets) {
    const auto cfg = nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs" /
                                         (name + ".json"));
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg);
    mlp.set_input_gradient(false);  // parameter gradients only, as PyTorch and the Eigen peer
    store.allocate(ctx);
    mlp.initialize(ctx, 42);
    nn::Adam adam(ctx, store);
    const size_t B = std::min(P, kBatch);
    const auto xh = uniform(P * cfg.input, 7, -1.0f, 1.0f);
    const auto dyh = uniform(B * cfg.output, 8, -1e-3f, 1e-3f);
    DeviceRunner dev{ctx, mlp, store, adam, {}, nn::Tensor(ctx, dyh, B, cfg.output, 1, "dy")};
    for (size_t b0 = 0; b0 < P; b0 += B)
      dev.xs.emplace_back(
          ctx, std::vector<float>(xh.begin() + long(b0 * cfg.input), xh.begin() + long((b0 + B) * cfg.input)),
          B, cfg.input, 1, "x batch");
    dev.train(true);  // warm-up: builds, first launches
    q.finish();
    std::vector<double> walls;
    std::vector<std::vector<nn::profile::Record>> runs;
    for (int r = 0; r < 3; ++r) {  // the run of median wall time is reported
      nn::profile::enable(true);
      const auto t0 = std::chrono::steady_clock::now();
      dev.train(true);
      q.finish();
      walls.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      nn::profile::enable(false);
      runs.push_back(nn::profile::take());
    }
    std::vector<size_t> idx = {0, 1, 2};
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return walls[a] < walls[b]; });
    const auto& recs = runs[idx[1]];
    const double wall = walls[idx[1]];
    std::map<std::string, Cat> cats;
    std::vector<std::string> seen;
    double total = 0, gemm_ms = 0, gemm_flops = 0;
    for (const auto& r : recs) {
      if (!cats.count(r.category)) seen.push_back(r.category);
      auto& c = cats[r.category];
      ++c.launches;
      c.ms += r.ms;
      c.flops += r.flops;
      c.bytes += r.bytes;
      total += r.ms;
      if (r.category.rfind("gemm", 0) == 0) gemm_ms += r.ms, gemm_flops += r.flops;
    }
    const double model_flops = nn::mlp_flops(cfg).forward_backward() * double(P);
    std::cout
        << "\n"
        << name << ": one training step of " << pow2(P) << " points (" << P / B << " x " << pow2(B) << "), "
        << recs.size() << " launches, wall " << std::fixed << std::setprecision(1) << wall << " ms, kernels "
        << total << " ms (" << std::setprecision(0) << 100.0 * total / wall << "% of wall); step "
        << model_flops / (wall * 1e6) << " GFLOP/s, GEMMs alone " << gemm_flops / (gemm_ms * 1e6)
        << " GFLOP/s\n"
        << "| kernel | launches | ms | % of kernel time | GFLOP/s | GB/s |\n|---|---|---|---|---|---|\n";
    for (const auto& k : seen) {
      const auto& c = cats[k];
      std::cout << "| " << k << " | " << c.launches << " | " << std::setprecision(2) << c.ms << " | "
                << std::setprecision(1) << 100.0 * c.ms / total << "% | " << std::setprecision(1)
                << c.flops / (c.ms * 1e6) << " | " << c.bytes / (c.ms * 1e6) << " |\n";
      if (!share.count(k)) order.push_back(k);
      share[k][name] = 100.0 * c.ms / wall;
    }
    share["(host: wall − kernels)"][name] = 100.0 * (wall - total) / wall;
    summary << "| " << name << " | " << std::setprecision(1) << wall << " | " << total << " | " << recs.size()
            << " | " << std::setprecision(0) << model_flops / (wall * 1e6) << " | "
            << gemm_flops / (gemm_ms * 1e6) << " |\n";
  }
  order.push_back("(host: wall − kernels)");
  std::cout << "\n| network | wall ms | kernel ms | launches | step GFLOP/s | GEMM GFLOP/s "
               "|\n|---|---|---|---|---|---|\n"
            << summary.str() << "\n| % of the step's wall time |";
  for (const auto& n : nets) std::cout << " " << n << " |";
  std::cout << "\n|---|";
  for (size_t i = 0; i < nets.size(); ++i) std::cout << "---|";
  std::cout << "\n";
  for (const auto& k : order) {
    std::cout << "| " << k << " |";
    for (const auto& n : nets) {
      const auto it = share[k].find(n);
      if (it == share[k].end())
        std::cout << " – |";
      else
        std::cout << " " << std::setprecision(1) << it->second << " |";
    }
    std::cout << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  bool profile_mode = false;
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    if (std::string(argv[i]) == "--profile")
      profile_mode = true;
    else
      args.push_back(argv[i]);
  }
  argc = int(args.size());
  argv = args.data();
  auto opt =
      bench::parse_options(argc, argv,
                           "bench_nn: the reference MLPs forward and forward+backward+Adam on the device "
                           "(tiled and CLBlast paths) beside an Eigen MLP, PyTorch and the FMA peak");
  try {
    auto ctx = ocl::Context::create(opt.device);
    auto& q = ctx->queue();
    const std::vector<std::string> nets = {"skinning", "occupancy", "f_delta", "colour", "f_cond"};
    if (profile_mode) return run_profile(*ctx, nets, opt.quick ? size_t(1) << 11 : size_t(1) << 16);
    bench::Report report("bench_nn", ctx->device());
    // Whole networks at 2^18 points take seconds per call: one warm-up and at most 3 timed calls.
    opt.repeats = std::min(opt.repeats, 3);
    opt.warmup = 1;

    // ---- the FMA peak of this device, measured now (as bench/roofline.cpp does) ----
    // The machine is shared (other builds come and go), so the peak is measured again beside each
    // network's rows ("local peak"); the start-of-run peak is the headline figure.
    const size_t peak_items = 1024 * std::max<size_t>(ctx->device().compute_units, 1) * 2;
    const int peak_iters = opt.quick ? 64 : 4096;
    ocl::Kernel peak_kernel(ctx->program("bench_roofline.cl", "-DVEC=16"), "fma_peak");
    ocl::Buffer<float> peak_out(*ctx, peak_items, "fma_peak out");
    auto measure_peak = [&](const std::string& label) {
      peak_kernel.set_args(peak_out, 0.9999f, 0.0001f, peak_iters);
      bench::Row row;
      row.kernel = label;
      row.size = std::to_string(peak_items) + " work-items x " + std::to_string(peak_iters) + " iters";
      row.flops = 2.0 * 8 * 16 * double(peak_iters) * double(peak_items);
      row.ms = bench::median_device_ms([&] { return peak_kernel.launch1d(q, peak_items, 64); }, opt.warmup,
                                       opt.repeats);
      row.reference = "itself";
      row.reference_rate = row.gflops();
      row.checked = true;
      return report.add(row).gflops();
    };
    const double peak = measure_peak("fma float16 (peak)");

    // PyTorch rows, when bench/peers/torch_mlp.py has written them.
    std::map<std::string, double> torch_ms;
    std::string torch_info;
    {
      const char* env = std::getenv("CTRLAVATAR_NN_TORCH_JSON");
      const std::filesystem::path tj =
          env ? std::filesystem::path(env)
              : std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "bench/results/nn_torch.json";
      if (std::ifstream in(tj); in) {
        const auto j = nlohmann::json::parse(in);
        torch_info =
            j.value("torch", std::string("?")) + ", " + std::to_string(j.value("threads", 0)) + " threads";
        for (const auto& r : j.at("rows"))
          torch_ms[r.at("key").get<std::string>()] = r.at("ms").get<double>();
      }
    }

    const std::vector<size_t> sizes = opt.quick ? std::vector<size_t>{size_t(1) << 11}
                                                : std::vector<size_t>{size_t(1) << 16, size_t(1) << 18};
    struct Summary {
      std::string net, size, phase;
      double flops_per_point, points, tiled_ms, clblast_ms, eigen_ms, torch_ms, local_peak;
    };
    std::vector<Summary> summary;

    for (const auto& name : nets) {
      const auto cfg = nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs" /
                                           (name + ".json"));
      const auto fl = nn::mlp_flops(cfg);
      nn::ParameterStore store;
      nn::Mlp mlp(*ctx, store, cfg);
      mlp.set_input_gradient(false);  // parameter gradients only, as PyTorch and the Eigen peer
      store.allocate(*ctx);
      mlp.initialize(*ctx, 42);
      nn::Adam adam(*ctx, store);
      const auto params0 = store.download_params(q);
      EigenMlp emlp(mlp);
      double local_peak = 0;

      for (size_t P : sizes) {
        const size_t B = std::min(P, kBatch);
        const auto xh = uniform(P * cfg.input, 7, -1.0f, 1.0f);
        const auto dyh = uniform(B * cfg.output, 8, -1e-3f, 1e-3f);
        DeviceRunner dev{*ctx, mlp, store, adam, {}, nn::Tensor(*ctx, dyh, B, cfg.output, 1, "dy")};
        for (size_t b0 = 0; b0 < P; b0 += B)
          dev.xs.emplace_back(
              *ctx,
              std::vector<float>(xh.begin() + long(b0 * cfg.input), xh.begin() + long((b0 + B) * cfg.input)),
              B, cfg.input, 1, "x batch");
        EigenRunner eig{emlp, xh, dyh, cfg.input, cfg.output};
        const std::string size = pow2(P) + " points (" + std::to_string(P / B) + " x " + pow2(B) + ")";

        // Correctness first: device forward and gradients (both paths) against Eigen on the same parameters.
        store.upload_params(q, params0);
        emlp.set_params(params0);
        const Mat ey = eig.forward(B);
        const auto eg = eig.train(B);
        bool checked = true;
        // CLBlast untuned runs at ~10 GFLOP/s here: it is timed (and checked) up to 2^16 points only,
        // one call after the check (which has paid its first-call costs for every shape).
        const bool with_clblast = P <= (size_t(1) << 16);
        for (auto path : {nn::LinearPath::Tiled, nn::LinearPath::Clblast}) {
          if (path == nn::LinearPath::Clblast && !with_clblast) continue;
          nn::set_linear_path(path);
          DeviceRunner one{*ctx, mlp, store, adam, {}, nn::Tensor(*ctx, dyh, B, cfg.output, 1, "dy")};
          one.xs.emplace_back(*ctx, std::vector<float>(xh.begin(), xh.begin() + long(B * cfg.input)), B,
                              cfg.input, 1, "x batch");
          const auto y = mlp.forward(*ctx, one.xs[0]).download(q);
          check_close(y, std::vector<float>(ey.data(), ey.data() + ey.size()), 2e-3,
                      name + " forward (" + nn::linear_path_name(path) + ")");
          one.train(false);
          check_close(store.download_grads(q), eg, 5e-3,
                      name + " gradients (" + nn::linear_path_name(path) + ")");
        }

        auto add = [&](const std::string& phase, double fpp, double tiled, double blas, double eigen,
                       const std::string& torch_phase = "") {
          const std::string key = name + " " + (torch_phase.empty() ? phase : torch_phase) + " " + pow2(P);
          const double flops = fpp * double(P);
          bench::Row e{name + " " + phase + " eigen", size, "host", flops, 0, eigen, "itself", 0, checked};
          e.reference_rate = e.gflops();
          report.add(e);
          report.add({name + " " + phase + " tiled", size, "device", flops, 0, tiled, e.kernel, e.gflops(),
                      checked});
          if (blas > 0)
            report.add({name + " " + phase + " clblast", size, "device", flops, 0, blas, e.kernel, e.gflops(),
                        checked});
          double tm = 0;
          if (auto it = torch_ms.find(key); it != torch_ms.end()) {
            tm = it->second;
            report.add(
                {name + " " + phase + " torch", size, "host", flops, 0, tm, e.kernel, e.gflops(), false});
          }
          summary.push_back({name, pow2(P), phase, fpp, double(P), tiled, blas, eigen, tm, local_peak});
        };

        local_peak = measure_peak("fma float16 (peak, before " + name + " " + pow2(P) + ")");
        // Forward: interleaved, each peer's median over the same repeats.
        auto time_device = [&](nn::LinearPath path, const std::function<void()>& f) {
          nn::set_linear_path(path);
          if (path == nn::LinearPath::Clblast)
            return with_clblast ? bench::median_host_ms(
                                      [&] {
                                        f();
                                        q.finish();
                                      },
                                      0, 1)
                                : 0.0;
          return bench::median_host_ms(
              [&] {
                f();
                q.finish();
              },
              opt.warmup, opt.repeats);
        };
        const double f_tiled = time_device(nn::LinearPath::Tiled, [&] { dev.forward(); });
        const double f_eigen = bench::median_host_ms([&] { eig.forward(P); }, opt.warmup, opt.repeats);
        const double f_blas = time_device(nn::LinearPath::Clblast, [&] { dev.forward(); });
        add("forward", fl.forward(), f_tiled, f_blas, f_eigen);
        // The fused forward of the narrow nets (nn/fused_mlp.hpp), checked against Eigen, then timed.
        if (nn::FusedMlpForward::supports(mlp)) {
          store.upload_params(q, params0);
          nn::FusedMlpForward fused(*ctx, mlp);
          check_close(fused.forward(*ctx, dev.xs[0]).download(q),
                      std::vector<float>(ey.data(), ey.data() + ey.size()), 2e-3, name + " forward (fused)");
          const double f_fused = bench::median_host_ms(
              [&] {
                for (const auto& xb : dev.xs) fused.forward(*ctx, xb);
                q.finish();
              },
              opt.warmup, opt.repeats);
          add("forward fused", fl.forward(), f_fused, 0, f_eigen, "forward");
        }

        // Forward + backward + Adam (parameters move; every peer starts from the same ones).
        store.upload_params(q, params0);
        const double t_tiled = time_device(nn::LinearPath::Tiled, [&] { dev.train(true); });
        HostAdam hadam;
        std::vector<float> hp = params0;
        const double t_eigen = bench::median_host_ms(
            [&] {
              emlp.set_params(hp);
              const auto g = eig.train(P);
              hadam.step(hp, g);
            },
            opt.warmup, opt.repeats);
        store.upload_params(q, params0);
        const double t_blas = time_device(nn::LinearPath::Clblast, [&] { dev.train(true); });
        add("train", fl.forward_backward(), t_tiled, t_blas, t_eigen);
        nn::set_linear_path(nn::LinearPath::Tiled);
      }
    }

    report.print(std::cout);

    // The summary the docs publish: points/s, GFLOP/s and every ratio, measured in this run.
    std::ostringstream md;
    md << std::fixed;
    md << "| network | points | phase | MFLOP/pt | tiled Mpt/s | tiled GFLOP/s | % peak | % local peak | "
          "×Eigen | ×CLBlast | "
          "×PyTorch |\n"
       << "|---|---|---|---|---|---|---|---|---|---|---|\n";
    nlohmann::json js = nlohmann::json::array();
    for (const auto& s : summary) {
      const double gf = s.flops_per_point * s.points / (s.tiled_ms * 1e6);
      md << "| " << s.net << " | " << s.size << " | "
         << (s.phase == "train" ? std::string("fwd+bwd+Adam") : s.phase) << " | " << std::setprecision(3)
         << s.flops_per_point * 1e-6 << " | " << std::setprecision(2) << s.points / (s.tiled_ms * 1e3)
         << " | " << std::setprecision(0) << gf << " | " << 100.0 * gf / peak << "% | "
         << 100.0 * gf / s.local_peak << "% | " << std::setprecision(2) << s.eigen_ms / s.tiled_ms << " | ";
      if (s.clblast_ms > 0)
        md << s.clblast_ms / s.tiled_ms << " | ";
      else
        md << "– | ";
      if (s.torch_ms > 0)
        md << s.torch_ms / s.tiled_ms;
      else
        md << "–";
      md << " |\n";
      js.push_back({{"network", s.net},
                    {"points", s.points},
                    {"phase", s.phase},
                    {"flops_per_point", s.flops_per_point},
                    {"tiled_ms", s.tiled_ms},
                    {"clblast_ms", s.clblast_ms},
                    {"eigen_ms", s.eigen_ms},
                    {"torch_ms", s.torch_ms},
                    {"peak_gflops", peak},
                    {"local_peak_gflops", s.local_peak},
                    {"tiled_gflops", gf},
                    {"fraction_of_peak", gf / peak},
                    {"fraction_of_local_peak", gf / s.local_peak}});
    }
    std::cout << "\nFMA peak (same run): " << std::setprecision(0) << peak << " GFLOP/s; Eigen: " << kThreads
              << " std::threads, Eigen " << EIGEN_WORLD_VERSION << "." << EIGEN_MAJOR_VERSION << "."
              << EIGEN_MINOR_VERSION << " single-threaded inside each; batches of " << kBatch << " points"
              << (torch_info.empty() ? "; PyTorch: no JSON found" : "; PyTorch " + torch_info) << "\n\n"
              << md.str();
    if (!opt.json.empty()) {
      report.write_json(opt.json);
      std::ofstream(opt.json + ".summary.json")
          << nlohmann::json{{"peak_gflops", peak}, {"batch", kBatch}, {"torch", torch_info}, {"rows", js}}
                 .dump(1)
          << '\n';
    }
  } catch (const std::exception& e) {
    std::cerr << "bench_nn: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
