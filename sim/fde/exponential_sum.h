// Sum-of-exponentials approximation of the Caputo kernel g(s) = s^(a-1) / Gamma(a).
//
// For 0 < a < 1, g(s) = (sin(pi a) / pi) int_R exp(-s e^u + (1 - a) u) du (Laplace transform of
// x^-a, with x = e^u). CaputoKernelExponentialSum discretises this integral as
//
//   g(s) ~= sum_i weights[i] exp(-rates[i] s),     min_lag <= s <= max_lag,
//
// in three parts (Beylkin and Monzon 2010; McLean 2018; Jiang, Zhang, Zhang and Zhang 2017):
//  - the trapezoidal rule in u with step kLogStep = 0.33 on the nodes u_c + j kLogStep. In u the
//    integrand is a shift of one fixed function (by log s), so the rule's relative error is the
//    same for every s: about 2 |Gamma(1 - a + 2 pi i / kLogStep)| / Gamma(1 - a) <= 2.3e-12;
//  - nodes with rate e^u > kUpperCut / min_lag are dropped: exp(-35) is below the rounding of g;
//  - nodes below u_c = log(1 / max_lag), where exp(-rate s) is nearly polynomial on the whole
//    range, are many (their weights decay only like e^((1-a) u)) and are replaced by the
//    kLowGaussNodes-point Gauss rule of their own discrete measure (Stieltjes' procedure),
//    exact for polynomials of degree 9 in the rate.
// The result has 29-44 terms for min_lag = 15 and max_lag = 1e3 .. 1.3e5 (one more term per
// factor e^0.33 of max_lag / min_lag). The relative error, max |sum / g - 1| on the range, is
// at most kRelativeErrorBound for every 0 < a < 1 (measured on dense grids by the tests, for a
// from 0.001 to 1 - 1e-12; it is largest, 2.2e-12, for a -> 0; sin(pi a) is formed as
// sin(pi (1 - a)) so that no digits are lost as a -> 1). At a = 1 the kernel is the constant 1: one
// term, rate 0, exact.
#pragma once

#include <vector>

namespace fotune::fde {

struct ExponentialSum {
  static constexpr double kRelativeErrorBound = 3e-12;

  std::vector<double> rates;    // lambda_i >= 0, ascending is not guaranteed
  std::vector<double> weights;  // c_i > 0
  double min_lag = 0.0;         // the approximation holds on [min_lag, max_lag]
  double max_lag = 0.0;

  int size() const { return static_cast<int>(rates.size()); }
};

// Throws std::invalid_argument unless 0 < alpha <= 1 and 0 < min_lag < max_lag.
ExponentialSum CaputoKernelExponentialSum(double alpha, double min_lag, double max_lag);

}  // namespace fotune::fde
