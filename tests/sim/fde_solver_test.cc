#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sim/fde/solver.h"
#include "sim/fde/test_problems.h"

namespace fotune::fde {
namespace {

constexpr double kOrderTolerance = 0.15;
const std::vector<double> kAlphas = {0.3, 0.5, 0.8, 0.98, 1.0};

struct OrderCase {
  std::string problem;
  std::string method;
  int passes;
};

// Expected order on each problem.
// diethelm (max norm): D^a y is smooth, so the nominal orders hold: 1, min(2, 1 + m a), 2.
// relaxation (at t = T): F(t, y(t)) = -y ~ -1 + t^a is not smooth at 0. The product trapezoid then
// commits an O(h^(1+a)) quadrature error on the first interval that every later step inherits, so
// pi2-implicit, like pece, converges at min(2, 1 + a) at t = T (measured: 1.30 at a = 0.3, 1.51 at
// a = 0.5, 1.82 at a = 0.8); the rectangle rule keeps order 1.
double ExpectedOrder(const OrderCase& c, double alpha) {
  const double nominal = TheoreticalOrder(MethodFromName(c.method), alpha, c.passes);
  if (c.problem == "relaxation" && c.method == "pi2-implicit") return std::min(2.0, 1.0 + alpha);
  return nominal;
}

class ConvergenceOrder : public testing::TestWithParam<OrderCase> {};

TEST_P(ConvergenceOrder, MatchesTheoryAcrossAlpha) {
  const OrderCase& c = GetParam();
  for (double alpha : kAlphas) {
    SCOPED_TRACE(testing::Message()
                 << c.problem << " " << c.method << " passes " << c.passes << " alpha " << alpha);
    const VerificationProblem problem = MakeVerificationProblem(c.problem, alpha, 1.0);
    FdeOptions options;
    options.alpha = alpha;
    options.final_time_s = 1.0;
    options.method = MethodFromName(c.method);
    options.corrector_passes = c.passes;
    std::vector<double> errors;
    for (int k = 9; k <= 10; ++k) {
      options.step_s = std::ldexp(1.0, -k);
      const VerificationRun run = RunVerification(problem, options);
      ASSERT_TRUE(run.summary.ok()) << run.summary.BriefReport();
      errors.push_back(c.problem == "relaxation" ? run.final_error : run.max_error);
    }
    const double order = EstimatedOrder(errors[0], errors[1]);
    EXPECT_NEAR(order, ExpectedOrder(c, alpha), kOrderTolerance)
        << "errors " << errors[0] << " -> " << errors[1];
  }
}

INSTANTIATE_TEST_SUITE_P(
    Solvers, ConvergenceOrder,
    testing::Values(OrderCase{"diethelm", "pi1-explicit", 1}, OrderCase{"diethelm", "pece", 1},
                    OrderCase{"diethelm", "pece", 2}, OrderCase{"diethelm", "pi2-implicit", 1},
                    OrderCase{"relaxation", "pi1-explicit", 1}, OrderCase{"relaxation", "pece", 1},
                    OrderCase{"relaxation", "pi2-implicit", 1}),
    [](const testing::TestParamInfo<OrderCase>& info) {
      std::string name =
          info.param.problem + "_" + info.param.method + "_" + std::to_string(info.param.passes);
      for (char& ch : name) {
        if (ch == '-') ch = '_';
      }
      return name;
    });

// A small nonlinear system (a damped Duffing-like oscillator with forcing) in R^3.
FdeSystem NonlinearSystem() {
  FdeSystem s;
  s.dim = 3;
  s.rhs = [](double t, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
    dx[0] = x[1];
    dx[1] = -0.3 * x[1] - x[0] - 0.5 * x[0] * x[0] * x[0] + std::cos(t) + 0.1 * x[2];
    dx[2] = -2.0 * x[2] + std::sin(x[0]);
  };
  return s;
}

Eigen::VectorXd NonlinearX0() { return Eigen::Vector3d(0.5, -0.2, 1.0); }

std::vector<Eigen::VectorXd> Trajectory(const FdeOptions& options, const FdeSystem& system,
                                        const Eigen::VectorXd& x0) {
  std::vector<Eigen::VectorXd> out;
  FdeSolver solver(options, system.dim);
  const SolveSummary s =
      solver.Solve(system, x0, [&](int, double, const Eigen::VectorXd& x) { out.push_back(x); });
  EXPECT_TRUE(s.ok()) << s.BriefReport();
  return out;
}

// max |x_history - x_direct| / max |x_direct| over the whole trajectory.
double RelativeDifferenceFromDirect(const char* method, double alpha, const char* history) {
  FdeOptions options;
  options.alpha = alpha;
  options.method = MethodFromName(method);
  options.final_time_s = 20.0;
  options.step_s = 20.0 / 3001;  // N = 3001: not a multiple of any block length
  options.history = HistoryAlgorithm::kDirect;
  const auto direct = Trajectory(options, NonlinearSystem(), NonlinearX0());
  options.history = HistoryAlgorithmFromName(history);
  const auto other = Trajectory(options, NonlinearSystem(), NonlinearX0());
  EXPECT_EQ(direct.size(), other.size());
  double scale = 0, diff = 0;
  for (size_t n = 0; n < std::min(direct.size(), other.size()); ++n) {
    scale = std::max(scale, direct[n].lpNorm<Eigen::Infinity>());
    diff = std::max(diff, (direct[n] - other[n]).lpNorm<Eigen::Infinity>());
  }
  return diff / scale;
}

TEST(FastHistory, EqualsDirectSum) {
  for (const char* method : {"pi1-explicit", "pece", "pi2-implicit"}) {
    for (double alpha : {0.3, 0.75, 1.0}) {
      SCOPED_TRACE(testing::Message() << method << " alpha " << alpha);
      EXPECT_LE(RelativeDifferenceFromDirect(method, alpha, "fast"), 1e-12);
    }
  }
}

// The sum-of-exponentials history changes every far weight by at most 3e-12 relative; the
// issue's tolerance for an approximate kernel is 1e-10 on the solution.
TEST(SoeHistory, AgreesWithDirectSumWithinTheKernelTolerance) {
  for (const char* method : {"pi1-explicit", "pece", "pi2-implicit"}) {
    for (double alpha : {0.3, 0.75, 0.98, 1.0}) {
      SCOPED_TRACE(testing::Message() << method << " alpha " << alpha);
      EXPECT_LE(RelativeDifferenceFromDirect(method, alpha, "soe"), 1e-10);
    }
  }
}

// Every state of a run, flattened.
std::vector<double> States(FdeSolver& solver, const Eigen::VectorXd& x0) {
  std::vector<double> out;
  const SolveSummary s =
      solver.Solve(NonlinearSystem(), x0, [&](int, double, const Eigen::VectorXd& x) {
        out.insert(out.end(), x.data(), x.data() + x.size());
      });
  EXPECT_TRUE(s.ok()) << s.BriefReport();
  return out;
}

// Reset of every history (and of every method's state): a solver's second run, after a run from
// another initial state, has the bits of a fresh solver's run. N = 700 spans three levels of the
// fast history's blocks of 64 and the soe history's modes.
TEST(EveryHistory, SolverIsReusableAcrossRuns) {
  for (const std::string& history : HistoryAlgorithmNames()) {
    for (const std::string& method : MethodNames()) {
      SCOPED_TRACE(testing::Message() << history << " " << method);
      FdeOptions options;
      options.alpha = 0.6;
      options.final_time_s = 5.0;
      options.step_s = 5.0 / 700;
      options.history = HistoryAlgorithmFromName(history);
      options.method = MethodFromName(method);
      FdeSolver fresh(options, 3), reused(options, 3);
      const std::vector<double> other = States(reused, Eigen::Vector3d(-0.3, 0.4, 0.2));
      const std::vector<double> second = States(reused, NonlinearX0());
      const std::vector<double> first = States(fresh, NonlinearX0());
      ASSERT_EQ(second.size(), 3u * 701);
      EXPECT_NE(other, first);
      EXPECT_EQ(second, first);
    }
  }
}

// Classical methods at a = 1, written out independently: explicit Euler, the trapezoidal rule, and
// the Adams-Bashforth-Moulton PECE pair in the integral form of Diethelm-Ford-Freed:
//   xp_n = x0 + h sum_{j<n} f_j,   x_n = x0 + h (f_0/2 + sum_{0<j<n} f_j + f(xp_n)/2),
// with f_j = f(t_j, x_j) at the corrected points. (It is not Heun's method, whose history holds
// f at the predicted points; both are order 2.)
std::vector<Eigen::VectorXd> Classical(const std::string& method, double h, int steps) {
  const FdeSystem s = NonlinearSystem();
  const Eigen::VectorXd x0 = NonlinearX0();
  Eigen::VectorXd x = x0, f(3), g(3), xp(3), f0(3);
  Eigen::VectorXd f_sum = Eigen::VectorXd::Zero(3);  // sum_{j<n} f_j
  std::vector<Eigen::VectorXd> out = {x};
  s.rhs(0.0, x0, f0);
  for (int n = 0; n < steps; ++n) {
    const double t = n * h;
    s.rhs(t, x, f);
    f_sum += f;
    if (method == "pi1-explicit") {
      x = x + h * f;
    } else if (method == "pece") {
      xp = x0 + h * f_sum;
      s.rhs(t + h, xp, g);
      x = x0 + h * (f_sum - 0.5 * f0 + 0.5 * g);
    } else {  // trapezoidal rule, fixed point iterated to convergence (h small: contraction)
      xp = x + h * f;
      for (int it = 0; it < 200; ++it) {
        s.rhs(t + h, xp, g);
        xp = x + 0.5 * h * (f + g);
      }
      x = xp;
    }
    out.push_back(x);
  }
  return out;
}

TEST(AlphaOne, ReducesToClassicalRules) {
  for (const char* method : {"pi1-explicit", "pece", "pi2-implicit"}) {
    for (const char* history : {"direct", "fast", "soe"}) {
      SCOPED_TRACE(testing::Message() << method << " " << history);
      FdeOptions options;
      options.alpha = 1.0;
      options.method = MethodFromName(method);
      options.history = HistoryAlgorithmFromName(history);
      options.final_time_s = 4.0;
      options.step_s = 4.0 / 400;
      const auto fde = Trajectory(options, NonlinearSystem(), NonlinearX0());
      const auto ode = Classical(method, options.step_s, 400);
      ASSERT_EQ(fde.size(), ode.size());
      for (size_t n = 0; n < fde.size(); ++n) {
        EXPECT_LE((fde[n] - ode[n]).lpNorm<Eigen::Infinity>(), 1e-11) << "step " << n;
      }
    }
  }
}

TEST(Observer, SeesEveryGridPointOnce) {
  FdeOptions options;
  options.alpha = 0.5;
  options.final_time_s = 1.0;
  options.step_s = 0.01;
  FdeSolver solver(options, 3);
  std::vector<int> indices;
  std::vector<double> times;
  const SolveSummary s =
      solver.Solve(NonlinearSystem(), NonlinearX0(), [&](int n, double t, const Eigen::VectorXd&) {
        indices.push_back(n);
        times.push_back(t);
      });
  ASSERT_EQ(indices.size(), 101u);
  for (int n = 0; n <= 100; ++n) {
    EXPECT_EQ(indices[n], n);
    EXPECT_DOUBLE_EQ(times[n], n * 0.01);
  }
  EXPECT_EQ(s.steps, 100);
  EXPECT_EQ(s.rhs_evaluations, 1 + 2 * 100);  // PECE: predictor-evaluation and final evaluation
}

TEST(Status, BlowUpIsReportedAsDivergedWithItsTime) {
  // D y = y^2, y(0) = 1: y = 1 / (1 - t) blows up at t = 1.
  FdeSystem s;
  s.dim = 1;
  s.rhs = [](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) { dx[0] = x[0] * x[0]; };
  FdeOptions options;
  options.alpha = 1.0;
  options.final_time_s = 2.0;
  options.step_s = 1e-4;
  options.divergence_bound = 1e6;
  FdeSolver solver(options, 1);
  const SolveSummary summary = solver.Solve(s, Eigen::VectorXd::Ones(1));
  EXPECT_EQ(summary.status, SolveStatus::kDiverged);
  EXPECT_GT(summary.failure_time_s, 0.98);
  EXPECT_LT(summary.failure_time_s, 1.02);
  EXPECT_NE(summary.BriefReport().find("diverged at t = "), std::string::npos);
}

TEST(Status, NewtonFailureEndsTheRunWithAStatus) {
  const VerificationProblem p = MakeVerificationProblem("diethelm", 0.5);
  FdeOptions options;
  options.alpha = 0.5;
  options.method = Method::kPi2Implicit;
  options.step_s = 0.05;
  options.newton_max_iterations = 1;  // one Newton step cannot meet 1e-14 on this nonlinear rhs
  options.newton_tolerance = 1e-14;
  options.newton_retry_iterations = 0;  // and no damped retry
  FdeSolver solver(options, 1);
  const SolveSummary summary = solver.Solve(p.system, p.x0);
  EXPECT_EQ(summary.status, SolveStatus::kSolverFailed);
  EXPECT_NE(summary.message.find("Newton"), std::string::npos);
  EXPECT_LT(summary.steps, 20);
}

// The same run with the damped retry (a fresh Jacobian at every iterate): every step the
// one-iteration simplified Newton fails is solved, and the run matches full Newton's solution.
TEST(Status, DampedRetrySolvesTheStepsTheSimplifiedIterationFails) {
  const VerificationProblem p = MakeVerificationProblem("diethelm", 0.5);
  FdeOptions options;
  options.alpha = 0.5;
  options.method = Method::kPi2Implicit;
  options.step_s = 0.05;
  options.newton_tolerance = 1e-14;
  std::vector<double> reference;
  FdeSolver(options, 1).Solve(p.system, p.x0, [&](int, double, const Eigen::VectorXd& x) {
    reference.push_back(x[0]);
  });
  options.newton_max_iterations = 1;
  std::vector<double> retried;
  const SolveSummary summary =
      FdeSolver(options, 1).Solve(p.system, p.x0, [&](int, double, const Eigen::VectorXd& x) {
        retried.push_back(x[0]);
      });
  ASSERT_TRUE(summary.ok()) << summary.BriefReport();
  EXPECT_GT(summary.newton_retries, 0);
  ASSERT_EQ(retried.size(), reference.size());
  for (size_t i = 0; i < reference.size(); ++i) EXPECT_NEAR(retried[i], reference[i], 1e-12) << i;
}

TEST(Newton, SimplifiedNewtonReusesTheFactorisationAndAgreesWithFullNewton) {
  // Linear problem: the iteration matrix never changes, so one factorisation serves every step.
  const VerificationProblem relax = MakeVerificationProblem("relaxation", 0.6, 2.0);
  FdeOptions options;
  options.alpha = 0.6;
  options.method = Method::kPi2Implicit;
  options.step_s = 1.0 / 400;
  const SolveSummary reused = FdeSolver(options, 1).Solve(relax.system, relax.x0);
  EXPECT_EQ(reused.jacobian_evaluations, 1);
  options.reuse_jacobian = false;
  const SolveSummary full = FdeSolver(options, 1).Solve(relax.system, relax.x0);
  EXPECT_GE(full.jacobian_evaluations, 400);
  // Nonlinear problem: both iterations converge to the same trajectory.
  const VerificationProblem p = MakeVerificationProblem("diethelm", 0.7);
  options.alpha = 0.7;
  std::vector<double> a, b;
  for (bool reuse : {true, false}) {
    options.reuse_jacobian = reuse;
    auto& out = reuse ? a : b;
    const SolveSummary s =
        FdeSolver(options, 1).Solve(p.system, p.x0, [&](int, double, const Eigen::VectorXd& x) {
          out.push_back(x[0]);
        });
    ASSERT_TRUE(s.ok()) << s.BriefReport();
    if (reuse) {
      EXPECT_LT(s.jacobian_evaluations, 400);  // fewer than one per step
    }
  }
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) EXPECT_NEAR(a[k], b[k], 1e-11) << k;
}

// pi2-implicit with the system's Jacobian and with finite differences (no Jacobian given): both
// runs finish, the analytic one calls the Jacobian, the other does not have one and spends rhs
// evaluations on the differences, and the trajectories agree at every grid point and with the
// exact solution (max error 3.2e-5 at h = 1/200).
TEST(Status, FiniteDifferenceJacobianMatchesAnalytic) {
  const VerificationProblem p = MakeVerificationProblem("diethelm", 0.7);
  FdeOptions options;
  options.alpha = 0.7;
  options.method = Method::kPi2Implicit;
  options.step_s = 1.0 / 200;
  int analytic_calls = 0;
  FdeSystem with_jacobian = p.system;
  with_jacobian.jacobian = [&](double t, const Eigen::VectorXd& x, Eigen::MatrixXd& j) {
    ++analytic_calls;
    p.system.jacobian(t, x, j);
  };
  FdeSystem without_jacobian = p.system;
  without_jacobian.jacobian = nullptr;
  std::vector<double> t_grid, a, b;
  const SolveSummary analytic =
      FdeSolver(options, 1)
          .Solve(with_jacobian, p.x0, [&](int, double t, const Eigen::VectorXd& x) {
            t_grid.push_back(t);
            a.push_back(x[0]);
          });
  const SolveSummary differences =
      FdeSolver(options, 1)
          .Solve(without_jacobian, p.x0,
                 [&](int, double, const Eigen::VectorXd& x) { b.push_back(x[0]); });
  ASSERT_TRUE(analytic.ok()) << analytic.BriefReport();
  ASSERT_TRUE(differences.ok()) << differences.BriefReport();
  ASSERT_EQ(a.size(), 201u);  // t = 0, h, ..., 1
  ASSERT_EQ(b.size(), a.size());
  EXPECT_GT(analytic_calls, 0);
  EXPECT_EQ(analytic.jacobian_evaluations, analytic_calls);
  EXPECT_GT(differences.jacobian_evaluations, 0);
  EXPECT_GT(differences.rhs_evaluations, analytic.rhs_evaluations);
  double max_error = 0.0;
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_NEAR(a[k], b[k], 1e-11) << "t = " << t_grid[k];
    max_error = std::max(max_error, std::abs(a[k] - p.exact(t_grid[k])));
  }
  EXPECT_LT(max_error, 1e-4) << "both runs are far from the exact solution";
}

