#include "tuning/scenario_bound.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace fotune::tuning {

namespace {

// ln C(n, i) eps^i (1 - eps)^(n - i).
double LogTerm(long n, long i, double log_p, double log_q) {
  const double ni = static_cast<double>(n), ii = static_cast<double>(i);
  return std::lgamma(ni + 1) - std::lgamma(ii + 1) - std::lgamma(ni - ii + 1) + ii * log_p +
         (ni - ii) * log_q;
}

// Terms below the largest by this much (e^-45 ~ 3e-20) cannot change a double sum.
constexpr double kNegligible = 45.0;

double LogChoose(long n, long k) {
  return std::lgamma(static_cast<double>(n) + 1) - std::lgamma(static_cast<double>(k) + 1) -
         std::lgamma(static_cast<double>(n - k) + 1);
}

void CheckUnit(double value, const char* name) {
  if (!(value > 0 && value < 1)) {
    throw std::invalid_argument(fmt::format("{}: must be in (0, 1), got {}", name, value));
  }
}

void CheckCounts(int coordinates, long violated) {
  if (coordinates < 1) {
    throw std::invalid_argument(
        fmt::format("coordinates: must be >= 1 (decision variables), got {}", coordinates));
  }
  if (violated < 0) {
    throw std::invalid_argument(fmt::format("violated: must be >= 0, got {}", violated));
  }
}

}  // namespace

double LogBinomialCdf(long n, long m, double p) {
  if (m >= n) return 0.0;
  if (p <= 0) return 0.0;
  if (p >= 1) return -INFINITY;
  const double log_p = std::log(p), log_q = std::log1p(-p);
  // The pmf is unimodal with its mode at floor((n + 1) p): the largest term of i <= m is at
  // min(mode, m); sum down from there (and up to m when the mode lies below m) until negligible.
  const long mode = std::min<long>(static_cast<long>(std::floor((n + 1) * p)), n);
  const long peak = std::min(mode, m);
  const double top = LogTerm(n, peak, log_p, log_q);
  double sum = 1.0;
  for (long i = peak - 1; i >= 0; --i) {
    const double t = LogTerm(n, i, log_p, log_q) - top;
    if (t < -kNegligible) break;
    sum += std::exp(t);
  }
  for (long i = peak + 1; i <= m; ++i) {
    const double t = LogTerm(n, i, log_p, log_q) - top;
    if (t < -kNegligible) break;
    sum += std::exp(t);
  }
  return std::min(0.0, top + std::log(sum));
}

double LogScenarioTail(long scenarios, int coordinates, long violated, double epsilon) {
  const long m = violated + coordinates - 1;
  return LogChoose(m, violated) + LogBinomialCdf(scenarios, m, epsilon);
}

long ScenarioCount(double epsilon, double beta, int coordinates, long violated) {
  CheckUnit(epsilon, "epsilon");
  CheckUnit(beta, "beta");
  CheckCounts(coordinates, violated);
  const double log_beta = std::log(beta);
  const auto holds = [&](long n) {
    return LogScenarioTail(n, coordinates, violated, epsilon) <= log_beta;
  };
  constexpr long kMax = 1000000000;
  long lo = violated + coordinates;  // the smallest N the bound is defined for
  if (holds(lo)) return lo;
  long hi = lo;
  while (!holds(hi)) {  // the tail decreases with N: double until it holds
    if (hi >= kMax) {
      throw std::invalid_argument(fmt::format(
          "epsilon, beta: need more than {} scenarios (epsilon {}, beta {})", kMax, epsilon, beta));
    }
    lo = hi;
    hi = std::min(kMax, 2 * hi);
  }
  while (hi - lo > 1) {  // holds(hi), !holds(lo)
    const long mid = lo + (hi - lo) / 2;
    (holds(mid) ? hi : lo) = mid;
  }
  return hi;
}

double ScenarioEpsilon(long scenarios, int coordinates, long violated, double beta) {
  if (scenarios <= 0) {
    throw std::invalid_argument(fmt::format("scenarios: must be >= 1, got {}", scenarios));
  }
  CheckCounts(coordinates, violated);
  if (violated + coordinates > scenarios) {
    throw std::invalid_argument(
        fmt::format("violated: k + d = {} + {} exceeds the {} scenarios (no bound)", violated,
                    coordinates, scenarios));
  }
  CheckUnit(beta, "beta");
  const double log_beta = std::log(beta);
  double lo = 0.0, hi = 1.0;  // tail(lo) > beta >= tail(hi)
  if (LogScenarioTail(scenarios, coordinates, violated, 0.0) <= log_beta) return 0.0;
  for (int it = 0; it < 200 && hi - lo > 1e-15; ++it) {
    const double mid = 0.5 * (lo + hi);
    (LogScenarioTail(scenarios, coordinates, violated, mid) <= log_beta ? hi : lo) = mid;
  }
  return hi;
}

}  // namespace fotune::tuning
