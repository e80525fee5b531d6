#include "tuning/conditions.h"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/model/gains.h"

namespace fotune::tuning {
namespace {

using Complex = std::complex<double>;

// A valid gain set of order n (values of the paper's pattern; tests overwrite what they need).
model::GainSet MakeGains(int n) {
  const size_t nn = static_cast<size_t>(n);
  model::GainSet g;
  g.c.assign(nn, 2.0);
  g.a.assign(nn, 2.0);
  g.r.assign(nn, 1.0);
  g.zeta.assign(nn - 1, 1.0 / 15.0);
  g.zeta1.assign(nn - 1, 1.0);
  g.zetab1.assign(nn - 1, 1.0);
  g.eta.assign(nn, 0.001);
  g.etab.assign(nn, 1.0);
  g.b01 = 20.0;
  g.b02 = 0.25;
  g.b1.assign(nn, 20.0);
  g.b2.assign(nn, 1.0 / 6.0);
  g.b3.assign(nn, 1.0 / 20.0);
  g.b4.assign(nn, 1.0);
  g.b15 = 3.0;
  g.b16 = 2.0;
  return g;
}

// Coefficients r_1..r_n of prod_k (s - p_k) = s^n + r_1 s^(n-1) + ... + r_n. The poles must come
// in conjugate pairs; the imaginary parts of the result are dropped.
std::vector<double> PolyFromPoles(const std::vector<Complex>& poles) {
  std::vector<Complex> c = {1.0};  // c[k] multiplies s^(deg-k)
  for (const Complex& p : poles) {
    std::vector<Complex> next(c.size() + 1, 0.0);
    for (size_t k = 0; k < c.size(); ++k) {
      next[k] += c[k];
      next[k + 1] -= p * c[k];
    }
    c = next;
  }
  std::vector<double> r;
  for (size_t k = 1; k < c.size(); ++k) r.push_back(c[k].real());
  return r;
}

double MaxRealPart(const Eigen::MatrixXd& A) {
  return Eigen::EigenSolver<Eigen::MatrixXd>(A, false).eigenvalues().real().maxCoeff();
}

Eigen::MatrixXd RandomSpd(int n, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::MatrixXd M(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) M(i, j) = normal(rng);
  }
  std::uniform_real_distribution<double> shift(0.01, 1.0);
  Eigen::MatrixXd Q = M * M.transpose() + shift(rng) * Eigen::MatrixXd::Identity(n, n);
  return 0.5 * (Q + Q.transpose());
}

double LogUniform(double lo, double hi, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  return std::exp(u(rng));
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no exception>";
}

// ---------------------------------------------------------------------------------------------
// The observer matrix and the Hurwitz decision.

TEST(ObserverMatrix, HasTheLayoutOfModelSection6) {
  const Eigen::MatrixXd A = ObserverMatrix({5.0, 30.0, 60.0});
  Eigen::MatrixXd expected(3, 3);
  expected << -5, 1, 0,  //
      -30, 0, 1,         //
      -60, 0, 0;
  EXPECT_EQ(A, expected);
  EXPECT_THROW(ObserverMatrix({}), std::invalid_argument);
}

// det(sI - A(r)) = s^n + r_1 s^(n-1) + ... + r_n, checked at random complex s, n = 2..6.
TEST(ObserverMatrix, CharacteristicPolynomialHasCoefficientsR) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> coef(-10.0, 10.0), pt(-3.0, 3.0);
  for (int n = 2; n <= 6; ++n) {
    for (int trial = 0; trial < 50; ++trial) {
      std::vector<double> r(static_cast<size_t>(n));
      for (double& v : r) v = coef(rng);
      const Eigen::MatrixXcd A = ObserverMatrix(r).cast<Complex>();
      for (int k = 0; k < 4; ++k) {
        const Complex s(pt(rng), pt(rng));
        Complex p = 1.0;
        for (double v : r) p = p * s + v;  // Horner
        const Complex det = (s * Eigen::MatrixXcd::Identity(n, n) - A).partialPivLu().determinant();
        EXPECT_LT(std::abs(det - p), 1e-10 * (1.0 + std::abs(p)))
            << "n = " << n << ", trial " << trial << ", s = " << s;
      }
    }
  }
}

