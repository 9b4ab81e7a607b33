#pragma once
// Float64 host references of every nn/ op (the finite-difference check: tests/support/grad_check.hpp).
//
// A host tensor mirrors nn::Tensor: slabs × points × features, slab 0 the value, the others
// forward-mode tangents. Each reference computes value and tangents in double precision the
// obvious way; gradients are never taken from here but from central differences of these
// functions, so a wrong backward on the device cannot be matched by a wrong reference backward.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "nn/hierarchical_softmax.hpp"
#include "nn/loss.hpp"
#include "nn/mlp.hpp"
#include "nn/tensor.hpp"
#include "tests/support/grad_check.hpp"
#include "tests/support/test_context.hpp"

namespace ctrlavatar::nnref {

struct HT {
  size_t P = 0, F = 0, S = 1;
  std::vector<double> v;
  HT() = default;
  HT(size_t p, size_t f, size_t s = 1) : P(p), F(f), S(s), v(p * f * s, 0.0) {}
  double& at(size_t s, size_t p, size_t f) { return v[(s * P + p) * F + f]; }
  double at(size_t s, size_t p, size_t f) const { return v[(s * P + p) * F + f]; }
};

inline HT from_floats(const std::vector<float>& f, size_t P, size_t F, size_t S = 1) {
  HT t(P, F, S);
  for (size_t i = 0; i < f.size(); ++i) t.v[i] = f[i];
  return t;
}
using test::to_double;

// y = x·Wᵀ + b (bias on slab 0 only). W is out × in.
inline HT linear(const HT& x, const double* W, const double* b, size_t out) {
  HT y(x.P, out, x.S);
  for (size_t s = 0; s < x.S; ++s)
    for (size_t p = 0; p < x.P; ++p)
      for (size_t o = 0; o < out; ++o) {
        double acc = (b && s == 0) ? b[o] : 0.0;
        for (size_t i = 0; i < x.F; ++i) acc += W[o * x.F + i] * x.at(s, p, i);
        y.at(s, p, o) = acc;
      }
  return y;
}

inline std::vector<double> weight_norm(const double* v, const double* g, size_t in, size_t out) {
  std::vector<double> W(in * out);
  for (size_t o = 0; o < out; ++o) {
    double ss = 0;
    for (size_t i = 0; i < in; ++i) ss += v[o * in + i] * v[o * in + i];
    for (size_t i = 0; i < in; ++i) W[o * in + i] = g[o] * v[o * in + i] / std::sqrt(ss);
  }
  return W;
}

inline double sigmoid(double z) { return 1.0 / (1.0 + std::exp(-z)); }

// f and f' of an activation in double (softplus via log1p, stable).
inline void act_eval(nn::ActivationKind k, double z, double beta, double& f, double& d) {
  switch (k) {
    case nn::ActivationKind::ReLU:
      f = z > 0 ? z : 0;
      d = z > 0 ? 1 : 0;
      return;
    case nn::ActivationKind::Softplus: {
      const double bz = beta * z;
      f = (std::max(bz, 0.0) + std::log1p(std::exp(-std::fabs(bz)))) / beta;
      d = sigmoid(bz);
      return;
    }
    case nn::ActivationKind::Sigmoid:
      f = sigmoid(z);
      d = f * (1 - f);
      return;
    case nn::ActivationKind::Tanh:
      f = std::tanh(z);
      d = 1 - f * f;
      return;
    case nn::ActivationKind::Identity:
      f = z;
      d = 1;
      return;
  }
}

inline HT activation(nn::ActivationKind k, double beta, const HT& z) {
  HT y(z.P, z.F, z.S);
  for (size_t p = 0; p < z.P; ++p)
    for (size_t f = 0; f < z.F; ++f) {
      double v = 0, d = 0;
      act_eval(k, z.at(0, p, f), beta, v, d);
      y.at(0, p, f) = v;
      for (size_t s = 1; s < z.S; ++s) y.at(s, p, f) = d * z.at(s, p, f);
    }
  return y;
}

inline HT frequency(const HT& x, size_t L) {
  const size_t d = x.F, F = d * (1 + 2 * L);
  HT y(x.P, F, x.S);
  for (size_t p = 0; p < x.P; ++p)
    for (size_t j = 0; j < d; ++j) {
      const double xv = x.at(0, p, j);
      y.at(0, p, j) = xv;
      for (size_t s = 1; s < x.S; ++s) y.at(s, p, j) = x.at(s, p, j);
      for (size_t l = 0; l < L; ++l) {
        const double w = std::ldexp(1.0, int(l));
        const size_t cs = (1 + 2 * l) * d + j, cc = (2 + 2 * l) * d + j;
        y.at(0, p, cs) = std::sin(w * xv);
        y.at(0, p, cc) = std::cos(w * xv);
        for (size_t s = 1; s < x.S; ++s) {
          y.at(s, p, cs) = w * std::cos(w * xv) * x.at(s, p, j);
          y.at(s, p, cc) = -w * std::sin(w * xv) * x.at(s, p, j);
        }
      }
    }
  return y;
}

inline HT concat(const HT& a, const HT& b, double scale) {
  HT y(a.P, a.F + b.F, a.S);
  for (size_t s = 0; s < a.S; ++s)
    for (size_t p = 0; p < a.P; ++p) {
      for (size_t f = 0; f < a.F; ++f) y.at(s, p, f) = scale * a.at(s, p, f);
      for (size_t f = 0; f < b.F; ++f) y.at(s, p, a.F + f) = scale * b.at(s, p, f);
    }
  return y;
}

inline HT hadamard(const HT& a, const HT& b) {
  HT y(a.P, a.F, a.S);
  for (size_t p = 0; p < a.P; ++p)
    for (size_t f = 0; f < a.F; ++f) {
      y.at(0, p, f) = a.at(0, p, f) * b.at(0, p, f);
      for (size_t s = 1; s < a.S; ++s)
        y.at(s, p, f) = a.at(s, p, f) * b.at(0, p, f) + a.at(0, p, f) * b.at(s, p, f);
    }
  return y;
}

inline HT normalize_rows(const HT& x, double eps = 1e-12) {
  HT y(x.P, x.F);
  for (size_t p = 0; p < x.P; ++p) {
    double ss = 0;
    for (size_t f = 0; f < x.F; ++f) ss += x.at(0, p, f) * x.at(0, p, f);
    const double n = std::max(std::sqrt(ss), eps);
    for (size_t f = 0; f < x.F; ++f) y.at(0, p, f) = x.at(0, p, f) / n;
  }
  return y;
}

// A forward-mode dual number for the host references: value and derivative along one tangent.
struct Dual {
  double v = 0, d = 0;
  Dual() = default;
  Dual(double value, double deriv = 0) : v(value), d(deriv) {}
};
inline Dual operator+(Dual a, Dual b) { return {a.v + b.v, a.d + b.d}; }
inline Dual operator-(Dual a, Dual b) { return {a.v - b.v, a.d - b.d}; }
inline Dual operator*(Dual a, Dual b) { return {a.v * b.v, a.v * b.d + a.d * b.v}; }
inline Dual operator/(Dual a, Dual b) { return {a.v / b.v, (a.d * b.v - a.v * b.d) / (b.v * b.v)}; }
inline Dual exp(Dual a) { return {std::exp(a.v), std::exp(a.v) * a.d}; }
inline double value_of(double x) { return x; }
inline double value_of(Dual x) { return x.v; }

// The hierarchical softmax straight from REFERENCE.md's words: a recursive walk from the root,
// children found by scanning the parent array, gates assigned by counting branch points.
// T = double, or Dual for the tangent along a direction.
template <class T>
std::vector<T> hsoftmax_point(const std::vector<T>& x, const std::vector<int>& parents, double scale) {
  using std::exp;
  const size_t J = parents.size();
  std::vector<std::vector<int>> kids(J);
  int root = -1;
  for (size_t j = 0; j < J; ++j) {
    if (parents[j] < 0)
      root = int(j);
    else
      kids[parents[j]].push_back(int(j));
  }
  std::vector<int> gate(J, -1);
  int extra = int(J);
  for (size_t j = 0; j < J; ++j)
    if (kids[j].size() > 1 && int(j) != root) gate[j] = extra++;
  auto sig = [](T z) { return T(1.0) / (T(1.0) + exp(T(0.0) - z)); };
  std::vector<T> w(J);
  std::function<void(int, T)> walk = [&](int j, T mass) {
    if (kids[j].empty()) {
      w[j] = mass;
      return;
    }
    if (kids[j].size() == 1) {
      const int c = kids[j][0];
      const T s = sig(T(scale) * x[c]);
      w[j] = mass * (T(1.0) - s);
      walk(c, mass * s);
      return;
    }
    const T s = sig(T(scale) * x[j == root ? root : gate[j]]);
    w[j] = mass * (T(1.0) - s);
    double mx = -1e300;
    for (int c : kids[j]) mx = std::max(mx, scale * value_of(x[c]));
    T sum(0.0);
    for (int c : kids[j]) sum = sum + exp(T(scale) * x[c] - T(mx));
    for (int c : kids[j]) walk(c, mass * s * exp(T(scale) * x[c] - T(mx)) / sum);
  };
  walk(root, T(1.0));
  return w;
}

// Value (slab 0) and, for tangent slabs of x, the tangents of the weights (forward mode).
inline HT hierarchical_softmax(const HT& x, const std::vector<int>& parents, double scale) {
  const size_t J = parents.size();
  HT w(x.P, J, x.S);
  for (size_t p = 0; p < x.P; ++p) {
    std::vector<double> xv(x.F);
    for (size_t l = 0; l < x.F; ++l) xv[l] = x.at(0, p, l);
    const auto v = hsoftmax_point(xv, parents, scale);
    for (size_t j = 0; j < J; ++j) w.at(0, p, j) = v[j];
    for (size_t s = 1; s < x.S; ++s) {
      std::vector<Dual> xd(x.F);
      for (size_t l = 0; l < x.F; ++l) xd[l] = Dual(x.at(0, p, l), x.at(s, p, l));
      const auto d = hsoftmax_point(xd, parents, scale);
      for (size_t j = 0; j < J; ++j) w.at(s, p, j) = d[j].d;
    }
  }
  return w;
}

// scale·Σ w_p·ℓ(z, y) with w_p = weight·mask (empty vectors: 1).
inline double loss(nn::LossKind k, const HT& z, const HT& y, const std::vector<double>& weight,
                   const std::vector<int>& mask, double scale) {
  double total = 0;
  for (size_t p = 0; p < z.P; ++p) {
    double w = weight.empty() ? 1.0 : weight[p];
    if (!mask.empty() && mask[p] == 0) w = 0;
    for (size_t f = 0; f < z.F; ++f) {
      const double a = z.at(0, p, f), b = y.at(0, p, f);
      double l;
      if (k == nn::LossKind::BCEWithLogits)
        l = std::max(a, 0.0) - a * b + std::log1p(std::exp(-std::fabs(a)));
      else if (k == nn::LossKind::MSE)
        l = (a - b) * (a - b);
      else
        l = std::fabs(a - b);
      total += w * l;
    }
  }
  return scale * total;
}

// The MLP of a config on parameters laid out as nn::Mlp declares them (per layer: W or v, g; b).
inline HT mlp(const nn::MlpConfig& c, const std::vector<double>& params, const HT& x) {
  const HT enc = c.frequencies > 0 ? frequency(x, c.frequencies) : x;
  const auto shapes = c.layer_shapes();
  size_t at = 0;
  HT h = enc;
  for (size_t l = 0; l < shapes.size(); ++l) {
    const auto [in, out] = shapes[l];
    if (c.is_skip(l)) h = concat(h, enc, 1.0 / std::sqrt(2.0));
    std::vector<double> W;
    if (c.weight_norm) {
      W = weight_norm(&params[at], &params[at + in * out], in, out);
      at += in * out + out;
    } else {
      W.assign(params.begin() + long(at), params.begin() + long(at + in * out));
      at += in * out;
    }
    h = linear(h, W.data(), &params[at], out);
    at += out;
    if (l + 1 < shapes.size()) h = activation(c.activation, c.beta, h);
  }
  if (c.output_activation != nn::ActivationKind::Identity) h = activation(c.output_activation, c.beta, h);
  return h;
}

inline double dot(const HT& a, const std::vector<double>& r) {
  double s = 0;
  for (size_t i = 0; i < a.v.size(); ++i) s += a.v[i] * r[i];
  return s;
}

// The checker itself is shared by every suite (tests/support/grad_check.hpp).
using test::Check;
using test::compare;
using test::finite_differences;

// A Tensor's buffer poisoned with NaN (the modules own their outputs; tests poison them between
// runs to prove every element is written).
inline void poison(const nn::Tensor& t) { const_cast<nn::Tensor&>(t).poison(test::context().queue()); }

// Random values in ±[lo, hi] (never near zero).
inline std::vector<float> away_from_zero(size_t n, unsigned seed, float lo, float hi) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> mag(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = (rng() & 1 ? 1.0f : -1.0f) * mag(rng);
  return v;
}

}  // namespace ctrlavatar::nnref
