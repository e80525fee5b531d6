#include "tuning/ceres_backend.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/model/closed_loop.h"
#include "sim/model/simulation.h"
#include "tuning/conditions.h"
#include "tuning/objective.h"
#include "tuning/optimizer.h"
#include "tuning/problem.h"
#include "tuning/space.h"

namespace fotune::tuning {
namespace {

// Rosenbrock residuals r = (10 (x2 - x1^2), 1 - x1) on [-2, 2] x [-2, 0.5]: the bound x2 <= 0.5
// is active at the optimum x1 = root of 400 x^3 - 198 x - 2 (d/dx1 of the cost at x2 = 0.5).
BoxLeastSquares BoundedRosenbrock() {
  BoxLeastSquares p;
  p.dimension = 2;
  p.num_residuals = 2;
  p.lower = {-2.0, -2.0};
  p.upper = {2.0, 0.5};
  p.residuals = [](const std::vector<double>& x, const EvaluationContext&, double* r) {
    r[0] = 10.0 * (x[1] - x[0] * x[0]);
    r[1] = 1.0 - x[0];
    return true;
  };
  return p;
}

double RosenbrockBoundOptimum() {
  long double x = 0.75L;
  for (int i = 0; i < 50; ++i) x -= (400 * x * x * x - 198 * x - 2) / (1200 * x * x - 198);
  return static_cast<double>(x);
}

CeresOptions Tight() {
  CeresOptions o;
  o.max_iterations = 200;
  o.max_evaluations = 5000;
  o.function_tolerance = 1e-15;
  o.gradient_tolerance = 1e-14;
  o.parameter_tolerance = 1e-14;
  o.threads = 1;
  return o;
}

// A 6-coordinate problem with 2000 smooth residuals and a known Jacobian.
BoxLeastSquares Smooth(std::vector<std::vector<double>>* points = nullptr,
                       std::mutex* mutex = nullptr) {
  BoxLeastSquares p;
  p.dimension = 6;
  p.num_residuals = 2000;
  p.lower.assign(6, -3.0);
  p.upper.assign(6, 3.0);
  p.residuals = [points, mutex](const std::vector<double>& x, const EvaluationContext&, double* r) {
    if (points != nullptr) {
      std::lock_guard<std::mutex> lock(*mutex);
      points->push_back(x);
    }
    for (int i = 0; i < 2000; ++i) {
      const double t = 0.001 * i;
      double s = 0.0;
      for (int j = 0; j < 6; ++j) s += std::sin((j + 1) * t + x[j]) * x[j];
      r[i] = s - std::cos(t);
    }
    return true;
  };
  return p;
}

double SmoothJacobian(const std::vector<double>& x, int i, int j) {
  const double t = 0.001 * i, a = (j + 1) * t + x[j];
  return std::cos(a) * x[j] + std::sin(a);
}

struct Observed {
  std::vector<double> x;
  int index;
  bool ok;
  double cost;
  bool operator==(const Observed&) const = default;
};

TEST(CeresOptions, Validate) {
  EXPECT_TRUE(CeresOptions{}.Validate().empty());
  CeresOptions o;
  o.max_iterations = 0;
  o.max_evaluations = 0;
  o.relative_step = 0.5;
  o.threads = -1;
  o.function_tolerance = -1;
  o.gradient_tolerance = std::nan("");
  const std::string v = o.Validate().Lines();
  for (const char* field : {"max_iterations: 0", "max_evaluations: 0", "relative_step: 0.5",
                            "threads: -1", "function_tolerance: -1", "gradient_tolerance: nan"}) {
    EXPECT_NE(v.find(field), std::string::npos) << field << " in " << v;
  }
  EXPECT_EQ(v.find("parameter_tolerance"), std::string::npos);
  o.threads = 1;
  EXPECT_EQ(CeresThreadCount(o, 3), 1);
  o.threads = 16;
  EXPECT_EQ(CeresThreadCount(o, 3), 6);  // at most 2 D probes
  o.threads = 0;
  EXPECT_GE(CeresThreadCount(o, 3), 1);
}

TEST(SolveBoxLeastSquares, EndsOnTheActiveBoundAtTheAnalyticOptimum) {
  const double x1 = RosenbrockBoundOptimum();
  ASSERT_GT(x1 * x1, 0.5);  // the bound is active: d cost / d x2 < 0 there
  const double expected = 100.0 * (0.5 - x1 * x1) * (0.5 - x1 * x1) + (1.0 - x1) * (1.0 - x1);
  const CeresSummary s = SolveBoxLeastSquares(BoundedRosenbrock(), {-1.2, 1.0}, Tight());
  EXPECT_EQ(s.x0, (std::vector<double>{-1.2, 0.5}));  // clamped into the box
  EXPECT_EQ(s.termination_type, "CONVERGENCE") << s.termination;
  EXPECT_NEAR(s.x[0], x1, 1e-6) << s.FullReport();
  EXPECT_EQ(s.x[1], 0.5);
  EXPECT_NEAR(s.best.cost, expected, 1e-10);
  EXPECT_NEAR(s.final_cost, expected, 1e-10);
  EXPECT_NEAR(s.best.x[0], x1, 1e-6);
  EXPECT_NEAR(s.initial_cost, 100.0 * std::pow(0.5 - 1.44, 2) + 2.2 * 2.2, 1e-12);
  EXPECT_TRUE(s.feasible);
  EXPECT_GT(s.iterations, 3);
  EXPECT_LT(s.iterations, 60) << s.FullReport();  // 42: a local minimum with x2 held, then on
  EXPECT_EQ(s.failed_simulations, 0);
  EXPECT_EQ(s.active_upper, std::vector<int>{1});
  EXPECT_TRUE(s.active_lower.empty());
  EXPECT_GE(s.phases, 2);
  EXPECT_NE(s.FullReport().find("x[1] at its upper bound"), std::string::npos);
  EXPECT_NE(s.BriefReport().find("CONVERGENCE"), std::string::npos);
  EXPECT_NE(s.FullReport().find("x[1]"), std::string::npos);
}

// r = (3 (x1 - x2), x1 - 0.5) on [0, 1] x [-1, 1]: the optimum (0.5, 0.5) is interior, but from
// (0, -1) the cost first decreases across x1 = 0, so x1 is held there and must be released.
TEST(SolveBoxLeastSquares, ReleasesABoundThatStopsBeingActive) {
  BoxLeastSquares p;
  p.dimension = 2;
  p.num_residuals = 2;
  p.lower = {0.0, -1.0};
  p.upper = {1.0, 1.0};
  p.residuals = [](const std::vector<double>& x, const EvaluationContext&, double* r) {
    r[0] = 3.0 * (x[0] - x[1]);
    r[1] = x[0] - 0.5;
    return true;
  };
  const CeresSummary s = SolveBoxLeastSquares(p, {0.0, -1.0}, Tight());
  EXPECT_EQ(s.termination_type, "CONVERGENCE") << s.FullReport();
  EXPECT_NEAR(s.x[0], 0.5, 1e-8);
  EXPECT_NEAR(s.x[1], 0.5, 1e-8);
  EXPECT_NEAR(s.best.cost, 0.0, 1e-14);
  EXPECT_TRUE(s.active_lower.empty());
  EXPECT_TRUE(s.active_upper.empty());
  EXPECT_EQ(s.phases, 3) << s.FullReport();  // free, x1 held, free again
}

TEST(DifferenceJacobian, ParallelEqualsSerialBitForBit) {
  const std::vector<double> x = {0.3, -1.1, 2.0, 0.0, -0.25, 1.7};
  std::vector<double> r1, j1;
  std::vector<std::vector<Observed>> orders;
  for (int threads : {1, 2}) {
    BoxLeastSquares p = Smooth();
    std::vector<Observed> order;
    p.observer = [&](const std::vector<double>& at_x, const EvaluationContext& at, bool ok,
                     double cost) {
      order.push_back({at_x, at.index, ok, cost});
      EXPECT_GE(at.workspace, 0);
      EXPECT_LT(at.workspace, threads);
    };
    CeresOptions o;
    o.threads = threads;
    std::vector<double> r, j;
    ASSERT_TRUE(DifferenceJacobian(p, x, o, r, j));
    ASSERT_EQ(j.size(), 2000u * 6u);
    if (threads == 1) {
      r1 = r;
      j1 = j;
      for (int i = 0; i < 2000; i += 37) {
        for (int c = 0; c < 6; ++c) {
          EXPECT_NEAR(j[static_cast<size_t>(i * 6 + c)], SmoothJacobian(x, i, c), 1e-7)
              << i << ", " << c;
        }
      }
    } else {
      EXPECT_EQ(r, r1);
      EXPECT_EQ(j, j1) << threads << " threads";  // exact comparison of every double
    }
    orders.push_back(order);
  }
  ASSERT_EQ(orders[0].size(), 13u);  // centre, then plus/minus per column
  for (size_t k = 0; k < orders[0].size(); ++k) EXPECT_EQ(orders[0][k].index, static_cast<int>(k));
  EXPECT_EQ(orders[1], orders[0]);
}

TEST(DifferenceJacobian, StencilStaysInTheBox) {
  std::vector<std::vector<double>> points;
  std::mutex mutex;
  BoxLeastSquares p = Smooth(&points, &mutex);
  std::vector<double> x = {3.0, -3.0, 2.99995, 0.0, 0.0, 0.0};  // on and near bounds
  std::vector<double> r, j;
  CeresOptions o;
  o.threads = 2;
  ASSERT_TRUE(DifferenceJacobian(p, x, o, r, j));
  EXPECT_EQ(points.size(), 11u);  // columns 0 and 1 need one probe each
  for (const auto& point : points) {
    for (int c = 0; c < 6; ++c) {
      EXPECT_GE(point[c], -3.0);
      EXPECT_LE(point[c], 3.0);
    }
  }
  for (int i = 0; i < 2000; i += 101) {
    for (int c = 0; c < 3; ++c) {  // one-sided (first order) and clipped columns
      EXPECT_NEAR(j[static_cast<size_t>(i * 6 + c)], SmoothJacobian(x, i, c), 2e-3)
          << i << ", " << c;
    }
  }
  EXPECT_THROW(DifferenceJacobian(p, {3.1, 0, 0, 0, 0, 0}, o, r, j), std::invalid_argument);
}

TEST(DifferenceJacobian, FailedProbeFallsBackToOneSided) {
  BoxLeastSquares p = Smooth();
  const auto inner = p.residuals;
  p.residuals = [inner](const std::vector<double>& x, const EvaluationContext& at, double* r) {
    if (at.index == 1) return false;  // column 0, plus
    return inner(x, at, r);
  };
  const std::vector<double> x = {0.3, -1.1, 2.0, 0.0, -0.25, 1.7};
  std::vector<double> r, j;
  CeresOptions o;
  o.threads = 2;
  ASSERT_TRUE(DifferenceJacobian(p, x, o, r, j));
  for (int i = 0; i < 2000; i += 101) {
    EXPECT_NEAR(j[static_cast<size_t>(i * 6)], SmoothJacobian(x, i, 0), 2e-3) << i;
  }
  // Both sides of a column fail: the evaluation fails.
  p.residuals = [inner](const std::vector<double>& x, const EvaluationContext& at, double* r) {
    if (at.index == 3 || at.index == 4) return false;
    return inner(x, at, r);
  };
  EXPECT_FALSE(DifferenceJacobian(p, x, o, r, j));
}

TEST(SolveBoxLeastSquares, SameRunAtAnyThreadCount) {
  std::vector<std::vector<Observed>> histories;
  std::vector<std::vector<double>> finals;
  for (int threads : {1, 2}) {
    BoxLeastSquares p = Smooth();
    std::vector<Observed> history;
    p.observer = [&](const std::vector<double>& x, const EvaluationContext& at, bool ok,
                     double cost) {
      history.push_back({x, at.index, ok, cost});
    };
    CeresOptions o;
    o.threads = threads;
    o.max_iterations = 6;
    const CeresSummary s = SolveBoxLeastSquares(p, {0.5, 0.5, 0.5, 0.5, 0.5, 0.5}, o);
    EXPECT_EQ(s.threads, threads);
    EXPECT_EQ(static_cast<int>(history.size()), s.simulations);
    EXPECT_LT(s.final_cost, s.initial_cost);
    histories.push_back(history);
    finals.push_back(s.x);
  }
  EXPECT_EQ(finals[1], finals[0]);
  EXPECT_EQ(histories[1], histories[0]);
}

// An exception type of our own, to check that the very exception comes out.
struct Boom : std::runtime_error {
  using std::runtime_error::runtime_error;
};

TEST(SolveBoxLeastSquares, ExceptionSurfacesAfterSolve) {
  // Thrown at a trial point (a centre), at a probe inside the parallel loop, by the observer.
  for (int where = 0; where < 3; ++where) {
    BoxLeastSquares p = BoundedRosenbrock();
    const auto inner = p.residuals;
    int centres = 0, column0_minus = 0;
    p.residuals = [&, inner](const std::vector<double>& x, const EvaluationContext& at, double* r) {
      if (where == 0 && at.index == 0 && ++centres == 3) throw Boom("boom at a trial point");
      if (where == 1 && at.index == 2 && ++column0_minus == 2) throw Boom("boom in a probe");
      return inner(x, at, r);
    };
    int observed = 0;
    if (where == 2) {
      p.observer = [&](const std::vector<double>&, const EvaluationContext&, bool, double) {
        if (++observed == 7) throw Boom("boom in the observer");
      };
    }
    CeresOptions o = Tight();
    o.threads = 2;
    try {
      SolveBoxLeastSquares(p, {-1.2, 1.0}, o);
      ADD_FAILURE() << "no exception, case " << where;
    } catch (const Boom& e) {
      const std::string expected[] = {"boom at a trial point", "boom in a probe",
                                      "boom in the observer"};
      EXPECT_EQ(e.what(), expected[where]);
    }
  }
}

TEST(SolveBoxLeastSquares, FailedTrialPointIsRejectedAndTheSolverContinues) {
  BoxLeastSquares p = BoundedRosenbrock();
  const auto inner = p.residuals;
  int refused = 0;
  const std::vector<double> start = {-1.2, 0.5};
  p.residuals = [&, inner](const std::vector<double>& x, const EvaluationContext& at, double* r) {
    if (at.index == 0 && x != start && refused < 2) {  // the first two trial points
      ++refused;
      return false;
    }
    return inner(x, at, r);
  };
  const CeresSummary s = SolveBoxLeastSquares(p, start, Tight());
  EXPECT_EQ(refused, 2);
  EXPECT_EQ(s.failed_simulations, 2);
  EXPECT_GE(s.unsuccessful_iterations, 2);
  EXPECT_EQ(s.termination_type, "CONVERGENCE") << s.termination;
  EXPECT_NEAR(s.x[0], RosenbrockBoundOptimum(), 1e-6);
  EXPECT_EQ(s.x[1], 0.5);
}

TEST(SolveBoxLeastSquares, FailedStartIsAFailure) {
  BoxLeastSquares p = BoundedRosenbrock();
  p.residuals = [](const std::vector<double>&, const EvaluationContext&, double*) { return false; };
  const CeresSummary s = SolveBoxLeastSquares(p, {0.0, 0.0}, Tight());
  EXPECT_EQ(s.termination_type, "FAILURE");
  EXPECT_FALSE(s.feasible);
  EXPECT_TRUE(std::isnan(s.initial_cost));
  EXPECT_EQ(s.simulations, 1);
}

TEST(SolveBoxLeastSquares, StopsWithinTheSimulationBudget) {
  CeresOptions o = Tight();
  o.max_evaluations = 23;
  const CeresSummary s = SolveBoxLeastSquares(BoundedRosenbrock(), {-1.2, 1.0}, o);
  EXPECT_EQ(s.termination_type, "BUDGET") << s.termination;
  EXPECT_LE(s.simulations, 23);
  EXPECT_GT(s.simulations, 23 - 5);
  EXPECT_LT(s.final_cost, s.initial_cost);
}

TEST(SolveBoxLeastSquares, RejectsInvalidInput) {
  BoxLeastSquares p = BoundedRosenbrock();
  EXPECT_THROW(SolveBoxLeastSquares(p, {0.0}, Tight()), std::invalid_argument);
  EXPECT_THROW(SolveBoxLeastSquares(p, {0.0, std::nan("")}, Tight()), std::invalid_argument);
  CeresOptions bad = Tight();
  bad.relative_step = 0;
  EXPECT_THROW(SolveBoxLeastSquares(p, {0.0, 0.0}, bad), std::invalid_argument);
  p.upper[1] = -2.0;
  EXPECT_THROW(SolveBoxLeastSquares(p, {0.0, 0.0}, Tight()), std::invalid_argument);
  p = BoundedRosenbrock();
  p.residuals = nullptr;
  EXPECT_THROW(SolveBoxLeastSquares(p, {0.0, 0.0}, Tight()), std::invalid_argument);
}

// The paper's case over [0, 2 s] with h = 2e-3, in a 3-coordinate space: shared c, zeta, zeta1
// (b01, for one, does not change the ISE over 2 s at all).
// `extra_parameters`: more entries of the space's "parameters" array (JSON text, leading comma).
TuningProblem SmallPaperProblem(ConstraintOptions constraints = {},
                                const std::string& extra_parameters = "") {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  const std::string dir = root != nullptr ? root : ".";
  io::CaseSpec spec = io::LoadCaseFile(dir + "/studies/cases/paper_chua.json");
  spec.solver.final_time_s = 2.0;
  spec.solver.step_s = 2e-3;
  const model::GainSet gains = io::LoadGainFile(dir + "/studies/gains/paper.json");
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "c", "shared": true, "lower": 0.5, "upper": 20, "scale": "log"},
      {"name": "zeta", "shared": true, "lower": 0.005, "upper": 0.5, "scale": "log"},
      {"name": "zeta1", "shared": true, "lower": 0.1, "upper": 10, "scale": "log"})" +
                                                            extra_parameters + "]}"),
                                      gains);
  return TuningProblem(spec, space, Objective(), std::move(constraints));
}

