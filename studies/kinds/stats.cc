#include "studies/kinds/stats.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tuning/scenario_bound.h"

namespace fotune::studies {

std::pair<double, double> WilsonInterval(int passed, int total, double z) {
  if (total <= 0) throw std::invalid_argument("WilsonInterval: total must be > 0");
  const double n = total, p = passed / n, z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = z / (1 + z2 / n) * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

namespace {

void CheckOpenUnit(double value, const char* what) {
  if (!(value > 0 && value < 1)) {
    throw std::invalid_argument(std::string(what) + ": must be in (0, 1), got " +
                                std::to_string(value));
  }
}

// The p in [0, 1] where the decreasing `f` crosses `level`, by bisection.
template <typename F>
double Crossing(const F& f, double level) {
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 200 && hi - lo > 1e-15; ++it) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) > level ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double NormalQuantile(double p) {
  CheckOpenUnit(p, "NormalQuantile: p");
  // Phi(z) = erfc(-z / sqrt 2) / 2 increases in z; bisect on [-40, 40] to adjacent doubles.
  double lo = -40.0, hi = 40.0;
  while (true) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

std::pair<double, double> ClopperPearsonInterval(int passed, int total, double confidence) {
  if (total <= 0) throw std::invalid_argument("ClopperPearsonInterval: total must be > 0");
  if (passed < 0 || passed > total) {
    throw std::invalid_argument("ClopperPearsonInterval: passed must be in [0, total]");
  }
  CheckOpenUnit(confidence, "ClopperPearsonInterval: confidence");
  const double tail = (1.0 - confidence) / 2;
  const auto cdf = [total](long m) {
    return [total, m](double p) { return std::exp(tuning::LogBinomialCdf(total, m, p)); };
  };
  const double lo = passed == 0 ? 0.0 : Crossing(cdf(passed - 1), 1.0 - tail);
  const double hi = passed == total ? 1.0 : Crossing(cdf(passed), tail);
  return {lo, hi};
}

int WilsonSamplesFor(double target, double confidence) {
  CheckOpenUnit(target, "WilsonSamplesFor: target");
  CheckOpenUnit(confidence, "WilsonSamplesFor: confidence");
  const double z = NormalQuantile((1.0 + confidence) / 2);
  const auto lower = [z](int n) { return WilsonInterval(n, n, z).first; };
  int n = std::max(1, static_cast<int>(std::ceil(target * z * z / (1.0 - target))));
  while (n > 1 && lower(n - 1) >= target) --n;  // the closed form, then the formula's own rounding
  while (lower(n) < target) ++n;
  return n;
}

int ClopperPearsonSamplesFor(double target, double confidence) {
  CheckOpenUnit(target, "ClopperPearsonSamplesFor: target");
  CheckOpenUnit(confidence, "ClopperPearsonSamplesFor: confidence");
  const double tail = (1.0 - confidence) / 2;
  const auto lower = [tail](int n) { return std::pow(tail, 1.0 / n); };
  int n = std::max(1, static_cast<int>(std::ceil(std::log(tail) / std::log(target))));
  while (n > 1 && lower(n - 1) >= target) --n;
  while (lower(n) < target) ++n;
  return n;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double at = q * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - lo) * (v[hi] - v[lo]);
}

nlohmann::json Spread(const std::vector<double>& v) {
  if (v.empty()) return nlohmann::json(nullptr);
  double mean = 0;
  for (double x : v) mean += x;
  mean /= v.size();
  double var = 0;
  for (double x : v) var += (x - mean) * (x - mean);
  return {{"count", v.size()},
          {"min", Quantile(v, 0)},
          {"q05", Quantile(v, 0.05)},
          {"q25", Quantile(v, 0.25)},
          {"median", Quantile(v, 0.5)},
          {"q75", Quantile(v, 0.75)},
          {"q95", Quantile(v, 0.95)},
          {"max", Quantile(v, 1)},
          {"mean", mean},
          {"std", v.size() > 1 ? std::sqrt(var / (v.size() - 1)) : 0.0}};
}

}  // namespace fotune::studies
