// Scalar Caputo FDEs with known solutions, for verifying the solvers (`fotune verify`, tests).
//
//  - "relaxation": D^a y = -lambda y, y(0) = 1; y(t) = E_a(-lambda t^a). The solution behaves like
//    1 - lambda t^a / Gamma(1+a) at 0, so the max-norm error is dominated by the first steps
//    (order about a); at t = T the methods keep their nominal order.
//  - "diethelm": D^a y = 40320/G(9-a) t^(8-a) - 3 G(5+a/2)/G(5-a/2) t^(4-a/2) + 9/4 G(a+1)
//    + (3/2 t^(a/2) - t^4)^3 - y^(3/2), y(0) = 0; y = t^8 - 3 t^(4+a/2) + 9/4 t^a
//    (Diethelm, Ford, Freed, Numer. Algorithms 36, 2004). y^(3/2) is read as |y|^(3/2), which is
//    the same on the exact solution (y = (t^4 - 3/2 t^(a/2))^2 >= 0).
//  - multi-order relaxation (RunMultiOrderRelaxation): "relaxation" with one order per component.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "sim/fde/solver.h"

namespace fotune::fde {

struct VerificationProblem {
  std::string name;
  FdeSystem system;  // dim 1, with its Jacobian
  Eigen::VectorXd x0;
  std::function<double(double t)> exact;
};

// name: "relaxation" | "diethelm"; throws std::invalid_argument listing the valid names, or when
// alpha is outside (0, 1] or lambda is not finite.
VerificationProblem MakeVerificationProblem(const std::string& name, double alpha,
                                            double lambda = 1.0);

struct VerificationRun {
  double step_s = 0.0;
  double max_error = 0.0;    // max_n |y_n - y(t_n)|
  double final_error = 0.0;  // |y_N - y(T)|
  SolveSummary summary;
};

// Solves `problem` with `options` (alpha taken from options); errors against the exact solution.
// When `trace` is given, it receives (t, numeric, exact) at every grid point.
VerificationRun RunVerification(const VerificationProblem& problem, const FdeOptions& options,
                                const std::function<void(double, double, double)>& trace = {});

// The decoupled multi-order relaxation D^{a_i} y_i = -lambda y_i, y_i(0) = 1, one component per
// entry of `alphas` (options.component_alpha is set to them): y_i = E_{a_i}(-lambda t^{a_i}).
// Errors per component.
struct MultiOrderRun {
  double step_s = 0.0;
  std::vector<double> max_error, final_error;  // per component, as VerificationRun's
  SolveSummary summary;
};
MultiOrderRun RunMultiOrderRelaxation(const std::vector<double>& alphas, double lambda,
                                      FdeOptions options);

// log2(e_coarse / e_fine): the order estimated from one halving of h.
double EstimatedOrder(double coarse_error, double fine_error);

}  // namespace fotune::fde