// The ab_i and bb_i margins of `gains` computed here from CheckConditions' raw margins and the
// normalisation of feasibility.h, m / (2 G - m) with G = a_i for ab_i and etab_i / (2 eta_i) for
// bb_i, in the order ab1..abn, bb1..bbn.
std::vector<std::pair<std::string, double>> AbBbMargins(const model::GainSet& gains) {
  const ConditionReport report = CheckConditions(gains);
  std::vector<std::pair<std::string, double>> out;
  for (size_t i = 0; i < report.ab.size(); ++i) {
    const double g = gains.a[i], m = report.ab[i];
    out.emplace_back("ab" + std::to_string(i + 1), m / (2.0 * g - m));
  }
  for (size_t i = 0; i < report.bb.size(); ++i) {
    const double g = gains.etab[i] / (2.0 * gains.eta[i]), m = report.bb[i];
    out.emplace_back("bb" + std::to_string(i + 1), m / (2.0 * g - m));
  }
  return out;
}

// EvaluateWithResiduals against a separate model::Simulate of the same gains and the conditions
// module: ISE residuals sqrt(w_k) S_1(t_k) with trapezoidal weights (h/2 at both ends, h between)
// whose squares sum to the run's metrics.ise, then one residual sqrt(penalty_weight) min(0, m)
// per condition; cost, margins, constraints and feasibility from the same margins.
TEST(EvaluateWithResiduals, AgreesWithASeparateSimulationAndTheConditions) {
  for (ConstraintMode mode : {ConstraintMode::kHard, ConstraintMode::kPenalty}) {
    SCOPED_TRACE(ConstraintModeName(mode));
    ConstraintOptions c;
    c.conditions = {"ab1", "ab2", "ab3", "bb1", "bb2", "bb3"};
    c.mode = mode;
    const TuningProblem problem = SmallPaperProblem(c);
    const io::CaseSpec& spec = problem.spec();
    const int steps = spec.solver.NumSteps();
    const double h = spec.solver.step_s;
    ASSERT_EQ(problem.ResidualCount(), steps + 1 + 6);
    TuningProblem::Workspace ws;
    for (const std::vector<double>& x :
         {problem.space().FromGains(problem.space().base()),
          std::vector<double>{std::log(0.6), std::log(0.4), std::log(5.0)}}) {
      std::vector<double> r(static_cast<size_t>(problem.ResidualCount()), std::nan(""));
      bool ok = false;
      const Evaluation e = EvaluateWithResiduals(problem, x, ws, r.data(), ok);
      ASSERT_TRUE(ok);
      ASSERT_FALSE(e.failed) << e.failure;

      const model::GainSet gains = problem.space().ToGains(x);
      const model::ClosedLoop loop(spec.plant, gains, spec.reference, spec.alpha,
                                   model::FilterKind::kNonlinear);
      model::SimulationOptions no_trace;
      no_trace.record_trace = false;
      const model::SimulationResult run = model::Simulate(loop, spec.x0, spec.solver, no_trace);
      ASSERT_TRUE(run.solve.ok()) << run.solve.BriefReport();
      const std::vector<double>& s1 = run.series.s1;
      ASSERT_EQ(s1.size(), static_cast<size_t>(steps) + 1);
      const double ise = run.metrics.ise;
      ASSERT_GT(ise, 0.0);
      double sum = 0.0;
      for (int k = 0; k <= steps; ++k) {
        const double weight = (k == 0 || k == steps) ? 0.5 * h : h;
        const double expected = std::sqrt(weight) * s1[static_cast<size_t>(k)];
        EXPECT_NEAR(r[static_cast<size_t>(k)], expected, 1e-14 * (1.0 + std::abs(expected)))
            << "k = " << k;
        sum += r[static_cast<size_t>(k)] * r[static_cast<size_t>(k)];
      }
      EXPECT_NEAR(sum, ise, 1e-12 * ise);
      EXPECT_NEAR(e.objective, ise, 1e-12 * ise);
      ASSERT_EQ(e.parts.size(), 1u);
      EXPECT_EQ(e.parts[0].first, "ise");
      EXPECT_NEAR(e.parts[0].second, ise, 1e-12 * ise);

      const auto margins = AbBbMargins(gains);
      ASSERT_EQ(e.margins.size(), margins.size());
      double penalty = 0.0;
      bool all_hold = true;
      for (size_t k = 0; k < margins.size(); ++k) {
        const auto& [name, m] = margins[k];
        EXPECT_EQ(e.margins[k].first, name);
        EXPECT_NEAR(e.margins[k].second, m, 1e-14) << name;
        EXPECT_NEAR(r[static_cast<size_t>(steps) + 1 + k],
                    std::sqrt(c.penalty_weight) * std::min(0.0, m), 1e-12)
            << name;
        penalty += std::min(0.0, m) * std::min(0.0, m);
        all_hold = all_hold && m > 0.0;
      }
      ASSERT_GT(penalty,
                0.0);  // the paper's bb_i fail (docs/model.md 7), so the penalty is not void
      EXPECT_EQ(e.feasible, all_hold);
      if (mode == ConstraintMode::kPenalty) {
        EXPECT_NEAR(e.cost, ise + c.penalty_weight * penalty, 1e-12 * e.cost);
        EXPECT_TRUE(e.constraints.empty());
      } else {
        EXPECT_NEAR(e.cost, ise, 1e-12 * ise);
        ASSERT_EQ(e.constraints.size(), margins.size());
        for (size_t k = 0; k < margins.size(); ++k) {
          EXPECT_NEAR(e.constraints[k], -margins[k].second, 1e-14) << margins[k].first;
        }
      }
    }
  }
}

