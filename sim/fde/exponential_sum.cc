#include "sim/fde/exponential_sum.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace fotune::fde {

namespace {

constexpr double kLogStep = 0.33;    // trapezoidal step in u = log(rate)
constexpr double kUpperCut = 35.0;   // keep rates with rate * min_lag <= kUpperCut
constexpr int kLowGaussNodes = 5;    // Gauss nodes replacing the rates below 1 / max_lag
constexpr double kLowTailSpan = 46;  // atoms below u_c kept down to u_c - 46 (e^-46 ~ 1e-20)

}  // namespace

ExponentialSum CaputoKernelExponentialSum(double alpha, double min_lag, double max_lag) {
  if (!(alpha > 0.0 && alpha <= 1.0)) {
    throw std::invalid_argument(
        fmt::format("alpha: {} is outside the allowed range (0, 1]", alpha));
  }
  if (!(min_lag > 0.0 && max_lag > min_lag && std::isfinite(max_lag))) {
    throw std::invalid_argument(
        fmt::format("exponential sum: need 0 < min_lag < max_lag, got [{}, {}]", min_lag, max_lag));
  }
  ExponentialSum sum;
  sum.min_lag = min_lag;
  sum.max_lag = max_lag;
  if (alpha == 1.0) {
    sum.rates = {0.0};
    sum.weights = {1.0};
    return sum;
  }
  const double beta = 1.0 - alpha;
  // sin(pi a) = sin(pi (1 - a)), and 1 - a is exact for a >= 1/2: no loss of digits as a -> 1.
  const double prefactor = std::sin(std::numbers::pi * beta) / std::numbers::pi;
  const double low_rate = 1.0 / max_lag;
  const double uc = std::log(low_rate);

  // Trapezoidal nodes u_c + j du, j >= 0: weight prefactor du e^(beta u) (x^-a dx = x^(1-a) du).
  for (int j = 0;; ++j) {
    const double u = uc + j * kLogStep;
    const double rate = std::exp(u);
    if (rate * min_lag > kUpperCut) break;
    sum.rates.push_back(rate);
    sum.weights.push_back(prefactor * kLogStep * std::exp(beta * u));
  }

  // The nodes j < 0, as a discrete measure in t = rate / low_rate in (0, 1): atoms e^(j du) with
  // weights prefactor du e^(beta (u_c + j du)); those below e^-46 are lumped at t = 0 with their
  // geometric sum. Stieltjes' procedure (long double) gives its three-term recurrence; the Gauss
  // rule is the eigen-decomposition of the Jacobi matrix (Golub-Welsch).
  const int atoms = static_cast<int>(std::ceil(kLowTailSpan / kLogStep));
  std::vector<long double> t(static_cast<size_t>(atoms) + 1), w(t.size());
  for (int j = 1; j <= atoms; ++j) {
    const long double u = -static_cast<long double>(j) * kLogStep;
    t[static_cast<size_t>(j - 1)] = std::exp(u);
    w[static_cast<size_t>(j - 1)] = prefactor * kLogStep * std::exp(beta * (uc + u));
  }
  t.back() = 0.0L;
  w.back() = prefactor * kLogStep *
             std::exp(static_cast<long double>(beta) * (uc - (atoms + 1) * kLogStep)) /
             -std::expm1(-static_cast<long double>(beta) * kLogStep);

  const size_t m = t.size();
  std::vector<long double> previous(m, 0.0L), current(m, 1.0L), next(m);
  long double norm_previous = 0.0L, norm_current = 0.0L;
  for (size_t q = 0; q < m; ++q) norm_current += w[q];
  const long double mass = norm_current;
  Eigen::MatrixXd jacobi = Eigen::MatrixXd::Zero(kLowGaussNodes, kLowGaussNodes);
  for (int k = 0; k < kLowGaussNodes; ++k) {
    long double moment = 0.0L;
    for (size_t q = 0; q < m; ++q) moment += w[q] * t[q] * current[q] * current[q];
    const long double a_k = moment / norm_current;
    const long double b_k = k == 0 ? 0.0L : norm_current / norm_previous;
    jacobi(k, k) = static_cast<double>(a_k);
    if (k > 0) jacobi(k, k - 1) = jacobi(k - 1, k) = static_cast<double>(std::sqrt(b_k));
    norm_previous = norm_current;
    norm_current = 0.0L;
    for (size_t q = 0; q < m; ++q) {
      next[q] = (t[q] - a_k) * current[q] - b_k * previous[q];
      norm_current += w[q] * next[q] * next[q];
    }
    std::swap(previous, current);
    std::swap(current, next);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(jacobi);
  for (int k = 0; k < kLowGaussNodes; ++k) {
    const double v = eigen.eigenvectors()(0, k);
    sum.rates.push_back(low_rate * std::max(0.0, eigen.eigenvalues()[k]));
    sum.weights.push_back(static_cast<double>(mass) * v * v);
  }
  return sum;
}

}  // namespace fotune::fde
