// The Caputo derivative of a given smooth function on a uniform grid, by quadrature:
//
//   D^a y(t) = 1/Gamma(1-a) int_0^t (t-s)^(-a) y'(s) ds,   0 < a < 1   (D^1 y = y'),
//
// for a reference signal given as an expression (sim/model/expression_reference.h), computed once
// per (alpha, grid). [0, t] is split into panels of width `panel` on a fixed grid in s: every
// panel but the last is integrated by Gauss-Legendre (its integrand is smooth: the singularity is
// at least panel/2 away), and the last panel [t - L, t] (L in [panel/2, 3 panel/2), or [0, t])
// by Gauss-Jacobi with the weight (t-s)^(-a), exact for the singularity. y' at the Gauss-Legendre
// nodes is evaluated once for every t. For y' analytic on [0, T] the error is at the level of the
// rounding of the sums (tests/sim/caputo_quadrature_test.cc: 1e-8 relative or better against t^k,
// sin, cos and 1 - exp(-t/tau) at h = 1e-3 over [0, 20]); a y' that varies on a scale shorter
// than a panel needs a smaller `panel`.
#pragma once

#include <functional>
#include <vector>

namespace fotune::fde {

// Gauss quadrature on [0, 1] with the weight u^beta (beta > -1): n nodes and weights (Golub-Welsch
// on the Jacobi matrix), exact for polynomials of degree 2n - 1 times the weight. beta = 0 is
// Gauss-Legendre.
struct GaussRule {
  std::vector<double> nodes, weights;
};
GaussRule GaussJacobi01(int n, double beta);

// D^alpha y(n h), n = 0..num_steps, from dy = y' (called on [0, num_steps h] only). alpha in
// (0, 1]; at 0 the value is the t -> 0+ limit (0 for alpha < 1, y'(0) at alpha = 1). Throws
// std::invalid_argument on alpha, h or num_steps out of range.
std::vector<double> CaputoDerivativeOnGrid(const std::function<double(double)>& dy, double alpha,
                                           double h, int num_steps, double panel = 0.25);

}  // namespace fotune::fde