TEST(RunCeres, SmallPaperProblemDecreasesTheCost) {
  const TuningProblem problem = SmallPaperProblem();
  const std::vector<double> x0 = problem.space().FromGains(problem.space().base());
  TuningProblem::Workspace ws;
  const Evaluation start = problem.Evaluate(x0, ws);
  ASSERT_FALSE(start.failed) << start.failure;
  CeresOptions o;
  o.max_iterations = 4;
  o.threads = 2;
  Tracker tracker;
  const CeresSummary s = RunCeres(problem, x0, o, tracker);
  EXPECT_NEAR(s.initial_cost, start.cost, 1e-9 * start.cost);
  EXPECT_LT(s.best.cost, start.cost);
  EXPECT_LT(s.best.cost, 0.9 * start.cost) << s.FullReport();
  EXPECT_LT(s.final_cost, start.cost);
  EXPECT_TRUE(s.feasible);  // no constraints
  EXPECT_LE(s.iterations, 4);
  EXPECT_GT(s.successful_iterations, 0);
  EXPECT_EQ(tracker.count(), s.simulations);  // every simulation recorded, none beyond
  EXPECT_LE(s.simulations, o.max_evaluations);
  Evaluation tracked;
  ASSERT_TRUE(tracker.Best(tracked));
  EXPECT_EQ(tracked.x, s.best.x);
  EXPECT_EQ(tracked.cost, s.best.cost);
  ASSERT_EQ(s.point.size(), 3u);
  EXPECT_EQ(s.point[0].first, "c[*]");
  EXPECT_NEAR(s.point[1].second, std::exp(s.best.x[1]), 1e-9 * s.point[1].second);
  EXPECT_NE(s.FullReport().find("ise"), std::string::npos);
}

