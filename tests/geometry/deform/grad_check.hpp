#pragma once
// Comparison of device gradients with central finite differences of a float64 host function.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace ctrlavatar::test {

// Central differences of f at x, in double.
inline std::vector<double> finite_difference(const std::function<double(const std::vector<double>&)>& f,
                                             std::vector<double> x, double h = 1e-6) {
  std::vector<double> g(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double x0 = x[i];
    x[i] = x0 + h;
    const double fp = f(x);
    x[i] = x0 - h;
    const double fm = f(x);
    x[i] = x0;
    g[i] = (fp - fm) / (2 * h);
  }
  return g;
}

// How many elements violate |got - want| <= rel * |want| + abs_floor; the first few are printed.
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

inline std::vector<double> to_double(const std::vector<float>& v) { return {v.begin(), v.end()}; }

}  // namespace ctrlavatar::test
