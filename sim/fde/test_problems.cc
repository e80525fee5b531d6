#include "sim/fde/test_problems.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "sim/fde/mittag_leffler.h"

namespace fotune::fde {

VerificationProblem MakeVerificationProblem(const std::string& name, double alpha, double lambda) {
  if (!(alpha > 0.0 && alpha <= 1.0)) {
    throw std::invalid_argument(
        fmt::format("alpha: {} is outside the allowed range (0, 1]", alpha));
  }
  VerificationProblem p;
  p.name = name;
  p.system.dim = 1;
  p.x0 = Eigen::VectorXd::Zero(1);
  if (name == "relaxation") {
    if (!std::isfinite(lambda)) {
      throw std::invalid_argument(fmt::format("lambda: {} must be finite", lambda));
    }
    p.x0[0] = 1.0;
    p.system.rhs = [lambda](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
      dx[0] = -lambda * x[0];
    };
    p.system.jacobian = [lambda](double, const Eigen::VectorXd&, Eigen::MatrixXd& j) {
      j(0, 0) = -lambda;
    };
    p.exact = [alpha, lambda](double t) {
      return MittagLeffler(alpha, 1.0, -lambda * std::pow(t, alpha));
    };
    return p;
  }
  if (name == "diethelm") {
    const double c1 = 40320.0 / std::tgamma(9.0 - alpha);
    const double c2 = 3.0 * std::tgamma(5.0 + alpha / 2.0) / std::tgamma(5.0 - alpha / 2.0);
    const double c3 = 9.0 / 4.0 * std::tgamma(alpha + 1.0);
    p.system.rhs = [=](double t, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
      const double g = 1.5 * std::pow(t, alpha / 2.0) - std::pow(t, 4.0);
      dx[0] = c1 * std::pow(t, 8.0 - alpha) - c2 * std::pow(t, 4.0 - alpha / 2.0) + c3 + g * g * g -
              std::pow(std::abs(x[0]), 1.5);
    };
    p.system.jacobian = [](double, const Eigen::VectorXd& x, Eigen::MatrixXd& j) {
      j(0, 0) = -1.5 * std::sqrt(std::abs(x[0])) * (x[0] >= 0 ? 1.0 : -1.0);
    };
    p.exact = [alpha](double t) {
      return std::pow(t, 8.0) - 3.0 * std::pow(t, 4.0 + alpha / 2.0) +
             9.0 / 4.0 * std::pow(t, alpha);
    };
    return p;
  }
  throw std::invalid_argument(
      fmt::format("problem: unknown '{}' (valid: relaxation, diethelm)", name));
}

VerificationRun RunVerification(const VerificationProblem& problem, const FdeOptions& options,
                                const std::function<void(double, double, double)>& trace) {
  FdeSolver solver(options, 1);
  VerificationRun run;
  run.step_s = options.step_s;
  double last_error = 0.0;
  run.summary =
      solver.Solve(problem.system, problem.x0, [&](int, double t, const Eigen::VectorXd& x) {
        const double exact = problem.exact(t);
        last_error = std::abs(x[0] - exact);
        run.max_error = std::max(run.max_error, last_error);
        if (trace) trace(t, x[0], exact);
      });
  run.final_error = last_error;
  return run;
}

MultiOrderRun RunMultiOrderRelaxation(const std::vector<double>& alphas, double lambda,
                                      FdeOptions options) {
  if (!std::isfinite(lambda)) {
    throw std::invalid_argument(fmt::format("lambda: {} must be finite", lambda));
  }
  const int dim = static_cast<int>(alphas.size());
  options.component_alpha = alphas;
  FdeSolver solver(options, dim);  // validates the orders
  FdeSystem system;
  system.dim = dim;
  system.rhs = [lambda](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
    dx = -lambda * x;
  };
  system.jacobian = [lambda](double, const Eigen::VectorXd&, Eigen::MatrixXd& j) {
    j = -lambda * Eigen::MatrixXd::Identity(j.rows(), j.cols());
  };
  MultiOrderRun run;
  run.step_s = options.step_s;
  run.max_error.assign(alphas.size(), 0.0);
  run.final_error.assign(alphas.size(), 0.0);
  run.summary = solver.Solve(
      system, Eigen::VectorXd::Ones(dim), [&](int, double t, const Eigen::VectorXd& x) {
        for (size_t i = 0; i < alphas.size(); ++i) {
          const double exact = MittagLeffler(alphas[i], 1.0, -lambda * std::pow(t, alphas[i]));
          run.final_error[i] = std::abs(x[static_cast<Eigen::Index>(i)] - exact);
          run.max_error[i] = std::max(run.max_error[i], run.final_error[i]);
        }
      });
  return run;
}

double EstimatedOrder(double coarse_error, double fine_error) {
  return std::log2(coarse_error / fine_error);
}

}  // namespace fotune::fde