// n = 3: the decision equals Routh-Hurwitz (r1 > 0, r3 > 0, r1 r2 > r3) on random and borderline
// r, and away from the border it equals the sign of the largest eigenvalue real part.
TEST(Hurwitz, MatchesRouthHurwitzForOrderThree) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 10.0), rel(-1e-6, 1e-6);
  std::vector<std::vector<double>> cases;
  for (int i = 0; i < 3000; ++i) cases.push_back({u(rng), u(rng), u(rng)});
  for (int i = 0; i < 500; ++i) {  // borderline: r3 at, just below and just above r1 r2
    const double r1 = std::abs(u(rng)) + 0.1, r2 = std::abs(u(rng)) + 0.1, prod = r1 * r2;
    cases.push_back({r1, r2, prod});
    cases.push_back({r1, r2, std::nextafter(prod, 0.0)});
    cases.push_back({r1, r2, std::nextafter(prod, 1e300)});
    cases.push_back({r1, r2, prod * (1.0 + rel(rng))});
    cases.push_back({r1, r2, prod * (1.0 - 1e-9)});
    cases.push_back({r1, r2, prod * (1.0 + 1e-9)});
  }
  const double tiny = std::numeric_limits<double>::min();
  for (const std::vector<double>& r : std::vector<std::vector<double>>{{0, 1, 0.5},
                                                                       {1, 1, 0},
                                                                       {1, 0, 0.5},
                                                                       {-tiny, 1, 0.5},
                                                                       {1, 1, -tiny},
                                                                       {1, 1, tiny},
                                                                       {-1, -1, -1},
                                                                       {1, 1, 1},
                                                                       {2, 1, 1}}) {
    cases.push_back(r);
  }
  model::GainSet g = MakeGains(3);
  int hurwitz_count = 0, eig_checked = 0;
  for (const std::vector<double>& r : cases) {
    const bool routh = r[0] > 0.0 && r[2] > 0.0 && r[0] * r[1] > r[2];
    ASSERT_EQ(IsHurwitzPolynomial(r), routh) << fmt::format("r = {}", fmt::join(r, ", "));
    g.r = r;
    const ConditionReport rep = CheckConditions(g, Eigen::MatrixXd::Identity(3, 3));
    ASSERT_EQ(rep.hurwitz, routh) << fmt::format("r = {}", fmt::join(r, ", "));
    if (!routh) {
      EXPECT_FALSE(rep.all_hold);
      EXPECT_TRUE(std::isnan(rep.norm_P) && std::isnan(rep.H) && std::isnan(rep.bb[0]));
    }
    hurwitz_count += routh;
    const double max_re = MaxRealPart(ObserverMatrix(r));
    if (std::abs(max_re) > 1e-12) {
      ++eig_checked;
      EXPECT_EQ(max_re < 0.0, routh)
          << fmt::format("r = {}, max Re = {}", fmt::join(r, ", "), max_re);
    }
  }
  // Both verdicts are well represented, and most cases are checked against eigenvalues too.
  EXPECT_GT(hurwitz_count, 1000);
  EXPECT_GT(static_cast<int>(cases.size()) - hurwitz_count, 1000);
  EXPECT_GT(eig_checked, 4000);
}

// n = 2..8: r built from known poles, so the right answer is known by construction.
TEST(Hurwitz, MatchesKnownPolesForHigherOrders) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> re(0.05, 4.0), im(0.0, 3.0), coin(0.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const int n = 2 + trial % 7;
    std::vector<Complex> poles;
    while (static_cast<int>(poles.size()) < n) {
      if (static_cast<int>(poles.size()) + 2 <= n && coin(rng) < 0.5) {
        const Complex p(-re(rng), im(rng));
        poles.push_back(p);
        poles.push_back(std::conj(p));
      } else {
        poles.push_back(-re(rng));
      }
    }
    const bool stable = coin(rng) < 0.5;
    if (!stable) {  // mirror the first pole (and its conjugate) into the right half-plane
      if (poles[0].imag() != 0.0) poles[1] = -poles[1];
      poles[0] = -poles[0];
    }
    const std::vector<double> r = PolyFromPoles(poles);
    ASSERT_EQ(IsHurwitzPolynomial(r), stable) << "n = " << n << ", trial " << trial;
    EXPECT_EQ(MaxRealPart(ObserverMatrix(r)) < 0.0, stable);
  }
  EXPECT_FALSE(IsHurwitzPolynomial({}));
  EXPECT_FALSE(IsHurwitzPolynomial({1.0, std::numeric_limits<double>::quiet_NaN()}));
  EXPECT_FALSE(IsHurwitzPolynomial({1.0, std::numeric_limits<double>::infinity()}));
  EXPECT_TRUE(IsHurwitzPolynomial({2.0}));
}

// ---------------------------------------------------------------------------------------------
// The Lyapunov solver.