void ExpectInvalid(const FdeOptions& options, const std::string& fragment) {
  const std::string problems = options.Validate().Lines();
  EXPECT_NE(problems.find(fragment), std::string::npos) << "got: " << problems;
  EXPECT_THROW(FdeSolver(options, 2), std::invalid_argument);
}

// Validate() returns structured problems: each names its field, and every problem is reported.
TEST(BadInput, OptionsReportEveryProblemWithItsField) {
  FdeOptions o;
  o.alpha = 2.0;
  o.corrector_passes = 0;
  o.divergence_bound = -1;
  const util::Problems problems = o.Validate();
  ASSERT_EQ(problems.size(), 3u) << problems.Lines();
  EXPECT_EQ(problems.list()[0].path, "alpha");
  EXPECT_EQ(problems.list()[0].message, "2 is outside the allowed range (0, 1]");
  EXPECT_EQ(problems.list()[1].path, "corrector_passes");
  EXPECT_EQ(problems.list()[2].path, "divergence_bound");
}

TEST(BadInput, OptionsNameTheFieldAndRange) {
  FdeOptions o;
  o.alpha = 0.0;
  ExpectInvalid(o, "alpha: 0 is outside the allowed range (0, 1]");
  o.alpha = 1.5;
  ExpectInvalid(o, "alpha: 1.5 is outside the allowed range (0, 1]");
  o.alpha = std::nan("");
  ExpectInvalid(o, "alpha: nan is outside");
  o = FdeOptions{};
  o.step_s = 0.0;
  ExpectInvalid(o, "h: 0 must be finite and > 0");
  o = FdeOptions{};
  o.step_s = -1e-3;
  ExpectInvalid(o, "h: -0.001 must be finite and > 0");
  o = FdeOptions{};
  o.final_time_s = -1.0;
  ExpectInvalid(o, "T: -1 must be finite and > 0");
  o = FdeOptions{};
  o.corrector_passes = 0;
  ExpectInvalid(o, "corrector_passes: 0 must be >= 1");
  o = FdeOptions{};
  o.newton_watchdog_steps = -1;
  ExpectInvalid(o, "newton_watchdog_steps: -1 must be >= 0");
  EXPECT_TRUE(FdeOptions{}.Validate().empty());
}

