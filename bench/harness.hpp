#pragma once
// The bench harness: every row knows its FLOPs and bytes, its time is the median of repeats after
// warm-up (device time from profiling events, or host wall time for host references), and it is
// shown beside a named reference as a ratio. Prints a table; writes JSON with --json FILE.
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "host/ocl/context.hpp"
#include "host/ocl/device.hpp"
#include "host/ocl/event.hpp"

namespace ctrlavatar::bench {

struct Options {
  bool quick = false;  // small sizes, few repeats: checks that every row computes the right thing
  std::string json;    // write the rows here
  std::string device;  // device spec (see host/ocl/device.hpp)
  int warmup = 2;
  int repeats = 7;
};
// Parses --quick, --json FILE, --device SPEC, --repeats N, --help. Exits on --help or a bad flag.
Options parse_options(int argc, char** argv, const std::string& description);

struct Row {
  std::string kernel;            // what ran, e.g. "fma float16"
  std::string size;              // problem size in words, e.g. "4096 work-items x 2048 iters"
  std::string where = "device";  // "device" or "host" (a host reference)
  double flops = 0;              // per call
  double bytes = 0;              // per call (DRAM traffic by the usual STREAM convention)
  double ms = 0;                 // median time per call
  std::string reference;         // name of the row (or figure) this one is compared with
  double reference_rate = 0;     // its GFLOP/s (flop rows) or GB/s (byte-only rows)
  bool checked = false;          // the row's output was verified against a host computation

  double gflops() const { return ms > 0 ? flops / (ms * 1e6) : 0; }
  double gbps() const { return ms > 0 ? bytes / (ms * 1e6) : 0; }
  // GFLOP/s for rows that do arithmetic, else GB/s.
  double rate() const { return flops > 0 ? gflops() : gbps(); }
  double ratio() const { return reference_rate > 0 ? rate() / reference_rate : 0; }
};

class Report {
 public:
  Report(std::string bench, ocl::DeviceInfo device);
  Row& add(Row row);
  const Row* find(const std::string& kernel) const;
  void print(std::ostream& out) const;
  // Writes atomically (temporary name, then rename).
  void write_json(const std::string& path) const;

 private:
  std::string bench_;
  ocl::DeviceInfo device_;
  std::vector<Row> rows_;
};

// The FMA peak of this run (bench_roofline.cl fma_peak, float16 vectors), added to `report` as the
// row "fma float16 (peak)", the reference of every row that states a fraction of it; returns its
// GFLOP/s. --quick: a short kernel, one repeat.
double add_fma_peak(ocl::Context& ctx, const Options& opt, Report& report);

// Median device time in ms of `enqueue` (which returns the event of the timed command).
double median_device_ms(const std::function<ocl::Event()>& enqueue, int warmup, int repeats);
// Median host wall time in ms of `run`.
double median_host_ms(const std::function<void()>& run, int warmup, int repeats);

}  // namespace ctrlavatar::bench
