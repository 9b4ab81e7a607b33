#pragma once
// The finite-difference gradient check every differentiable op is tested with: central
// differences of a float64 host function, and the two comparison rules the suites use.
//   g_i ≈ (f(x + s_i e_i) − f(x − s_i e_i)) / (2 s_i),   s_i = h (absolute) or h·max(1, |x_i|) (relative)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace ctrlavatar::test {

enum class Step { Absolute, Relative };

// Central differences of f() with respect to vars[i] for every i in [begin, end); f reads vars.
inline std::vector<double> finite_differences(std::vector<double>& vars, size_t begin, size_t end,
                                              const std::function<double()>& f, double h = 1e-5,
                                              Step rule = Step::Relative) {
  std::vector<double> g(end - begin);
  for (size_t i = begin; i < end; ++i) {
    const double keep = vars[i];
    const double step = rule == Step::Relative ? h * std::max(1.0, std::fabs(keep)) : h;
    vars[i] = keep + step;
    const double fp = f();
    vars[i] = keep - step;
    const double fm = f();
    vars[i] = keep;
    g[i - begin] = (fp - fm) / (2 * step);
  }
  return g;
}

// Central differences of f at x with an absolute step, in double.
inline std::vector<double> finite_difference(const std::function<double(const std::vector<double>&)>& f,
                                             std::vector<double> x, double h = 1e-6) {
  return finite_differences(
      x, 0, x.size(), [&] { return f(x); }, h, Step::Absolute);
}

inline std::vector<double> to_double(const std::vector<float>& v) { return {v.begin(), v.end()}; }

// Rule 1: how many elements violate |got − want| ≤ rel·|want| + abs_floor; the first few are printed.
inline size_t gradient_mismatches(const std::vector<float>& got, const std::vector<double>& want, double rel,
                                  double abs_floor, const std::string& what, bool print = true) {
  size_t bad = 0;
  if (got.size() != want.size()) {
    ADD_FAILURE() << what << ": " << got.size() << " gradient values, expected " << want.size();
    return want.size() + 1;
  }
  for (size_t i = 0; i < got.size(); ++i) {
    const double tol = rel * std::fabs(want[i]) + abs_floor;
    if (!(std::fabs(double(got[i]) - want[i]) <= tol)) {
      if (print && bad < 5)
        ADD_FAILURE() << what << "[" << i << "]: device " << got[i] << ", finite difference " << want[i];
      ++bad;
    }
  }
  return bad;
}

// Rule 2, per element: |got − want| ≤ 1e−3·|want| + floor, floor = floor_rel·max|want| + 1e−7
// (an absolute floor suited to fp32: accumulation error scales with the largest gradients).
struct Check {
  size_t checked = 0, failed = 0;
  double worst = 0;  // the largest |got − want| / bound
  std::string first;
};
inline Check compare(const std::vector<double>& got, const std::vector<double>& want, const std::string& what,
                     double floor_rel = 1e-5) {
  Check c;
  double mx = 0;
  for (double w : want) mx = std::max(mx, std::fabs(w));
  const double floor = floor_rel * mx + 1e-7;
  for (size_t i = 0; i < want.size(); ++i) {
    const double bound = 1e-3 * std::fabs(want[i]) + floor;
    const double err = std::fabs(got[i] - want[i]);
    ++c.checked;
    c.worst = std::max(c.worst, std::isfinite(err) ? err / bound : 1e300);
    if (!(err <= bound)) {
      if (c.failed == 0) {
        std::ostringstream s;
        s << what << "[" << i << "]: got " << got[i] << ", finite differences " << want[i] << " (bound "
          << bound << ")";
        c.first = s.str();
      }
      ++c.failed;
    }
  }
  return c;
}

#define EXPECT_GRAD_OK(check)                                                                              \
  do {                                                                                                     \
    const auto& c_ = (check);                                                                              \
    EXPECT_GT(c_.checked, 0u);                                                                             \
    EXPECT_EQ(c_.failed, 0u) << c_.failed << " of " << c_.checked << " elements off; first: " << c_.first; \
  } while (0)

}  // namespace ctrlavatar::test