// Names exist only at the IO boundary: every name of the tables maps to its enum and back, and
// an unknown name is refused with the complete list of valid ones.
TEST(BadInput, MethodAndHistoryNamesRoundTripAndUnknownNamesAreRefused) {
  for (const std::string& name : MethodNames()) EXPECT_EQ(MethodName(MethodFromName(name)), name);
  for (const std::string& name : HistoryAlgorithmNames()) {
    EXPECT_EQ(HistoryAlgorithmName(HistoryAlgorithmFromName(name)), name);
  }
  EXPECT_EQ(MethodFromName("pi2-implicit"), Method::kPi2Implicit);
  EXPECT_EQ(HistoryAlgorithmFromName("soe"), HistoryAlgorithm::kSumOfExponentials);
  try {
    MethodFromName("rk4");
    ADD_FAILURE() << "rk4 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "method: unknown solver 'rk4' (valid: pi1-explicit, pece, pi2-implicit)");
  }
  try {
    HistoryAlgorithmFromName("fftw");
    ADD_FAILURE() << "fftw accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "history: unknown algorithm 'fftw' (valid: fast, direct, soe)");
  }
}

TEST(BadInput, InitialStateAndSizesAreChecked) {
  FdeOptions options;
  FdeSolver solver(options, 3);
  Eigen::VectorXd x0 = NonlinearX0();
  x0[1] = std::nan("");
  try {
    solver.Solve(NonlinearSystem(), x0);
    FAIL() << "NaN in x0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("x0[1]: must be finite"), std::string::npos) << e.what();
  }
  try {
    solver.Solve(NonlinearSystem(), Eigen::VectorXd::Zero(2));
    FAIL() << "wrong-size x0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("x0: has 2 entries, must have 3"), std::string::npos);
  }
  FdeSolver small(options, 2);
  EXPECT_THROW(small.Solve(NonlinearSystem(), Eigen::VectorXd::Zero(2)), std::invalid_argument);
  EXPECT_THROW(MakeVerificationProblem("lorenz", 0.5), std::invalid_argument);
  EXPECT_THROW(MakeVerificationProblem("relaxation", 1.2), std::invalid_argument);
}

}  // namespace
}  // namespace fotune::fde
