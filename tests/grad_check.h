#pragma once
// Central-difference gradient checks shared by the network suites (test_nn, test_sgan): double
// precision, relative error ‖g_a − g_n‖ / (‖g_a‖ + ‖g_n‖).
#include <functional>

#include "learning/nn/core.h"

namespace cg::nn::testing {

constexpr double kTol = 1e-6;  // relative error of analytic vs central-difference gradients

inline Mat<double> random_mat(Index r, Index c, Rng& rng, double scale = 1.0) {
  Mat<double> m(r, c);
  for (Index j = 0; j < c; ++j)
    for (Index i = 0; i < r; ++i) m(i, j) = scale * rng.normal();
  return m;
}

/// Central differences of loss() with respect to x (modified in place and restored).
inline Vec<double> numeric_grad(double* x, Index n, const std::function<double()>& loss, double h = 1e-6) {
  Vec<double> g(n);
  for (Index i = 0; i < n; ++i) {
    const double saved = x[i];
    x[i] = saved + h;
    const double lp = loss();
    x[i] = saved - h;
    const double lm = loss();
    x[i] = saved;
    g(i) = (lp - lm) / (2 * h);
  }
  return g;
}

inline double rel_error(const Vec<double>& a, const Vec<double>& b) {
  const double denom = a.norm() + b.norm();
  return denom == 0 ? 0.0 : (a - b).norm() / denom;
}

inline Vec<double> flat(const Mat<double>& m) { return Eigen::Map<const Vec<double>>(m.data(), m.size()); }

}  // namespace cg::nn::testing
