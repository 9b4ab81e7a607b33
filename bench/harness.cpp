#include "bench/harness.hpp"

#include "host/ocl/kernel.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "host/base/atomic_file.hpp"

namespace ctrlavatar::bench {

Options parse_options(int argc, char** argv, const std::string& description) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* flag) -> std::string {
      if (i + 1 >= argc) {
        std::cerr << argv[0] << ": " << flag << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--quick") {
      o.quick = true;
    } else if (a == "--json") {
      o.json = value("--json");
    } else if (a == "--device") {
      o.device = value("--device");
    } else if (a == "--repeats") {
      o.repeats = std::max(1, std::atoi(value("--repeats").c_str()));
    } else if (a == "--help" || a == "-h") {
      std::cout << description << "\n\nusage: " << argv[0]
                << " [--quick] [--json FILE] [--device SPEC] [--repeats N]\n"
                   "  --quick        small sizes and few repeats; checks every row's output\n"
                   "  --json FILE    also write the rows as JSON\n"
                   "  --device SPEC  OpenCL device (index, cpu, gpu or part of its name)\n"
                   "  --repeats N    timed repeats per row (median reported; default 7)\n";
      std::exit(0);
    } else {
      std::cerr << argv[0] << ": unknown option " << a << " (try --help)\n";
      std::exit(2);
    }
  }
  if (o.quick) {
    o.warmup = 1;
    o.repeats = std::min(o.repeats, 2);
  }
  return o;
}

Report::Report(std::string bench, ocl::DeviceInfo device)
    : bench_(std::move(bench)), device_(std::move(device)) {}

Row& Report::add(Row row) {
  rows_.push_back(std::move(row));
  return rows_.back();
}

const Row* Report::find(const std::string& kernel) const {
  for (const auto& r : rows_)
    if (r.kernel == kernel) return &r;
  return nullptr;
}

void Report::print(std::ostream& out) const {
  out << bench_ << " on [" << device_.index << "] " << device_.name << " (" << device_.platform_name
      << ", driver " << device_.driver_version << ")\n";
  out << std::left << std::setw(28) << "kernel" << std::setw(7) << "where" << std::setw(34) << "size"
      << std::right << std::setw(11) << "ms" << std::setw(11) << "GFLOP/s" << std::setw(9) << "GB/s"
      << std::setw(8) << "ratio"
      << "  reference\n";
  for (const auto& r : rows_) {
    out << std::left << std::setw(28) << r.kernel << std::setw(7) << r.where << std::setw(34) << r.size
        << std::right << std::fixed << std::setprecision(3) << std::setw(11) << r.ms << std::setprecision(1)
        << std::setw(11) << (r.flops > 0 ? r.gflops() : 0.0) << std::setw(9) << (r.bytes > 0 ? r.gbps() : 0.0)
        << std::setprecision(3) << std::setw(8) << r.ratio() << "  " << r.reference
        << (r.checked ? "" : "  (output not checked)") << '\n';
  }
}

void Report::write_json(const std::string& path) const {
  nlohmann::json j;
  j["bench"] = bench_;
  j["device"] = {{"name", device_.name},
                 {"platform", device_.platform_name},
                 {"driver", device_.driver_version},
                 {"type", device_.type_name()},
                 {"compute_units", device_.compute_units},
                 {"clock_mhz", device_.clock_mhz}};
  j["rows"] = nlohmann::json::array();
  for (const auto& r : rows_) {
    j["rows"].push_back({{"kernel", r.kernel},
                         {"where", r.where},
                         {"size", r.size},
                         {"flops", r.flops},
                         {"bytes", r.bytes},
                         {"median_ms", r.ms},
                         {"gflops", r.gflops()},
                         {"gbps", r.gbps()},
                         {"reference", r.reference},
                         {"reference_rate", r.reference_rate},
                         {"ratio", r.ratio()},
                         {"checked", r.checked}});
  }
  // A unique temporary name per process and call: two benches writing one path never collide.
  write_file_atomically(path, j.dump(2) + "\n");
}

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}
}  // namespace

double median_device_ms(const std::function<ocl::Event()>& enqueue, int warmup, int repeats) {
  for (int i = 0; i < warmup; ++i) enqueue().wait();
  std::vector<ocl::Event> events;
  for (int i = 0; i < repeats; ++i) events.push_back(enqueue());  // queued back to back
  std::vector<double> ms;
  for (auto& e : events) ms.push_back(e.elapsed_ms());
  return median(ms);
}

double median_host_ms(const std::function<void()>& run, int warmup, int repeats) {
  for (int i = 0; i < warmup; ++i) run();
  std::vector<double> ms;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    run();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return median(ms);
}

double add_fma_peak(ocl::Context& ctx, const Options& opt, Report& report) {
  const size_t items = 1024 * std::max<size_t>(ctx.device().compute_units, 1) * 2;
  const int iters = opt.quick ? 64 : 4096;
  ocl::Kernel kernel(ctx.program("bench_roofline.cl", "-DVEC=16"), "fma_peak");
  ocl::Buffer<float> out(ctx, items, "fma_peak out");
  kernel.set_args(out, 0.9999f, 0.0001f, iters);
  Row row{"fma float16 (peak)",
          std::to_string(items) + " work-items x " + std::to_string(iters) + " iters",
          "device",
          2.0 * 8 * 16 * double(iters) * double(items),
          0,
          0,
          "itself",
          0,
          true};
  row.ms = median_device_ms([&] { return kernel.launch1d(ctx.queue(), items, 64); },
                            opt.quick ? 1 : opt.warmup, opt.quick ? 1 : opt.repeats);
  row.reference_rate = row.gflops();
  return report.add(row).gflops();
}

}  // namespace ctrlavatar::bench
