// The time-weighted metrics itae and itse of ComputeMetrics (sim/model/simulation.cc) on series
// whose trapezoidal sums are known in closed form. The code applies the trapezoidal rule on the
// grid it is given: sum_k (t_k - t_{k-1}) (g(t_{k-1}) + g(t_k)) / 2 with g = t |S_1| (itae) and
// g = t S_1^2 (itse).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "sim/model/simulation.h"

namespace fotune::model {
namespace {

// S_1 = error(t) on the grid t_k = grid(k), k = 0..N; u = 0, no observer blocks.
GridSeries Series(int N, const std::function<double(int)>& grid,
                  const std::function<double(double)>& error) {
  GridSeries s;
  for (int k = 0; k <= N; ++k) {
    const double t = grid(k);
    s.t.push_back(t);
    s.s1.push_back(error(t));
    s.u.push_back(0.0);
  }
  return s;
}

// Constant S_1 = e: t |e| and t e^2 are linear, so the rule is exact on any grid:
// itae = |e| T^2 / 2, itse = e^2 T^2 / 2.
TEST(Metrics, ItaeAndItseOfAConstantErrorOnAnyGrid) {
  const double T = 2.0, e = -0.7;
  const int N = 200;
  const auto uniform = [&](int k) { return T * k / N; };
  const auto graded = [&](int k) { return T * (double(k) / N) * (double(k) / N); };
  for (const auto& grid :
       {std::function<double(int)>(uniform), std::function<double(int)>(graded)}) {
    const Metrics m = ComputeMetrics(Series(N, grid, [&](double) { return e; }), T);
    EXPECT_NEAR(m.itae, std::abs(e) * T * T / 2.0, 1e-13);
    EXPECT_NEAR(m.itse, e * e * T * T / 2.0, 1e-13);
    EXPECT_NEAR(m.iae, std::abs(e) * T, 1e-13);
    EXPECT_NEAR(m.ise, e * e * T, 1e-13);
  }
}

// S_1 = b t on t_k = k h, T = N h. The trapezoidal sums (not the integrals) are
//   itae: |b| sum_k h/2 (t_{k-1}^2 + t_k^2) = |b| (T^3/3 + T h^2 / 6),
//   itse: b^2 sum_k h/2 (t_{k-1}^3 + t_k^3) = b^2 (T^4/4 + T^2 h^2 / 4)   (sum k^3 = (N(N+1)/2)^2),
// so the h^2 terms tell the trapezoidal rule from the exact integral and from other rules.
TEST(Metrics, ItaeAndItseOfALinearErrorAreTheTrapezoidalSums) {
  const double T = 2.0, b = -1.5;
  const int N = 40;
  const double h = T / N;
  const Metrics m =
      ComputeMetrics(Series(
                         N, [&](int k) { return k * h; }, [&](double t) { return b * t; }),
                     T);
  const double itae = std::abs(b) * (T * T * T / 3.0 + T * h * h / 6.0);
  const double itse = b * b * (T * T * T * T / 4.0 + T * T * h * h / 4.0);
  EXPECT_NEAR(m.itae, itae, 1e-12);
  EXPECT_NEAR(m.itse, itse, 1e-12);
  // The h^2 terms are far above the tolerance: the exact integrals would fail.
  ASSERT_GT(std::abs(b) * T * h * h / 6.0, 1e-5);
  ASSERT_GT(b * b * T * T * h * h / 4.0, 1e-5);
}

}  // namespace
}  // namespace fotune::model
