// Statistics of study results: quantiles, spreads and the Wilson and Clopper-Pearson intervals
// of a yield. Pure functions, safe from any thread.
#pragma once

#include <nlohmann/json.hpp>
#include <utility>
#include <vector>

namespace fotune::studies {

// The q-quantile (0 <= q <= 1) of `values` by linear interpolation between order statistics
// (type 7: at position q (n - 1) of the sorted values); NaN when `values` is empty.
double Quantile(std::vector<double> values, double q);

// {count, min, q05, q25, median, q75, q95, max, mean, std (sample, n - 1; 0 for one value)} of
// `values`, or null when empty.
nlohmann::json Spread(const std::vector<double>& values);

// The 95% Wilson score interval of a proportion passed/total (total > 0, else
// std::invalid_argument), clipped to [0, 1]; z is the normal quantile (default 97.5%).
std::pair<double, double> WilsonInterval(int passed, int total, double z = 1.959963984540054);

// The standard normal quantile Phi^-1(p), 0 < p < 1 (bisection on std::erfc to the last bits):
// NormalQuantile(0.975) = 1.95996398454005. Throws std::invalid_argument outside (0, 1).
double NormalQuantile(double p);

// The Clopper-Pearson ("exact") interval of passed/total at `confidence` (0 < c < 1): the lower
// end solves P(X >= passed) = (1 - c) / 2 with X ~ Binomial(total, p) (0 when passed = 0), the
// upper P(X <= passed) = (1 - c) / 2 (1 when passed = total); each by bisection on the binomial
// tail (tuning/scenario_bound.h, log space) to 1e-15. Throws std::invalid_argument for total <= 0,
// passed outside [0, total] or confidence outside (0, 1).
std::pair<double, double> ClopperPearsonInterval(int passed, int total, double confidence = 0.95);

// The fewest samples that, all passing, give a lower bound >= target (0 < target < 1) at
// `confidence`: Wilson's n / (n + z^2) with z = NormalQuantile((1 + c) / 2), checked with
// WilsonInterval itself (381 for 0.99 at 95%), and Clopper-Pearson's ((1 - c) / 2)^(1/n) (368 for
// 0.99 at 95%). Throws std::invalid_argument outside (0, 1).
int WilsonSamplesFor(double target, double confidence = 0.95);
int ClopperPearsonSamplesFor(double target, double confidence = 0.95);

}  // namespace fotune::studies