TEST(SolveLyapunov, SmallResidualAndSpdOnRandomHurwitzMatrices) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> margin(0.05, 2.0);
  double worst = 0.0;
  for (int n = 2; n <= 8; ++n) {
    for (int trial = 0; trial < 40; ++trial) {
      Eigen::MatrixXd M(n, n);
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) M(i, j) = normal(rng);
      }
      const Eigen::MatrixXd A =
          M - (MaxRealPart(M) + margin(rng)) * Eigen::MatrixXd::Identity(n, n);
      ASSERT_LT(MaxRealPart(A), 0.0);
      const Eigen::MatrixXd Q = RandomSpd(n, rng);
      const Eigen::MatrixXd P = SolveLyapunov(A, Q);
      const double res = (A.transpose() * P + P * A + Q).norm() / Q.norm();
      worst = std::max(worst, res);
      EXPECT_LT(res, 1e-10) << "n = " << n << ", trial " << trial;
      EXPECT_EQ(P, P.transpose());
      EXPECT_EQ(Eigen::LLT<Eigen::MatrixXd>(P).info(), Eigen::Success) << "P not SPD";
    }
  }
  std::cout << "worst relative Lyapunov residual over random Hurwitz A: " << worst << "\n";
  ::testing::Test::RecordProperty("worst_residual", fmt::format("{:.3g}", worst));
}

TEST(SolveLyapunov, SolvesNonSymmetricRightHandSides) {
  std::mt19937_64 rng(8);
  std::normal_distribution<double> normal;
  const int n = 4;
  Eigen::MatrixXd A(n, n), Q(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) A(i, j) = normal(rng), Q(i, j) = normal(rng);
  }
  A -= (MaxRealPart(A) + 0.5) * Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd P = SolveLyapunov(A, Q);
  EXPECT_LT((A.transpose() * P + P * A + Q).norm() / Q.norm(), 1e-12);
}