TEST(RunCeres, SameRunAtAnyThreadCount) {
  const TuningProblem problem = SmallPaperProblem();
  const std::vector<double> x0 = problem.space().FromGains(problem.space().base());
  std::vector<std::vector<Evaluation>> histories;
  for (int threads : {1, 2}) {
    CeresOptions o;
    o.max_iterations = 2;
    o.threads = threads;
    Tracker tracker;
    const CeresSummary s = RunCeres(problem, x0, o, tracker);
    EXPECT_EQ(s.threads, threads);
    histories.push_back(tracker.History());
  }
  ASSERT_EQ(histories[0].size(), histories[1].size());
  for (size_t k = 0; k < histories[0].size(); ++k) {
    EXPECT_EQ(histories[0][k].x, histories[1][k].x) << k;
    EXPECT_EQ(histories[0][k].cost, histories[1][k].cost) << k;  // bit for bit
  }
}

// With the stability conditions ab, bb as penalties and b01 (which moves bb_i only) free: the
// reported margins are those of the conditions module at the reported point (gains rebuilt from
// the natural values in s.point, not through the space), and feasibility is their sign.
TEST(RunCeres, ReportsMarginsAndFeasibilityHonestly) {
  ConstraintOptions c;
  c.conditions = {"ab1", "ab2", "ab3", "bb1", "bb2", "bb3"};
  const TuningProblem problem =
      SmallPaperProblem(c, R"(, {"name": "b01", "lower": 1, "upper": 100, "scale": "log"})");
  CeresOptions o;
  o.max_iterations = 2;
  o.threads = 2;
  Tracker tracker;
  const CeresSummary s =
      RunCeres(problem, problem.space().FromGains(problem.space().base()), o, tracker);
  ASSERT_FALSE(s.best.failed) << s.best.failure;
  ASSERT_EQ(s.point.size(), 4u);
  model::GainSet gains = problem.space().base();
  for (const auto& [label, value] : s.point) {
    if (label == "c[*]") {
      gains.c.assign(gains.c.size(), value);
    } else if (label == "zeta[*]") {
      gains.zeta.assign(gains.zeta.size(), value);
    } else if (label == "zeta1[*]") {
      gains.zeta1.assign(gains.zeta1.size(), value);
    } else if (label == "b01") {
      gains.b01 = value;
    } else {
      ADD_FAILURE() << "unexpected coordinate " << label;
    }
  }
  EXPECT_NE(gains.b01, problem.space().base().b01);  // the penalty on bb_i moved it
  const auto margins = AbBbMargins(gains);
  ASSERT_EQ(s.best.margins.size(), margins.size());
  bool all_hold = true;
  double smallest = margins[0].second;
  for (size_t k = 0; k < margins.size(); ++k) {
    EXPECT_EQ(s.best.margins[k].first, margins[k].first);
    EXPECT_NEAR(s.best.margins[k].second, margins[k].second, 1e-9) << margins[k].first;
    all_hold = all_hold && margins[k].second > 0.0;
    smallest = std::min(smallest, margins[k].second);
  }
  EXPECT_EQ(s.feasible, all_hold);
  EXPECT_EQ(s.best.feasible, all_hold);
  EXPECT_NE(s.FullReport().find("ab1"), std::string::npos);
  EXPECT_NE(s.BriefReport().find("smallest margin"), std::string::npos);
}

