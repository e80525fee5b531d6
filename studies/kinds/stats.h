// Statistics of study results: quantiles, spreads and the Wilson interval of a yield. Pure
// functions, safe from any thread.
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

}  // namespace fotune::studies
