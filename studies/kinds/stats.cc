#include "studies/kinds/stats.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace fotune::studies {

std::pair<double, double> WilsonInterval(int passed, int total, double z) {
  if (total <= 0) throw std::invalid_argument("WilsonInterval: total must be > 0");
  const double n = total, p = passed / n, z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = z / (1 + z2 / n) * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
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