// Limits on any metric (here max |u|, not a least-squares metric) reach Ceres as penalty
// residuals sqrt(w) min(0, margin) after the objective's residuals, and the verdict judges them:
// max |u| <= 1 is out of reach (infeasible), max |u| <= 1e5 holds (feasible).
TEST(RunCeres, TakesLimitsAsPenaltyResidualsAndTheVerdictJudgesThem) {
  const TuningProblem base = SmallPaperProblem();
  for (const double bound : {1.0, 1e5}) {
    SCOPED_TRACE(bound);
    nlohmann::json objective = nlohmann::json::parse(R"({"terms": [{"metric": "ise"}]})");
    objective["limits"] = {{{"metric", "max_abs_u"}, {"max", bound}}};
    const TuningProblem problem(base.spec(), base.space(), Objective::FromJson(objective), {});
    const int steps = problem.spec().solver.NumSteps();
    ASSERT_EQ(problem.ResidualCount(), steps + 1 + 1);
    ASSERT_EQ(problem.hard_constraint_names(), std::vector<std::string>{"max_abs_u"});
    const std::vector<double> x0 = problem.space().FromGains(problem.space().base());
    TuningProblem::Workspace ws;
    std::vector<double> r(static_cast<size_t>(problem.ResidualCount()));
    bool ok = false;
    const Evaluation e = problem.Evaluate(x0, ws, r.data(), &ok);
    ASSERT_TRUE(ok);
    double max_u = NAN;
    for (const auto& [name, v] : e.metrics) {
      if (name == "max_abs_u") max_u = v;
    }
    ASSERT_GT(max_u, 1.0);
    ASSERT_EQ(e.margins.size(), 1u);
    EXPECT_EQ(e.margins[0].second, (bound - max_u) / bound);
    EXPECT_EQ(r.back(),
              std::sqrt(ConstraintOptions{}.penalty_weight) * std::min(0.0, e.margins[0].second));
    CeresOptions o;
    o.max_iterations = 2;
    o.threads = 2;
    Tracker tracker;
    const CeresSummary s = RunCeres(problem, x0, o, tracker);
    ASSERT_FALSE(s.best.failed) << s.best.failure;
    const bool reachable = bound > 1.0;
    EXPECT_EQ(s.feasible, reachable);
    EXPECT_EQ(s.best.feasible, reachable);
    EXPECT_EQ(JudgeTuning(problem, s.best), reachable ? Verdict::kFeasible : Verdict::kInfeasible);
    EXPECT_NE(s.FullReport().find("max_abs_u"), std::string::npos) << s.FullReport();
  }
}

TEST(RunCeres, RejectsANonLeastSquaresObjective) {
  const TuningProblem base = SmallPaperProblem();
  const TuningProblem problem(
      base.spec(), base.space(),
      Objective::FromJson(nlohmann::json::parse(R"({"terms": [{"metric": "iae"}]})")), {});
  Tracker tracker;
  EXPECT_THROW(RunCeres(problem, problem.space().Midpoint(), CeresOptions{}, tracker),
               std::invalid_argument);
  EXPECT_EQ(tracker.count(), 0);
}

}  // namespace
}  // namespace fotune::tuning