TEST(SolveLyapunov, RejectsBadSizesAndSingularSystems) {
  const Eigen::MatrixXd I2 = Eigen::MatrixXd::Identity(2, 2);
  EXPECT_THROW(SolveLyapunov(Eigen::MatrixXd::Zero(2, 3), I2), std::invalid_argument);
  EXPECT_THROW(SolveLyapunov(I2, Eigen::MatrixXd::Identity(3, 3)), std::invalid_argument);
  Eigen::MatrixXd A(2, 2);
  A << 1, 0, 0, -1;  // eigenvalues 1 and -1 sum to zero
  EXPECT_NE(ErrorOf([&] { SolveLyapunov(A, I2); }).find("no unique solution"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// The bound of docs/model.md section 7: every ab_i > 0 implies H < b02/n - 4(n-1) b02.

TEST(Conditions, HBoundHoldsOverRandomDrawsWithPositiveAb) {
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> pole(0.1, 5.0), coin(0.0, 1.0);
  int draws = 0;
  double closest = std::numeric_limits<double>::infinity();  // smallest (bound - H) / |bound|
  for (int trial = 0; trial < 5000; ++trial) {
    const int n = 2 + trial % 5;
    const size_t nn = static_cast<size_t>(n);
    model::GainSet g = MakeGains(n);
    g.b01 = LogUniform(1e-2, 1e2, rng);
    g.b02 = LogUniform(1e-3, 1e2, rng);
    g.b15 = LogUniform(1e-2, 1e2, rng);
    g.b16 = LogUniform(1e-2, 1e2, rng);
    for (size_t i = 0; i < nn; ++i) {
      g.b1[i] = LogUniform(1e-2, 1e2, rng);
      g.b2[i] = LogUniform(1e-3, 1e2, rng);
      g.b3[i] = LogUniform(1e-2, 1e2, rng);
      g.b4[i] = LogUniform(1e-2, 1e2, rng);
      g.eta[i] = LogUniform(1e-4, 1e1, rng);
      g.etab[i] = LogUniform(1e-2, 1e2, rng);
      // a_i just above the ab_i threshold (docs/model.md 7), sometimes barely, sometimes far above.
      double threshold = 1.0 / (2.0 * g.b1[i]) + g.b3[i] + 2.0 * g.b02;
      threshold += i + 1 == nn ? g.b2[i] / 2.0 : g.b2[i];
      if (i == 0) threshold += 1.0 / (2.0 * g.b15);
      g.a[i] = threshold * (1.0 + LogUniform(1e-9, 1e1, rng));
    }
    std::vector<Complex> poles;
    for (int k = 0; k < n; ++k) poles.push_back(-pole(rng));
    g.r = PolyFromPoles(poles);
    const Eigen::MatrixXd Q = coin(rng) < 0.2 ? Eigen::MatrixXd::Identity(n, n) : RandomSpd(n, rng);

    const ConditionReport rep = CheckConditions(g, Q);
    ASSERT_TRUE(rep.hurwitz) << "trial " << trial;
    for (size_t i = 0; i < nn; ++i) ASSERT_GT(rep.ab[i], 0.0) << "trial " << trial << " i " << i;
    ASSERT_TRUE(rep.BoundApplies());
    ASSERT_LT(rep.lyapunov_residual, 1e-9) << "trial " << trial;
    EXPECT_DOUBLE_EQ(rep.H_upper_bound, g.b02 / n - 4.0 * (n - 1) * g.b02);
    EXPECT_LT(rep.H_upper_bound, 0.0);
    // The identity behind the bound: Q_nn = -2 P_{n,n-1}.
    EXPECT_NEAR(Q(n - 1, n - 1), -2.0 * rep.P(n - 1, n - 2), 1e-9 * Q.norm()) << "trial " << trial;
    // The steps of the proof, then the bound itself.
    EXPECT_LE(rep.lambda_min_Q, 2.0 * rep.norm_P * (1.0 + 1e-12));
    EXPECT_LE(rep.lambda_min_Q - n * rep.norm_P * rep.norm_P / g.b02,
              g.b02 / n * (1.0 + 1e-12) + 1e-15);
    ASSERT_LT(rep.H, rep.H_upper_bound) << "trial " << trial;
    EXPECT_FALSE(rep.all_hold);
    closest = std::min(closest, (rep.H_upper_bound - rep.H) / std::abs(rep.H_upper_bound));
    ++draws;
  }
  EXPECT_EQ(draws, 5000);
  std::cout << "closest approach of H to the bound, relative to |bound|: " << closest << "\n";
}

// Draws that push every slack of the proof towards zero: huge b01, b16, b15, b_i1, tiny b_i3,
// b_i2 = 2 b02 (the AM-GM equality case), a_i barely above the threshold, and Q = eps I with the
// eps that maximises lambda_min(Q) - n ||P||^2 / b02. H must still stay below the bound, and get
// close.
TEST(Conditions, HBoundHoldsOnDrawsThatNearlyAttainIt) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> pole(0.1, 5.0);
  double closest = std::numeric_limits<double>::infinity();
  for (int trial = 0; trial < 2000; ++trial) {
    const int n = 2 + trial % 5;
    const size_t nn = static_cast<size_t>(n);
    model::GainSet g = MakeGains(n);
    g.b02 = LogUniform(1e-5, 1e-1, rng);
    g.b01 = g.b15 = g.b16 = 1e9;
    for (size_t i = 0; i < nn; ++i) {
      g.b1[i] = 1e9;
      g.b2[i] = 2.0 * g.b02 * (1.0 + LogUniform(1e-9, 1e-1, rng));
      g.b3[i] = 1e-9 * g.b02;
      double threshold = 1.0 / (2.0 * g.b1[i]) + g.b3[i] + 2.0 * g.b02;
      threshold += i + 1 == nn ? g.b2[i] / 2.0 : g.b2[i];
      if (i == 0) threshold += 1.0 / (2.0 * g.b15);
      g.a[i] = threshold * (1.0 + LogUniform(1e-9, 1e-2, rng));
    }
    std::vector<Complex> poles;
    for (int k = 0; k < n; ++k) poles.push_back(-pole(rng));
    g.r = PolyFromPoles(poles);
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd P1 = SolveLyapunov(ObserverMatrix(g.r), I);
    const double p1 = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(P1).eigenvalues().maxCoeff();
    const double eps = g.b02 / (2.0 * n * p1 * p1);

    const ConditionReport rep = CheckConditions(g, eps * I);
    ASSERT_TRUE(rep.hurwitz && rep.BoundApplies()) << "trial " << trial;
    ASSERT_LT(rep.lyapunov_residual, 1e-9) << "trial " << trial;
    ASSERT_LT(rep.H, rep.H_upper_bound) << "trial " << trial;
    closest = std::min(closest, (rep.H_upper_bound - rep.H) / std::abs(rep.H_upper_bound));
  }
  std::cout << "closest approach of H to the bound, relative to |bound|: " << closest << "\n";
  // The draws really probe the bound: a bookkeeping error of a few b02 in H would be caught.
  EXPECT_LT(closest, 0.05);
}

// ---------------------------------------------------------------------------------------------
// The paper's gains with Q = I.

TEST(Conditions, PaperGainsWithIdentityQ) {
  const model::GainSet g = model::PaperGains();
  const ConditionReport rep = CheckConditions(g, Eigen::MatrixXd::Identity(3, 3));
  std::cout << FormatReport(rep) << ToJson(rep).dump(2) << "\n";
  for (const auto& [name, value] : rep.Margins()) {
    ::testing::Test::RecordProperty(name, fmt::format("{:.10g}", value));
  }
  ::testing::Test::RecordProperty("norm_P", fmt::format("{:.10g}", rep.norm_P));
  EXPECT_EQ(rep.n, 3);
  EXPECT_TRUE(rep.hurwitz);
  EXPECT_LT(rep.lyapunov_residual, 1e-12);
  EXPECT_DOUBLE_EQ(rep.lambda_min_Q, 1.0);
  // ab by hand: 1 - (1/40 + 1/6 + 1/20 + 1/6) - 1/2 = 11/120, 2 - (1/40 + 1/6 + 1/20) - 1/2 =
  // 151/120, 2 - (1/40 + 1/12 + 1/20) - 1/2 = 161/120.
  ASSERT_EQ(rep.ab.size(), 3u);
  EXPECT_NEAR(rep.ab[0], 11.0 / 120.0, 1e-14);
  EXPECT_NEAR(rep.ab[1], 151.0 / 120.0, 1e-14);
  EXPECT_NEAR(rep.ab[2], 161.0 / 120.0, 1e-14);
  EXPECT_NEAR(rep.H_upper_bound, 0.25 / 3.0 - 2.0, 1e-15);
  EXPECT_TRUE(rep.BoundApplies());
  // Q_33 = 1 = -2 P_32.
  EXPECT_NEAR(rep.P(2, 1), -0.5, 1e-12);
  EXPECT_LT(rep.H, rep.H_upper_bound);
  // "Negative by four orders of magnitude" (docs/model.md 7): the conditions ask for H > 0 and bb >
  // 0.
  EXPECT_LT(rep.H, -1e3);
  ASSERT_EQ(rep.bb.size(), 3u);
  for (double v : rep.bb) EXPECT_LT(v, -1e3);
  EXPECT_FALSE(rep.all_hold);
  // H0 and bb_i follow from ||P|| alone (section 6 formulas with the paper's numbers).
  const double p2 = rep.norm_P * rep.norm_P;
  EXPECT_NEAR(rep.H0, 1.0 - 6.0 / 20.0 - 12.0 * p2, 1e-9 * p2);
  EXPECT_NEAR(rep.H1, rep.H0 - 0.5 - 3.0 * (1.0 + 1.0) - 3.0 * (4.0 + 16.0) - 3.0 * 16.0,
              1e-9 * p2);
  EXPECT_NEAR(rep.H, rep.H1 - 0.5 * 9.0, 1e-9 * p2);
  EXPECT_NEAR(rep.bb[0], 500.0 - 20.0 * p2 - 10.0 - 0.05, 1e-9 * p2);
  EXPECT_NEAR(rep.bb[1], 500.0 - 20.0 * p2 - 10.0 - 0.5, 1e-9 * p2);
  EXPECT_NEAR(rep.bb[2], rep.bb[1], 1e-9 * p2);
  const std::string text = FormatReport(rep);
  EXPECT_NE(text.find("cannot all hold"), std::string::npos);
  EXPECT_NE(text.find("FAIL"), std::string::npos);
  EXPECT_NE(text.find("pass"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// A case worked out by hand.
//
// n = 2, r = (3, 2): A = [[-3, 1], [-2, 0]], det(sI - A) = s^2 + 3s + 2 = (s + 1)(s + 2).
// Q = I, P = [[p, q], [q, s]]: A^T P + P A = [[-6p - 4q, p - 3q - 2s], [., 2q]] = -I gives
// q = -1/2, p = 1/2, s = 1, so P = [[1/2, -1/2], [-1/2, 1]] (trace 3/2, det 1/4), with eigenvalues
// (3 -+ sqrt5)/4: ||P|| = (3 + sqrt5)/4 ~ 1.309017, ||P||^2 = (7 + 3 sqrt5)/8 ~ 1.708204.
// Gains: b01 = 4, b02 = 1/4, a = (2, 3), b1 = (1/2, 1/2), b2 = (1/4, 1), b3 = (1/8, 1/10),
// b4 = (1/2, 1), b15 = 1, b16 = 3/2, eta = (1/100, 1), etab = (1, 2).
//   H0 = 1 - 2*2/4 - 2 ||P||^2 / (1/4) = -8 ||P||^2 = -(7 + 3 sqrt5) ~ -13.708204
//   H1 = H0 - (1 + 2)/3 - (4 + 16)/(1/2) - 81/2 = H0 - 81.5 = -88.5 - 3 sqrt5 ~ -95.208204
//   H  = H1 - (1/2)(4 + 9) = -95 - 3 sqrt5 ~ -101.708204
//   ab1 = 2 - (1 + 1/4 + 1/8 + 1/2) - 1/2 = -3/8          (fails)
//   ab2 = 3 - (1 + 1/2 + 1/10) - 1/2 = 9/10               (b22/2, not b22 nor a2^2 b22/2)
//   b01 ||P||^2 = (7 + 3 sqrt5)/2 ~ 6.854102
//   bb1 = 1/(2/100) - (b01 ||P||^2 + 4 + 1) = 41.5 - 1.5 sqrt5 ~ 38.145898
//   bb2 = 2/2 - (b01 ||P||^2 + 5 + 1/2) = -8 - 1.5 sqrt5 ~ -11.354102
//   bound = (1/4)/2 - 4 (1/4) = -7/8 (does not apply: ab1 < 0)
TEST(Conditions, HandComputedOrderTwo) {
  model::GainSet g = MakeGains(2);
  g.r = {3.0, 2.0};
  g.b01 = 4.0;
  g.b02 = 0.25;
  g.a = {2.0, 3.0};
  g.b1 = {0.5, 0.5};
  g.b2 = {0.25, 1.0};
  g.b3 = {0.125, 0.1};
  g.b4 = {0.5, 1.0};
  g.b15 = 1.0;
  g.b16 = 1.5;
  g.eta = {0.01, 1.0};
  g.etab = {1.0, 2.0};
  const ConditionReport rep = CheckConditions(g, Eigen::MatrixXd::Identity(2, 2));
  const double s5 = std::sqrt(5.0);
  const double tol = 1e-12;
  EXPECT_EQ(rep.n, 2);
  EXPECT_TRUE(rep.hurwitz);
  ASSERT_EQ(rep.eig_A.size(), 2u);
  EXPECT_NEAR(std::abs(rep.eig_A[0] - Complex(-1.0, 0.0)), 0.0, tol);
  EXPECT_NEAR(std::abs(rep.eig_A[1] - Complex(-2.0, 0.0)), 0.0, tol);
  Eigen::MatrixXd P(2, 2);
  P << 0.5, -0.5, -0.5, 1.0;
  EXPECT_LT((rep.P - P).cwiseAbs().maxCoeff(), tol);
  EXPECT_LT(rep.lyapunov_residual, 1e-14);
  EXPECT_NEAR(rep.norm_P, (3.0 + s5) / 4.0, tol);
  EXPECT_NEAR(rep.lambda_min_Q, 1.0, tol);
  EXPECT_NEAR(rep.H0, -(7.0 + 3.0 * s5), tol);
  EXPECT_NEAR(rep.H1, -88.5 - 3.0 * s5, 1e-11);
  EXPECT_NEAR(rep.H, -95.0 - 3.0 * s5, 1e-11);
  ASSERT_EQ(rep.ab.size(), 2u);
  EXPECT_NEAR(rep.ab[0], -0.375, tol);
  EXPECT_NEAR(rep.ab[1], 0.9, tol);
  ASSERT_EQ(rep.bb.size(), 2u);
  EXPECT_NEAR(rep.bb[0], 41.5 - 1.5 * s5, 1e-11);
  EXPECT_NEAR(rep.bb[1], -8.0 - 1.5 * s5, 1e-11);
  EXPECT_NEAR(rep.H_upper_bound, -0.875, tol);
  EXPECT_FALSE(rep.BoundApplies());
  EXPECT_FALSE(rep.all_hold);

  const auto margins = rep.Margins();
  std::vector<std::string> names;
  for (const auto& m : margins) names.push_back(m.first);
  EXPECT_EQ(names, (std::vector<std::string>{"H", "ab1", "ab2", "bb1", "bb2"}));
  EXPECT_EQ(margins[0].second, rep.H);
  EXPECT_EQ(margins[2].second, rep.ab[1]);
  EXPECT_EQ(margins[3].second, rep.bb[0]);

  // The same gains through the overload that takes Q from the gain set (empty: identity).
  const ConditionReport again = CheckConditions(g);
  EXPECT_EQ(again.H, rep.H);
  g.Q = 2.0 * Eigen::MatrixXd::Identity(2, 2);  // P doubles
  EXPECT_NEAR(CheckConditions(g).norm_P, 2.0 * rep.norm_P, tol);

  const std::string text = FormatReport(rep);
  EXPECT_NE(text.find("Some ab_i <= 0"), std::string::npos) << text;
  EXPECT_NE(text.find("cannot all hold"), std::string::npos) << text;
}

TEST(Conditions, NotHurwitzLeavesPDependentQuantitiesUndefined) {
  model::GainSet g = model::PaperGains();
  g.r = {1.0, 1.0, 5.0};  // r1 r2 < r3
  const ConditionReport rep = CheckConditions(g, Eigen::MatrixXd::Identity(3, 3));
  EXPECT_FALSE(rep.hurwitz);
  EXPECT_GT(rep.eig_A.front().real(), 0.0);  // largest real part first
  EXPECT_TRUE(std::isnan(rep.norm_P));
  EXPECT_TRUE(std::isnan(rep.lyapunov_residual));
  EXPECT_TRUE(std::isnan(rep.H0) && std::isnan(rep.H1) && std::isnan(rep.H));
  EXPECT_TRUE(std::isnan(rep.P(0, 0)));
  for (double v : rep.bb) EXPECT_TRUE(std::isnan(v));
  for (double v : rep.ab) EXPECT_GT(v, 0.0);  // independent of P
  EXPECT_EQ(rep.lambda_min_Q, 1.0);
  EXPECT_FALSE(rep.all_hold);

  const nlohmann::json j = ToJson(rep);
  EXPECT_FALSE(j["hurwitz"].get<bool>());
  EXPECT_TRUE(j["norm_P"].is_null());
  EXPECT_TRUE(j["lyapunov_residual"].is_null());
  EXPECT_TRUE(j["H0"].is_null() && j["H1"].is_null() && j["H"].is_null());
  for (const auto& v : j["bb"]) EXPECT_TRUE(v.is_null());
  for (const auto& v : j["ab"]) EXPECT_TRUE(v.is_number());
  EXPECT_EQ(j.dump().find("NaN"), std::string::npos);

  const std::string text = FormatReport(rep);
  EXPECT_NE(text.find("not Hurwitz"), std::string::npos) << text;
  EXPECT_NE(text.find("n/a"), std::string::npos) << text;
}

TEST(Conditions, EdgeOfHurwitzRegionDoesNotThrow) {
  model::GainSet g = MakeGains(3);
  g.r = {2.0, 3.0, std::nextafter(6.0, 0.0)};
  ConditionReport rep;
  ASSERT_NO_THROW(rep = CheckConditions(g, Eigen::MatrixXd::Identity(3, 3)));
  EXPECT_TRUE(rep.hurwitz);
  EXPECT_FALSE(rep.all_hold);
  g.r[2] = 6.0;
  ASSERT_NO_THROW(rep = CheckConditions(g, Eigen::MatrixXd::Identity(3, 3)));
  EXPECT_FALSE(rep.hurwitz);
}

TEST(Conditions, RejectsBadInput) {
  model::GainSet g = model::PaperGains();
  const Eigen::MatrixXd I3 = Eigen::MatrixXd::Identity(3, 3);
  EXPECT_NE(ErrorOf([&] { CheckConditions(g, Eigen::MatrixXd::Identity(2, 2)); }).find("is 2x2"),
            std::string::npos);
  Eigen::MatrixXd Q = I3;
  Q(0, 1) = 0.5;
  EXPECT_NE(ErrorOf([&] { CheckConditions(g, Q); }).find("must be symmetric"), std::string::npos);
  Q = -I3;
  EXPECT_NE(ErrorOf([&] { CheckConditions(g, Q); }).find("positive definite"), std::string::npos);
  g.b02 = 0.0;
  EXPECT_NE(ErrorOf([&] { CheckConditions(g, I3); }).find("gains.b02"), std::string::npos);
  g = model::PaperGains();
  g.b3.pop_back();
  EXPECT_NE(ErrorOf([&] { CheckConditions(g, I3); }).find("gains.b3"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// JSON.

TEST(ToJson, HasExactlyTheListedKeys) {
  const ConditionReport rep = CheckConditions(model::PaperGains(), Eigen::MatrixXd::Identity(3, 3));
  const nlohmann::json j = ToJson(rep);
  std::set<std::string> keys;
  for (const auto& item : j.items()) keys.insert(item.key());
  EXPECT_EQ(keys, (std::set<std::string>{"norm_P", "lambda_min_Q", "hurwitz", "eig_A",
                                         "lyapunov_residual", "H0", "H1", "H", "ab", "bb",
                                         "H_upper_bound", "all_hold"}));
  ASSERT_TRUE(j["eig_A"].is_array());
  ASSERT_EQ(j["eig_A"].size(), 3u);
  for (const auto& z : j["eig_A"]) {
    ASSERT_TRUE(z.is_array());
    EXPECT_EQ(z.size(), 2u);
  }
  EXPECT_EQ(j["eig_A"][0][0].get<double>(), rep.eig_A[0].real());
  EXPECT_EQ(j["eig_A"][0][1].get<double>(), rep.eig_A[0].imag());
  EXPECT_EQ(j["ab"].size(), 3u);
  EXPECT_EQ(j["bb"].size(), 3u);
  EXPECT_EQ(j["H"].get<double>(), rep.H);
  EXPECT_EQ(j["bb"][2].get<double>(), rep.bb[2]);
  EXPECT_EQ(j["norm_P"].get<double>(), rep.norm_P);
  EXPECT_EQ(j["H_upper_bound"].get<double>(), rep.H_upper_bound);
  EXPECT_TRUE(j["hurwitz"].get<bool>());
  EXPECT_FALSE(j["all_hold"].get<bool>());
}

// ---------------------------------------------------------------------------------------------
// ParseQ.

class ParseQTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           fmt::format("fotune_conditions_test_{}", ::getpid());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  std::filesystem::path dir_;
};

TEST_F(ParseQTest, AcceptsIdentityDiagAndFile) {
  EXPECT_EQ(ParseQ("identity", 3), Eigen::MatrixXd::Identity(3, 3));
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(3, 3);
  D.diagonal() << 1.0, 2.5, 3e-2;
  EXPECT_EQ(ParseQ("diag:1,2.5,3e-2", 3), D);
  EXPECT_EQ(ParseQ("diag: 1 , +2.5,3e-2 ", 3), D);
  const std::string path = Write("q.json", R"({"Q": [[2, 1, 0], [1, 2, 0], [0, 0, 1]]})");
  Eigen::MatrixXd Q(3, 3);
  Q << 2, 1, 0, 1, 2, 0, 0, 0, 1;
  EXPECT_EQ(ParseQ(path, 3), Q);
}

TEST_F(ParseQTest, RejectsMalformedDiag) {
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:1,2", 3); }), "--Q diag: has 2 entries, must have n = 3");
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:1,2,3,4", 3); }), "--Q diag: has 4 entries, must have n = 3");
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:1,x,3", 3); }), "--Q diag: entry 2 ('x') is not a number");
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:1,,3", 3); }), "--Q diag: entry 2 ('') is not a number");
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:1,2,3abc", 3); }),
            "--Q diag: entry 3 ('3abc') is not a number");
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:1,0,3", 3); }),
            "--Q diag: entry 2 (0) must be finite and > 0");
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:-1,2,3", 3); }),
            "--Q diag: entry 1 (-1) must be finite and > 0");
  EXPECT_EQ(ErrorOf([] { ParseQ("diag:1,2,inf", 3); }),
            "--Q diag: entry 3 (inf) must be finite and > 0");
  EXPECT_NE(ErrorOf([] { ParseQ("identity", 0); }).find("n = 0"), std::string::npos);
}

TEST_F(ParseQTest, RejectsMalformedFiles) {
  const auto error = [&](const std::string& name, const std::string& text) {
    const std::string path = Write(name, text);
    const std::string msg = ErrorOf([&] { ParseQ(path, 3); });
    EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << "message does not start with the path: " << msg;
    return msg.substr(std::min(msg.size(), path.size() + 2));
  };
  EXPECT_EQ(error("entry.json", R"({"Q": [[1, 0, 0], [0, 1, "x"], [0, 0, 1]]})"),
            "Q[1][2]: must be a number");
  EXPECT_EQ(error("rows.json", R"({"Q": [[1, 0, 0], [0, 1, 0]]})"),
            "Q: has 2 rows, must have n = 3");
  EXPECT_EQ(error("row.json", R"({"Q": [[1, 0, 0], [0, 1], [0, 0, 1]]})"),
            "Q[1]: has 2 entries, must have n = 3");
  EXPECT_EQ(error("rowtype.json", R"({"Q": [[1, 0, 0], 7, [0, 0, 1]]})"),
            "Q[1]: must be an array of n = 3 numbers");
  EXPECT_EQ(error("notarray.json", R"({"Q": "identity"})"), "Q: must be an array of n = 3 rows");
  EXPECT_EQ(error("nokey.json", R"({"q": [[1]]})"), "must be an object with key \"Q\"");
  EXPECT_EQ(error("sym.json", R"({"Q": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]})")
                .rfind("Q: must be symmetric (Q[0][1] = 0.5 but Q[1][0] = 0)", 0),
            0u);
  EXPECT_EQ(error("pd.json", R"({"Q": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]})")
                .rfind("Q: must be positive definite (smallest eigenvalue -1)", 0),
            0u);
  EXPECT_EQ(
      error("bad.json", R"({"Q": [[1, 0, 0], [0, 1, 0], [0, 0, 1]])").rfind("invalid JSON", 0), 0u);
  const std::string missing = (dir_ / "missing.json").string();
  EXPECT_EQ(ErrorOf([&] { ParseQ(missing, 3); }),
            fmt::format("--Q '{}': not 'identity' or 'diag:q1,...,qn', and no such file", missing));
  EXPECT_NE(ErrorOf([] { ParseQ("identiy", 3); }).find("no such file"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseQ("", 3); }).find("empty"), std::string::npos);
}

}  // namespace
}  // namespace fotune::tuning
