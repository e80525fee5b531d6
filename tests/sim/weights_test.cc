#include "sim/fde/weights.h"

#include <gtest/gtest.h>
#include <quadmath.h>

#include <cmath>
#include <vector>

namespace fotune::fde {
namespace {

// The naive formulas in 113-bit arithmetic: even after losing ~10 digits to cancellation at
// k = 1e5 they keep ~24, far beyond double.
__float128 Pow(double base, __float128 e) { return powq(static_cast<__float128>(base), e); }

double NaiveRectangle(double alpha, int k) {
  const __float128 a = alpha;
  return static_cast<double>((Pow(k + 1, a) - Pow(k, a)) / tgammaq(a + 1));
}
double NaiveTrapezoid(double alpha, int k) {
  const __float128 p = static_cast<__float128>(alpha) + 1;
  if (k == 0) return static_cast<double>(1 / tgammaq(p + 1));
  return static_cast<double>((Pow(k + 1, p) - 2 * Pow(k, p) + Pow(k - 1, p)) / tgammaq(p + 1));
}
double NaiveStart(double alpha, int n) {
  const __float128 a = alpha, p = a + 1;
  return static_cast<double>((Pow(n - 1, p) - Pow(n, a) * (n - a - 1)) / tgammaq(p + 1));
}

const std::vector<double> kAlphas = {0.1, 0.3, 0.5, 0.8, 0.98, 1.0};
const std::vector<int> kIndices = {1, 2, 3, 4, 5, 7, 10, 33, 100, 1000, 4000, 40000, 100000};

TEST(Weights, MatchHighPrecisionReference) {
  for (double alpha : kAlphas) {
    const auto b = RectangleWeights(alpha, 100001);
    const auto a = TrapezoidalWeights(alpha, 100001);
    const auto at = TrapezoidalStartWeights(alpha, 100001);
    EXPECT_NEAR(a[0], NaiveTrapezoid(alpha, 0), 1e-15 * a[0]);  // 1/Gamma(a+2): tgamma's ulps
    for (int k : kIndices) {
      SCOPED_TRACE(testing::Message() << "alpha = " << alpha << ", k = " << k);
      const double rb = NaiveRectangle(alpha, k), ra = NaiveTrapezoid(alpha, k);
      const double rat = NaiveStart(alpha, k);
      EXPECT_NEAR(b[k], rb, 1e-14 * std::abs(rb));
      // a=1: a_k is exactly 1 for k >= 1, an exact zero second difference otherwise never occurs.
      EXPECT_NEAR(a[k], ra, 1e-14 * std::abs(ra));
      EXPECT_NEAR(at[k], rat, 1e-14 * std::abs(rat));
    }
  }
}

TEST(Weights, NaiveDoubleFormulaWouldLoseDigits) {
  // Documents why the series forms exist: the naive second difference at k = 4e4 in double.
  const double alpha = 0.5, p = 1.5;
  const int k = 40000;
  const double naive =
      (std::pow(k + 1.0, p) - 2 * std::pow(k, p) + std::pow(k - 1.0, p)) / std::tgamma(p + 1);
  const double reference = NaiveTrapezoid(alpha, k);
  EXPECT_GT(std::abs(naive - reference), 1e-9 * reference);
  EXPECT_NEAR(TrapezoidalWeights(alpha, k + 1)[k], reference, 1e-14 * reference);
}

TEST(Weights, ReduceToClassicalRulesAtAlphaOne) {
  const auto b = RectangleWeights(1.0, 50);
  const auto a = TrapezoidalWeights(1.0, 50);
  const auto at = TrapezoidalStartWeights(1.0, 50);
  EXPECT_DOUBLE_EQ(a[0], 0.5);
  for (int k = 0; k < 50; ++k) EXPECT_DOUBLE_EQ(b[k], 1.0) << k;
  for (int k = 1; k < 50; ++k) {
    EXPECT_DOUBLE_EQ(a[k], 1.0) << k;
    EXPECT_DOUBLE_EQ(at[k], 0.5) << k;
  }
}

TEST(Weights, IntegrateConstantsExactly) {
  // Both rules integrate f = 1 exactly: sum of the weights is n^a / Gamma(a+1).
  for (double alpha : kAlphas) {
    const int count = 5001;
    const auto b = RectangleWeights(alpha, count);
    const auto a = TrapezoidalWeights(alpha, count);
    const auto at = TrapezoidalStartWeights(alpha, count);
    long double sum_b = 0, sum_a = 0;
    for (int n = 1; n < count; ++n) {
      sum_b += b[n - 1];
      sum_a += a[n - 1];  // sum_{j=1}^{n} a_{n-j} = a_0 + ... + a_{n-1}
      const double exact = std::pow(n, alpha) / std::tgamma(alpha + 1);
      if (n % 97 == 0 || n < 10) {
        EXPECT_NEAR(static_cast<double>(sum_b), exact, 1e-13 * exact) << alpha << " " << n;
        EXPECT_NEAR(static_cast<double>(sum_a) + at[n], exact, 1e-13 * exact) << alpha << " " << n;
      }
    }
  }
}

TEST(Weights, IntegrateLinearFunctionsExactly) {
  // The trapezoidal rule is exact for f(s) = s: h^a (at_n * 0 + sum_j a_{n-j} j) = n^(a+1)/G(a+2).
  for (double alpha : kAlphas) {
    const int n = 777;
    const auto a = TrapezoidalWeights(alpha, n + 1);
    long double sum = 0;
    for (int j = 1; j <= n; ++j) sum += a[n - j] * static_cast<long double>(j);
    const double exact = std::pow(n, alpha + 1) / std::tgamma(alpha + 2);
    EXPECT_NEAR(static_cast<double>(sum), exact, 1e-13 * exact) << alpha;
  }
}

}  // namespace
}  // namespace fotune::fde
