#include "sim/fde/exponential_sum.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "sim/fde/direct_history.h"
#include "sim/fde/soe_history.h"
#include "sim/fde/weights.h"

namespace fotune::fde {
namespace {

// max |sum(s) / g(s) - 1| on a dense geometric grid of [min_lag, max_lag], against g in long
// double. The error oscillates with period 0.33 in log s; 40 points per period find its peaks.
double MaxRelativeError(const ExponentialSum& sum, double alpha) {
  const double span = std::log(sum.max_lag / sum.min_lag);
  const int points = static_cast<int>(span / 0.33 * 40) + 2;
  long double worst = 0.0L;
  for (int q = 0; q <= points; ++q) {
    const long double s = sum.min_lag * std::exp(span * q / points);
    long double approx = 0.0L;
    for (int i = 0; i < sum.size(); ++i) {
      approx += static_cast<long double>(sum.weights[static_cast<size_t>(i)]) *
                std::exp(-static_cast<long double>(sum.rates[static_cast<size_t>(i)]) * s);
    }
    const long double exact = std::pow(s, static_cast<long double>(alpha) - 1.0L) /
                              std::tgamma(static_cast<long double>(alpha));
    worst = std::max(worst, std::abs(approx / exact - 1.0L));
  }
  return static_cast<double>(worst);
}

struct Range {
  double min_lag, max_lag;
};

TEST(CaputoKernelExponentialSum, RelativeErrorWithinTheStatedBound) {
  // Near 1, sin(pi a) must not lose digits (it is formed as sin(pi (1 - a))).
  for (double alpha : {0.001, 0.01, 0.1, 0.3, 0.5, 0.75, 0.9, 0.98, 0.999, 0.99999, 0.999999,
                       1 - 1e-9, 1 - 1e-12, 1.0}) {
    for (const Range r :
         {Range{15, 1025}, Range{15, 20001}, Range{15, 131073}, Range{1, 50}, Range{0.5, 4e5}}) {
      SCOPED_TRACE(testing::Message()
                   << "alpha " << alpha << " on [" << r.min_lag << ", " << r.max_lag << "]");
      const ExponentialSum sum = CaputoKernelExponentialSum(alpha, r.min_lag, r.max_lag);
      EXPECT_LE(MaxRelativeError(sum, alpha), ExponentialSum::kRelativeErrorBound);
      for (int i = 0; i < sum.size(); ++i) {
        EXPECT_GE(sum.rates[static_cast<size_t>(i)], 0.0);
        EXPECT_GT(sum.weights[static_cast<size_t>(i)], 0.0);
      }
    }
  }
}

TEST(CaputoKernelExponentialSum, TermCountGrowsWithTheLogOfTheRange) {
  // One trapezoidal node per 0.33 of log(max_lag / min_lag) plus 5 Gauss nodes, about.
  for (double alpha : {0.3, 0.98}) {
    const int small = CaputoKernelExponentialSum(alpha, 15, 1025).size();
    const int paper = CaputoKernelExponentialSum(alpha, 15, 20001).size();
    const int large = CaputoKernelExponentialSum(alpha, 15, 131073).size();
    EXPECT_LE(paper, 40);
    EXPECT_LE(large, 46);
    EXPECT_NEAR(large - small, std::log(128.0) / 0.33, 1.0);
    EXPECT_LT(small, paper);
  }
  EXPECT_EQ(CaputoKernelExponentialSum(1.0, 15, 20001).size(), 1);
}

TEST(CaputoKernelExponentialSum, RejectsBadArguments) {
  EXPECT_THROW(CaputoKernelExponentialSum(0.0, 1, 10), std::invalid_argument);
  EXPECT_THROW(CaputoKernelExponentialSum(1.5, 1, 10), std::invalid_argument);
  EXPECT_THROW(CaputoKernelExponentialSum(0.5, 0, 10), std::invalid_argument);
  EXPECT_THROW(CaputoKernelExponentialSum(0.5, 10, 10), std::invalid_argument);
}

// The lagged rectangle and trapezoidal kernels of the solvers, lags 0..N.
std::vector<double> BoxKernel(double alpha, int num_steps) {
  const std::vector<double> b = RectangleWeights(alpha, num_steps + 1);
  std::vector<double> w(static_cast<size_t>(num_steps) + 1, 0.0);
  for (int m = 1; m <= num_steps; ++m) w[static_cast<size_t>(m)] = b[static_cast<size_t>(m - 1)];
  return w;
}

// C_soe against C_direct at every n: within 3e-12 sum_m w_m |f_{n-m}| (the far weights' error)
// plus rounding.
void ExpectSoeMatchesDirect(double alpha, int num_steps, int dim) {
  SCOPED_TRACE(testing::Message() << "alpha " << alpha << " N " << num_steps);
  std::vector<std::vector<double>> kernels = {BoxKernel(alpha, num_steps),
                                              TrapezoidalWeights(alpha, num_steps + 1)};
  const KernelOrigin origin{alpha, {KernelBasis::kBox, KernelBasis::kHat}};
  DirectHistory direct(kernels, num_steps, dim);
  SoeHistory soe(kernels, num_steps, dim, origin);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<std::vector<double>> pushed;
  std::vector<double> a(static_cast<size_t>(dim)), b(a);
  double worst = 0.0;  // error / bound
  for (int n = 1; n <= num_steps; ++n) {
    std::vector<double> f(static_cast<size_t>(dim));
    for (int c = 0; c < dim; ++c) f[static_cast<size_t>(c)] = std::sin(0.01 * n * (c + 1)) + u(rng);
    direct.Push(f.data());
    soe.Push(f.data());
    pushed.push_back(f);
    for (int k = 0; k < 2; ++k) {
      direct.Sum(k, a.data());
      soe.Sum(k, b.data());
      for (int c = 0; c < dim; ++c) {
        double magnitude = 0.0;
        for (int j = 0; j < n; ++j) {
          magnitude += kernels[static_cast<size_t>(k)][static_cast<size_t>(n - j)] *
                       std::abs(pushed[static_cast<size_t>(j)][static_cast<size_t>(c)]);
        }
        const double bound = ExponentialSum::kRelativeErrorBound * magnitude + 1e-15 * magnitude;
        worst = std::max(worst,
                         std::abs(a[static_cast<size_t>(c)] - b[static_cast<size_t>(c)]) / bound);
      }
    }
  }
  EXPECT_LE(worst, 1.0);
}

TEST(SoeHistory, MatchesTheDirectSumWithinTheKernelBound) {
  for (double alpha : {0.2, 0.6, 0.98, 1.0}) ExpectSoeMatchesDirect(alpha, 2500, 3);
}

// One impulse f = 1 at step j0: C_n = w_{n-j0}, so every weight the history uses is seen alone.
// Near lags (< 16) must be exact; far lags within the kernel bound, relative to the weight.
TEST(SoeHistory, EveryWeightSeenThroughAnImpulse) {
  for (double alpha : {0.001, 0.3, 0.7, 0.98, 0.999999, 1.0}) {
    for (int steps : {15, 16, 17, 3000}) {
      SCOPED_TRACE(testing::Message() << "alpha " << alpha << " N " << steps);
      std::vector<std::vector<double>> kernels = {BoxKernel(alpha, steps),
                                                  TrapezoidalWeights(alpha, steps + 1)};
      const KernelOrigin origin{alpha, {KernelBasis::kBox, KernelBasis::kHat}};
      for (int j0 : {0, 5}) {
        SoeHistory soe(kernels, steps, 1, origin);
        double near = 0.0, far = 0.0;
        for (int n = 1; n <= steps; ++n) {
          const double f = n - 1 == j0 ? 1.0 : 0.0;
          soe.Push(&f);
          if (n <= j0) continue;
          for (int k = 0; k < 2; ++k) {
            double c = 0.0;
            soe.Sum(k, &c);
            const double w = kernels[static_cast<size_t>(k)][static_cast<size_t>(n - j0)];
            const double error = std::abs(c - w) / w;
            (n - j0 < kSoeNearLags ? near : far) =
                std::max(n - j0 < kSoeNearLags ? near : far, error);
          }
        }
        EXPECT_EQ(near, 0.0);
        // The bound on g plus a few roundings of the mode recursion over up to 3000 steps.
        EXPECT_LE(far, ExponentialSum::kRelativeErrorBound + 1e-13);
      }
    }
  }
}

TEST(SoeHistory, ShortRunsAroundTheNearWindow) {
  // Fewer steps than, exactly, and just over the near lags: no modes, the first mode step.
  for (int steps : {1, kSoeNearLags - 1, kSoeNearLags, kSoeNearLags + 1, 40}) {
    ExpectSoeMatchesDirect(0.5, steps, 2);
  }
}

TEST(SoeHistory, ResetStartsAfresh) {
  const int steps = 300;
  std::vector<std::vector<double>> kernels = {TrapezoidalWeights(0.4, steps + 1)};
  const KernelOrigin origin{0.4, {KernelBasis::kHat}};
  SoeHistory soe(kernels, steps, 1, origin);
  EXPECT_GT(soe.num_modes(), 10);
  std::vector<double> first, second;
  for (std::vector<double>* run : {&first, &second}) {
    soe.Reset();
    for (int n = 0; n < steps; ++n) {
      const double f = std::cos(0.1 * n);
      soe.Push(&f);
      double h = 0.0;
      soe.Sum(0, &h);
      run->push_back(h);
    }
  }
  EXPECT_EQ(first, second);
}

TEST(SoeHistory, NeedsTheKernelsOrigin) {
  std::vector<std::vector<double>> kernels = {TrapezoidalWeights(0.4, 101)};
  EXPECT_THROW(MakeHistory(HistoryAlgorithm::kSumOfExponentials, kernels, 100, 1),
               std::invalid_argument);
  const KernelOrigin two{0.4, {KernelBasis::kHat, KernelBasis::kBox}};
  EXPECT_THROW(MakeHistory(HistoryAlgorithm::kSumOfExponentials, kernels, 100, 1, &two),
               std::invalid_argument);
  // An origin that does not describe the kernels: another alpha, or the other basis.
  const KernelOrigin other_alpha{0.5, {KernelBasis::kHat}};
  EXPECT_THROW(MakeHistory(HistoryAlgorithm::kSumOfExponentials, kernels, 100, 1, &other_alpha),
               std::invalid_argument);
  const KernelOrigin other_basis{0.4, {KernelBasis::kBox}};
  EXPECT_THROW(MakeHistory(HistoryAlgorithm::kSumOfExponentials, kernels, 100, 1, &other_basis),
               std::invalid_argument);
  const KernelOrigin right{0.4, {KernelBasis::kHat}};
  EXPECT_NO_THROW(MakeHistory(HistoryAlgorithm::kSumOfExponentials, kernels, 100, 1, &right));
}

}  // namespace
}  // namespace fotune::fde
