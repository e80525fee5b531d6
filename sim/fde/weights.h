// Product-integration weights of the Caputo FDE rules, computed without cancellation.
//
// For D^a y = f(t, y), y(0) = y0, 0 < a <= 1, on the grid t_n = n h the rules read
//   rectangle (PI1):   y_n = y0 + h^a sum_{j=0}^{n-1} b_{n-1-j} f_j
//   trapezoid (PI2):   y_n = y0 + h^a ( at_n f_0 + sum_{j=1}^{n} a_{n-j} f_j )
// with (p = a + 1)
//   b_k  = ((k+1)^a - k^a) / Gamma(a+1)
//   a_0  = 1 / Gamma(a+2),  a_k = ((k+1)^p - 2 k^p + (k-1)^p) / Gamma(a+2),  k >= 1
//   at_n = ((n-1)^p - n^a (n - a - 1)) / Gamma(a+2)
// (Garrappa, "Numerical solution of fractional differential equations: a survey and a
// software tutorial", Mathematics 6 (2018) 16). At a = 1 they reduce to Euler's and the
// trapezoidal rule: b_k = 1, a_0 = 1/2, a_k = 1, at_n = 1/2.
//
// Formed naively, a_k is a second difference of k^p and loses about log10(k^2) digits (seven
// at k = 4e4). Here b_k = k^a expm1(a log1p(1/k)), a_k = k^p * 2 sum_m C(p, 2m) k^-2m and
// at_n = n^p sum_{m>=2} C(p, m) (-1/n)^m, whose terms do not cancel: every weight is
// accurate to a few ulps.
#pragma once

#include <vector>

namespace fotune::fde {

// b_0 .. b_{count-1}.
std::vector<double> RectangleWeights(double alpha, int count);

// a_0 .. a_{count-1}.
std::vector<double> TrapezoidalWeights(double alpha, int count);

// at_0 .. at_{count-1} (at_0 is defined as 0: the starting term of y_0 is absent).
std::vector<double> TrapezoidalStartWeights(double alpha, int count);

}  // namespace fotune::fde
