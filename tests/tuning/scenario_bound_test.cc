// The scenario bound (tuning/scenario_bound.h): the published sample sizes, the inverse's round
// trip, stability up to N = 1e6 and the argument checks.
#include "tuning/scenario_bound.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace fotune::tuning {
namespace {

// Campi and Garatti's exact bound with k = 0 is sum_{i=0}^{d-1} C(N, i) eps^i (1 - eps)^(N - i)
// (d terms): N = 839 for d = 16 and 932 for d = 19 at eps 0.05, beta 1e-6. (The sum with d + 1
// terms would give 870 and 962, with d - 1 terms 807 and 901.)
TEST(ScenarioBound, PublishedSampleSizes) {
  EXPECT_EQ(ScenarioCount(0.05, 1e-6, 16), 839);
  EXPECT_EQ(ScenarioCount(0.05, 1e-6, 19), 932);
  EXPECT_EQ(ScenarioCount(0.05, 1e-6, 1), 270);  // (1 - eps)^N <= beta: ceil(ln beta / ln 0.95)
}

TEST(ScenarioBound, TailMatchesDirectSum) {
  // d = 2, k = 1, N = 20, eps = 0.1: C(2, 1) (q^20 + 20 p q^19 + 190 p^2 q^18).
  const double p = 0.1, q = 0.9;
  const double direct =
      2 * (std::pow(q, 20) + 20 * p * std::pow(q, 19) + 190 * p * p * std::pow(q, 18));
  EXPECT_NEAR(std::exp(LogScenarioTail(20, 2, 1, 0.1)), direct, 1e-14 * direct);  // lgamma rounding
  EXPECT_NEAR(std::exp(LogBinomialCdf(10, 0, 0.5)), std::pow(0.5, 10), 1e-18);
  EXPECT_EQ(LogBinomialCdf(10, 10, 0.3), 0.0);
}

TEST(ScenarioBound, InverseRoundTrips) {
  for (const int d : {1, 5, 16, 19}) {
    for (const double eps : {0.2, 0.05, 0.01}) {
      for (const long k : {0L, 3L}) {
        const long n = ScenarioCount(eps, 1e-6, d, k);
        EXPECT_LE(ScenarioEpsilon(n, d, k, 1e-6), eps) << d << " " << eps << " " << k;
        EXPECT_GT(ScenarioEpsilon(n - 1, d, k, 1e-6), eps) << d << " " << eps << " " << k;
      }
    }
  }
}

TEST(ScenarioBound, LargeScenarioCountsAreStable) {
  // Reference values: the full sum over every term in Python (math.lgamma), bisected.
  const double eps = ScenarioEpsilon(1000000, 19, 0, 1e-6);
  EXPECT_NEAR(eps, 4.72950652037e-05, 1e-15);
  EXPECT_LE(ScenarioCount(eps * 1.0001, 1e-6, 19), 1000000);
  EXPECT_GT(ScenarioCount(eps * 0.9999, 1e-6, 19), 1000000);
  // Many violated scenarios: the sum runs over thousands of terms.
  const double many = ScenarioEpsilon(1000000, 19, 5000, 1e-6);
  EXPECT_NEAR(many, 0.00623048579797, 1e-13);
  EXPECT_LT(ScenarioEpsilon(1000000, 19, 4000, 1e-6), many);
}

TEST(ScenarioBound, EpsilonOfThePaperRobustTuning) {
  // 32 drawn scenarios, 19 coordinates, none violated: far from a useful bound.
  const double eps = ScenarioEpsilon(32, 19, 0, 1e-6);
  EXPECT_NEAR(eps, 0.898295203901, 1e-11);
  EXPECT_LT(ScenarioEpsilon(932, 19, 0, 1e-6), 0.05);
  EXPECT_GE(ScenarioEpsilon(931, 19, 0, 1e-6), 0.05);
}

std::string ErrorOf(const auto& call) {
  try {
    call();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

TEST(ScenarioBound, BadArgumentsNameTheArgument) {
  EXPECT_EQ(ErrorOf([] { ScenarioCount(0.0, 1e-6, 3); }).rfind("epsilon:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioCount(1.0, 1e-6, 3); }).rfind("epsilon:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioCount(0.1, 0.0, 3); }).rfind("beta:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioCount(0.1, 1.5, 3); }).rfind("beta:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioCount(0.1, 1e-6, 0); }).rfind("coordinates:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioCount(0.1, 1e-6, 3, -1); }).rfind("violated:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioEpsilon(0, 3, 0, 1e-6); }).rfind("scenarios:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioEpsilon(10, 0, 0, 1e-6); }).rfind("coordinates:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioEpsilon(10, 3, -2, 1e-6); }).rfind("violated:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioEpsilon(10, 8, 3, 1e-6); }).rfind("violated:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioEpsilon(10, 3, 0, 1.0); }).rfind("beta:", 0), 0u);
  EXPECT_EQ(ErrorOf([] { ScenarioEpsilon(10, 3, 0, NAN); }).rfind("beta:", 0), 0u);
  EXPECT_EQ(ScenarioEpsilon(10, 8, 2, 0.5) > 0, true);  // k + d = N is allowed
}

}  // namespace
}  // namespace fotune::tuning
