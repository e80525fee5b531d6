// Multi-order (non-commensurate) systems: FdeOptions::component_alpha, one order per component
// (sim/fde/multi_order.h), and the case file's list form of "alpha".
#include "sim/fde/multi_order.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "sim/fde/mittag_leffler.h"
#include "sim/fde/solver.h"
#include "sim/fde/test_problems.h"

namespace fotune::fde {
namespace {

// As the one-order convergence test (fde_solver_test.cc ConvergenceOrder): one halving of h
// from 2^-9 to 2^-10 on [0, 1], the order within this of the expected one.
constexpr double kOrderTolerance = 0.15;

// D^{a_i} x_i = lambda_i x_i, x_i(0) = 1: x_i(t) = E_{a_i}(lambda_i t^{a_i}).
const std::vector<double> kAlphas = {0.5, 0.8, 0.98};
const std::vector<double> kLambdas = {-1.0, -2.0, -0.5};

FdeSystem Decoupled(const std::vector<double>& lambdas) {
  FdeSystem s;
  s.dim = static_cast<int>(lambdas.size());
  s.rhs = [lambdas](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
    for (Eigen::Index i = 0; i < x.size(); ++i) dx[i] = lambdas[static_cast<size_t>(i)] * x[i];
  };
  s.jacobian = [lambdas](double, const Eigen::VectorXd&, Eigen::MatrixXd& j) {
    j.setZero();
    for (Eigen::Index i = 0; i < j.rows(); ++i) j(i, i) = lambdas[static_cast<size_t>(i)];
  };
  return s;
}

// |x_i(T) - exact_i(T)| per component.
std::vector<double> FinalErrors(const FdeOptions& options) {
  FdeSolver solver(options, static_cast<int>(kAlphas.size()));
  Eigen::VectorXd last;
  const SolveSummary summary =
      solver.Solve(Decoupled(kLambdas), Eigen::VectorXd::Ones(3),
                   [&](int, double, const Eigen::VectorXd& x) { last = x; });
  EXPECT_TRUE(summary.ok()) << summary.BriefReport();
  std::vector<double> errors;
  const double T = options.final_time_s;
  for (size_t i = 0; i < kAlphas.size(); ++i) {
    const double exact = MittagLeffler(kAlphas[i], 1.0, kLambdas[i] * std::pow(T, kAlphas[i]));
    errors.push_back(std::abs(last[static_cast<Eigen::Index>(i)] - exact));
  }
  return errors;
}

// At t = T on the relaxation problem (fde_solver_test.cc's ExpectedOrder): F ~ t^a is not smooth
// at 0, so pi2-implicit, like pece, converges at min(2, 1 + a); the rectangle rule at 1.
double ExpectedOrder(Method method, double alpha) {
  if (method == Method::kPi2Implicit) return std::min(2.0, 1.0 + alpha);
  return TheoreticalOrder(method, alpha, 1);
}

struct Combination {
  std::string method, history;
};

class MultiOrderConvergence : public testing::TestWithParam<Combination> {};

// Each component converges at its own order's rate.
TEST_P(MultiOrderConvergence, EachComponentAtItsOwnOrder) {
  FdeOptions options;
  options.alpha = kAlphas[0];
  options.component_alpha = kAlphas;
  options.final_time_s = 1.0;
  options.method = MethodFromName(GetParam().method);
  options.history = HistoryAlgorithmFromName(GetParam().history);
  std::vector<std::vector<double>> errors;
  for (int k = 9; k <= 10; ++k) {
    options.step_s = std::ldexp(1.0, -k);
    errors.push_back(FinalErrors(options));
  }
  for (size_t i = 0; i < kAlphas.size(); ++i) {
    const double order = EstimatedOrder(errors[0][i], errors[1][i]);
    // The table of docs/solvers.md ("Multi-order systems").
    std::printf("%s %s: alpha %.2f error %.3e -> %.3e order %.2f (expected %.2f)\n",
                GetParam().method.c_str(), GetParam().history.c_str(), kAlphas[i], errors[0][i],
                errors[1][i], order, ExpectedOrder(options.method, kAlphas[i]));
    EXPECT_NEAR(order, ExpectedOrder(options.method, kAlphas[i]), kOrderTolerance)
        << "component " << i << " alpha " << kAlphas[i] << ": errors " << errors[0][i] << " -> "
        << errors[1][i];
  }
}

std::vector<Combination> AllCombinations() {
  std::vector<Combination> out;
  for (const std::string& m : MethodNames()) {
    for (const std::string& h : HistoryAlgorithmNames()) out.push_back({m, h});
  }
  return out;
}

INSTANTIATE_TEST_SUITE_P(Solvers, MultiOrderConvergence, testing::ValuesIn(AllCombinations()),
                         [](const testing::TestParamInfo<Combination>& info) {
                           std::string name = info.param.method + "_" + info.param.history;
                           for (char& ch : name) {
                             if (ch == '-') ch = '_';
                           }
                           return name;
                         });

// The states of every grid point of a run.
std::vector<Eigen::VectorXd> States(const FdeOptions& options, const FdeSystem& system,
                                    const Eigen::VectorXd& x0) {
  FdeSolver solver(options, system.dim);
  std::vector<Eigen::VectorXd> states;
  const SolveSummary summary =
      solver.Solve(system, x0, [&](int, double, const Eigen::VectorXd& x) { states.push_back(x); });
  EXPECT_TRUE(summary.ok()) << summary.BriefReport();
  return states;
}

// A list of equal orders is the one-order run, bit for bit, for every method and history.
TEST(MultiOrder, EqualOrdersAreBitwiseTheScalarOrder) {
  for (const std::string& m : MethodNames()) {
    for (const std::string& h : HistoryAlgorithmNames()) {
      SCOPED_TRACE(m + " " + h);
      FdeOptions scalar;
      scalar.alpha = 0.7;
      scalar.final_time_s = 0.5;
      scalar.step_s = 1.0 / 256;
      scalar.method = MethodFromName(m);
      scalar.history = HistoryAlgorithmFromName(h);
      FdeOptions list = scalar;
      list.component_alpha = {0.7, 0.7, 0.7};
      const Eigen::VectorXd x0 = Eigen::VectorXd::Ones(3);
      const std::vector<Eigen::VectorXd> a = States(scalar, Decoupled(kLambdas), x0);
      const std::vector<Eigen::VectorXd> b = States(list, Decoupled(kLambdas), x0);
      ASSERT_EQ(a.size(), b.size());
      for (size_t n = 0; n < a.size(); ++n) {
        for (Eigen::Index i = 0; i < 3; ++i) ASSERT_EQ(a[n][i], b[n][i]) << n << " " << i;
      }
    }
  }
}

// On a decoupled system an explicit method's components do not interact: each is bitwise the
// one-order run of that component alone (the grouped history delivers each group's own sums).
TEST(MultiOrder, DecoupledComponentsAreBitwiseTheirOneOrderRuns) {
  const std::vector<double> alphas = {0.6, 0.9, 0.6, 1.0};
  const std::vector<double> lambdas = {-1.0, -2.0, -0.5, -1.5};
  for (const char* m : {"pi1-explicit", "pece"}) {
    for (const std::string& h : HistoryAlgorithmNames()) {
      SCOPED_TRACE(std::string(m) + " " + h);
      FdeOptions options;
      options.alpha = 0.5;  // not used with component_alpha
      options.component_alpha = alphas;
      options.final_time_s = 0.5;
      options.step_s = 1.0 / 256;
      options.method = MethodFromName(m);
      options.history = HistoryAlgorithmFromName(h);
      const std::vector<Eigen::VectorXd> all =
          States(options, Decoupled(lambdas), Eigen::VectorXd::Ones(4));
      for (size_t i = 0; i < alphas.size(); ++i) {
        FdeOptions one = options;
        one.component_alpha.clear();
        one.alpha = alphas[i];
        const std::vector<Eigen::VectorXd> alone =
            States(one, Decoupled({lambdas[i]}), Eigen::VectorXd::Ones(1));
        ASSERT_EQ(alone.size(), all.size());
        for (size_t n = 0; n < all.size(); ++n) {
          ASSERT_EQ(alone[n][0], all[n][static_cast<Eigen::Index>(i)])
              << "component " << i << " step " << n;
        }
      }
    }
  }
}

TEST(MultiOrder, GroupsByDistinctOrderInOrderOfFirstAppearance) {
  const OrderGroups g = GroupByOrder({0.9, 0.5, 0.9, 1.0, 0.5});
  EXPECT_EQ(g.alphas, (std::vector<double>{0.9, 0.5, 1.0}));
  EXPECT_EQ(g.group, (std::vector<int>{0, 1, 0, 2, 1}));
  EXPECT_EQ(g.members, (std::vector<std::vector<int>>{{0, 2}, {1, 4}, {3}}));
}

// Groups of the same kernels deliver, component by component, the one history's sums.
TEST(MultiOrder, GroupedHistoryGathersTheGroupsSums) {
  const int N = 40;
  for (const std::string& h : HistoryAlgorithmNames()) {
    SCOPED_TRACE(h);
    const HistoryAlgorithm algorithm = HistoryAlgorithmFromName(h);
    auto make = [&](int dim) {
      MethodKernels k = MakeMethodKernels(Method::kPece, 0.7, N);
      return MakeHistory(algorithm, std::move(k.kernels), N, dim, &k.origin);
    };
    std::unique_ptr<History> one = make(3);
    std::vector<std::unique_ptr<History>> groups;
    groups.push_back(make(2));
    groups.push_back(make(1));
    GroupedHistory grouped(std::move(groups), {{0, 2}, {1}}, N, 3);
    for (int j = 0; j < N; ++j) {
      const double f[3] = {std::sin(j + 1.0), std::cos(0.3 * j), 1.0 / (j + 1)};
      one->Push(f);
      grouped.Push(f);
      for (int k = 0; k < 2; ++k) {
        double a[3], b[3];
        one->Sum(k, a);
        grouped.Sum(k, b);
        for (int c = 0; c < 3; ++c) ASSERT_EQ(a[c], b[c]) << j << " " << k << " " << c;
      }
    }
    grouped.Reset();
    EXPECT_EQ(grouped.pushed(), 0);
    std::vector<std::unique_ptr<History>> bad;
    bad.push_back(make(2));
    bad.push_back(make(1));
    EXPECT_THROW(GroupedHistory(std::move(bad), {{0, 1}, {1}}, N, 3), std::invalid_argument);
  }
}

TEST(MultiOrder, BadOrderListsAreRefused) {
  FdeOptions options;
  options.component_alpha = {0.9, 1.2};
  const util::Problems problems = options.Validate();
  ASSERT_FALSE(problems.empty());
  EXPECT_NE(problems.Lines().find("component_alpha[1]: 1.2 is outside the allowed range (0, 1]"),
            std::string::npos)
      << problems.Lines();
  options.component_alpha = {0.9, 0.0};
  EXPECT_FALSE(options.Validate().empty());
  options.component_alpha = {0.9, 0.8};
  EXPECT_TRUE(options.Validate().empty());
  EXPECT_THROW(FdeSolver(options, 3), std::invalid_argument);  // 2 orders for 3 components
  EXPECT_NO_THROW(FdeSolver(options, 2));
}

// A coupled triangular system: D^{a1} x1 = -x1, D^{a2} x2 = x1, x(0) = (1, 1), so
// x1 = E_{a1}(-t^{a1}) and x2 = 1 + I^{a2} x1 = 1 + t^{a2} E_{a1, 1+a2}(-t^{a1}). x2 inherits x1's
// error and its right-hand side x1 ~ 1 - t^{a1} is no smoother than x1: at t = T it converges at
// the method's rate for its own order and no faster than x1 (pece: the smaller of the two; the
// product trapezoid: min(2, 1 + a1), set by the smoothness of F_2 = x1; the rectangle rule: 1).
double CoupledOrder(Method method, double a1, double a2) {
  switch (method) {
    case Method::kPi1Explicit:
      return 1.0;
    case Method::kPece:
      return std::min(ExpectedOrder(method, a1), ExpectedOrder(method, a2));
    case Method::kPi2Implicit:
      return ExpectedOrder(method, a1);
  }
  return 0.0;
}

TEST(MultiOrder, CoupledTriangularSystemConvergesAtItsComponentsOrders) {
  FdeSystem s;
  s.dim = 2;
  s.rhs = [](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
    dx[0] = -x[0];
    dx[1] = x[0];
  };
  for (const MethodInfo& m : Methods()) {
    for (auto [a1, a2] : std::vector<std::pair<double, double>>{{0.5, 0.9}, {0.9, 0.5}}) {
      SCOPED_TRACE(testing::Message() << m.name << " a1 " << a1 << " a2 " << a2);
      FdeOptions options;
      options.component_alpha = {a1, a2};
      options.final_time_s = 1.0;
      options.method = m.method;
      std::vector<double> e1, e2;
      for (int k = 9; k <= 10; ++k) {
        options.step_s = std::ldexp(1.0, -k);
        const std::vector<Eigen::VectorXd> x = States(options, s, Eigen::VectorXd::Ones(2));
        e1.push_back(std::abs(x.back()[0] - MittagLeffler(a1, 1.0, -1.0)));
        e2.push_back(std::abs(x.back()[1] - 1.0 - MittagLeffler(a1, 1.0 + a2, -1.0)));
      }
      const double o1 = EstimatedOrder(e1[0], e1[1]), o2 = EstimatedOrder(e2[0], e2[1]);
      std::printf("coupled %s: a1 %.1f a2 %.1f order x1 %.2f x2 %.2f\n", m.name, a1, a2, o1, o2);
      EXPECT_NEAR(o1, ExpectedOrder(m.method, a1), kOrderTolerance);
      EXPECT_NEAR(o2, CoupledOrder(m.method, a1, a2), kOrderTolerance);
    }
  }
}

}  // namespace
}  // namespace fotune::fde
