#include "tuning/step_check.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iterator>
#include <string>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/model/metrics.h"
#include "sim/model/simulation.h"
#include "tests/source_path.h"
#include "tuning/export.h"

namespace fotune::tuning {
namespace {

using fotune::test_support::Source;

// The paper's case over T with step h, the paper's gains, an objective of ISE and control
// energy over [0, T].
struct PaperRun {
  model::GainSet gains;
  TuningProblem problem;
  std::vector<double> x;
};

model::GainSet PaperGains() { return io::LoadGainFile(Source("studies/gains/paper.json")); }

PaperRun PaperSetup(double T, double h, const model::GainSet& gains = PaperGains()) {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = T;
  spec.solver.step_s = h;
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"}]})"),
                                      gains);
  const Objective objective = Objective::FromJson(nlohmann::json::parse(
      R"({"terms": [{"metric": "ise"}, {"metric": "control_energy", "weight": 1e-4}]})"));
  TuningProblem problem(spec, space, objective, ConstraintOptions{});
  std::vector<double> x = problem.space().FromGains(gains);
  return {gains, std::move(problem), std::move(x)};
}

model::SimulationResult Direct(const TuningProblem& problem, const model::GainSet& gains,
                               double h) {
  fde::FdeOptions solver = problem.spec().solver;
  solver.step_s = h;
  const model::ClosedLoop loop(problem.spec().plant, gains, problem.spec().reference,
                               problem.spec().alpha, model::FilterKind::kNonlinear);
  model::SimulationOptions so;
  so.record_trace = false;
  return model::Simulate(loop, problem.spec().x0, solver, so);
}

// The record's numbers against a direct pair of simulations at h and h/2 (the closed loop built
// here, the metrics from the runs' own metric table, u compared at t = k h by hand).
void ExpectRecordMatchesDirectRuns(const PaperRun& s, const StepCheck& c) {
  const double h = s.problem.spec().solver.step_s;
  EXPECT_EQ(c.h, h);
  EXPECT_EQ(c.h_half, h / 2);
  const model::SimulationResult a = Direct(s.problem, s.gains, h);
  const model::SimulationResult b = Direct(s.problem, s.gains, h / 2);
  // Judged: the two terms, then the effort a cost is quoted with.
  ASSERT_EQ(c.metrics.size(), 4u);
  const char* names[4] = {"ise", "control_energy", "max_abs_u", "tv_u"};
  const double direct[4][2] = {{a.metrics.ise, b.metrics.ise},
                               {a.metrics.control_energy, b.metrics.control_energy},
                               {a.metrics.max_abs_u, b.metrics.max_abs_u},
                               {a.metrics.tv_u, b.metrics.tv_u}};
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(c.metrics[k].name, names[k]);
    EXPECT_NEAR(c.metrics[k].at_h, direct[k][0], 1e-12 * direct[k][0]) << k;
    EXPECT_NEAR(c.metrics[k].at_h_half, direct[k][1], 1e-12 * direct[k][1]) << k;
    EXPECT_NEAR(c.metrics[k].rel_change, std::abs(direct[k][0] - direct[k][1]) / direct[k][1],
                1e-9 * c.metrics[k].rel_change + 1e-15)
        << k;
  }
  // Reported: every other metric of the table, once, in table order.
  std::vector<std::string> expected;
  for (const model::MetricInfo& m : model::MetricTable()) {
    if (std::find(std::begin(names), std::end(names), std::string(m.name)) == std::end(names)) {
      expected.push_back(m.name);
    }
  }
  std::vector<std::string> reported;
  for (const StepCheckMetric& m : c.reported) reported.push_back(m.name);
  EXPECT_EQ(reported, expected);
  ASSERT_EQ(b.series.u.size(), 2 * a.series.u.size() - 1);
  double diff = 0, peak = 0;
  for (size_t k = 0; k < a.series.u.size(); ++k) {
    diff = std::max(diff, std::abs(a.series.u[k] - b.series.u[2 * k]));
    peak = std::max(peak, std::max(std::abs(a.series.u[k]), std::abs(b.series.u[2 * k])));
  }
  EXPECT_DOUBLE_EQ(c.u_peak_rel_diff, diff / peak);
}

TEST(StepCheck, PaperGainsAtTheCaseStepAreResolved) {
  const PaperRun s = PaperSetup(1.0, 1e-3);
  const StepCheck c = CheckStep(s.problem, s.x);
  ExpectRecordMatchesDirectRuns(s, c);
  EXPECT_TRUE(c.resolved) << c.Summary();
  EXPECT_EQ(c.tolerance, StepCheckOptions{}.tolerance);
  EXPECT_EQ(VerdictWithStepCheck("feasible", c), "feasible");
  EXPECT_EQ(c.Summary().rfind("step check (h = 0.001 against h/2 = 0.0005): resolved", 0), 0u)
      << c.Summary();
  const nlohmann::json j = c.ToJson();
  EXPECT_EQ(j["metrics"]["ise"][0].get<double>(), c.metrics[0].at_h);
  EXPECT_EQ(j["metrics"]["control_energy"][2].get<double>(), c.metrics[1].rel_change);
  EXPECT_EQ(j["resolved"], true);
  EXPECT_FALSE(j.contains("failure"));
  // A tolerance below the measured changes makes the same runs unresolved.
  StepCheckOptions strict;
  strict.tolerance = std::max(c.u_peak_rel_diff, c.metrics[0].rel_change) / 2;
  const StepCheck tight = CheckStep(s.problem, s.x, strict);
  EXPECT_FALSE(tight.resolved);
  EXPECT_EQ(tight.u_peak_rel_diff, c.u_peak_rel_diff);
  EXPECT_EQ(VerdictWithStepCheck("feasible", tight), "feasible, step_unresolved");
  EXPECT_EQ(tight.Summary().rfind("STEP UNRESOLVED", 0), 0u) << tight.Summary();
}

// A filter time constant zeta_1 near h makes the control ring at h = 1e-3: the check says so.
TEST(StepCheck, AStiffFilterIsUnresolvedAtTheCaseStep) {
  model::GainSet stiff = PaperGains();
  stiff.zeta[0] = 1e-3;
  const PaperRun s = PaperSetup(1.0, 1e-3, stiff);
  const StepCheck c = CheckStep(s.problem, s.x);
  ExpectRecordMatchesDirectRuns(s, c);
  EXPECT_FALSE(c.resolved) << c.Summary();
  EXPECT_GT(c.u_peak_rel_diff, 0.1);
}

// The peak slope of u sits in the first step and grows as h shrinks (u' behaves like t^(a-1) at
// 0): reported, never judged, unless a limit names it; then the paper's gains are unresolved.
TEST(StepCheck, TheSlopeOfUIsJudgedOnlyWhenALimitNamesIt) {
  const PaperRun s = PaperSetup(1.0, 1e-3);
  const StepCheck c = CheckStep(s.problem, s.x);
  EXPECT_TRUE(c.resolved) << c.Summary();
  const auto slope =
      std::find_if(c.reported.begin(), c.reported.end(),
                   [](const StepCheckMetric& m) { return m.name == "max_abs_du_dt"; });
  ASSERT_NE(slope, c.reported.end());
  EXPECT_GT(slope->at_h_half, slope->at_h);
  EXPECT_GT(slope->rel_change, c.tolerance);
  const Objective limited = Objective::FromJson(nlohmann::json::parse(
      R"({"terms": [{"metric": "ise"}], "limits": [{"metric": "max_abs_du_dt", "max": 1e5}]})"));
  const TuningProblem problem(s.problem.spec(), s.problem.space(), limited, ConstraintOptions{});
  const StepCheck judged = CheckStep(problem, s.x);
  EXPECT_FALSE(judged.resolved) << judged.Summary();
  ASSERT_EQ(judged.metrics.size(), 4u);
  EXPECT_EQ(judged.metrics[1].name, "max_abs_du_dt");
  EXPECT_EQ(judged.metrics[1].rel_change, slope->rel_change);
  EXPECT_NE(judged.Summary().find("max_abs_du_dt changes by"), std::string::npos)
      << judged.Summary();
}

// The largest judged change of a check (what the tolerance is compared with).
double LargestChange(const StepCheck& c) {
  double worst = c.u_peak_rel_diff;
  for (const StepCheckMetric& m : c.metrics) worst = std::max(worst, m.rel_change);
  return worst;
}

// An unresolved optimum gives way to the best resolved feasible point of the history; an
// infeasible optimum, or a history without a resolved point, keeps the optimum.
TEST(StepCheck, TheBestResolvedFeasiblePointIsChosen) {
  const PaperRun s = PaperSetup(1.0, 1e-3);
  TuningProblem::Workspace ws;
  std::vector<Evaluation> history;
  for (const double c : {0.8, 3.0, 12.0}) {
    std::vector<double> x = s.x;
    x[0] = s.problem.space().FromGains([&] {
      model::GainSet g = s.gains;
      for (double& ci : g.c) ci = c;
      return g;
    }())[0];
    history.push_back(s.problem.Evaluate(x, ws));
  }
  // A tolerance between the points' changes: the smallest change resolves, the others do not.
  std::vector<double> change;
  for (const Evaluation& e : history) change.push_back(LargestChange(CheckStep(s.problem, e.x)));
  const auto smallest = std::min_element(change.begin(), change.end()) - change.begin();
  double next = HUGE_VAL;
  for (size_t k = 0; k < change.size(); ++k) {
    if (static_cast<long>(k) != smallest) next = std::min(next, change[k]);
  }
  ASSERT_LT(change[smallest], next);
  StepCheckOptions options;
  options.tolerance = (change[smallest] + next) / 2;
  // Every point feasible; the resolved one costs most, so it is the last candidate.
  const size_t resolved = static_cast<size_t>(smallest);
  const size_t first = resolved == 0 ? 1 : 0, second = resolved == 2 ? 1 : 2;
  for (Evaluation& e : history) e.feasible = true;
  history[first].cost = 1.0;  // the optimum
  history[second].cost = 2.0;
  history[resolved].cost = 3.0;
  const Evaluation& optimum = history[first];
  const ResolvedChoice choice = ChooseResolved(s.problem, optimum, history, options);
  EXPECT_TRUE(choice.check.resolved);
  EXPECT_EQ(choice.best.x, history[smallest].x);
  EXPECT_EQ(choice.checked, 3);  // the optimum, the other unresolved point, the resolved one
  EXPECT_EQ(choice.rank, 2);
  // A budget of two checks stops before it.
  const ResolvedChoice short_budget = ChooseResolved(s.problem, optimum, history, options, 2);
  EXPECT_FALSE(short_budget.check.resolved);
  EXPECT_EQ(short_budget.best.x, optimum.x);
  EXPECT_EQ(short_budget.checked, 2);
  EXPECT_EQ(short_budget.rank, 0);
  // An infeasible optimum is kept as it is: nothing else is checked.
  Evaluation infeasible = optimum;
  infeasible.feasible = false;
  const ResolvedChoice kept = ChooseResolved(s.problem, infeasible, history, options);
  EXPECT_EQ(kept.checked, 1);
  EXPECT_EQ(kept.best.x, optimum.x);
}

TEST(StepCheck, BadToleranceIsRefusedNamingTheField) {
  const PaperRun s = PaperSetup(0.1, 1e-3);
  for (const double tol : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
    StepCheckOptions o;
    o.tolerance = tol;
    EXPECT_NE(o.Validate().Lines().find("step_check.tolerance"), std::string::npos) << tol;
    EXPECT_THROW(CheckStep(s.problem, s.x, o), std::invalid_argument) << tol;
  }
}

// The exported gain file carries the record as provenance.step_check and leaves every other
// provenance entry as it was without it.
TEST(StepCheck, ExportedGainFileCarriesTheRecord) {
  const PaperRun s = PaperSetup(0.5, 1e-3);
  TuningProblem::Workspace ws;
  const Evaluation best = s.problem.Evaluate(s.x, ws);
  const StepCheck c = CheckStep(s.problem, s.x);
  ASSERT_TRUE(c.resolved) << c.Summary();
  Provenance without{
      "case.json", "nlopt:LN_COBYLA", nlohmann::json::object(), 3, 0.0, 1, "unconstrained",
      nullptr};
  Provenance with = without;
  with.verdict = VerdictWithStepCheck(without.verdict, c);
  with.step_check = c.ToJson();
  nlohmann::json a = BestGainsJson(s.problem, best, without)["provenance"];
  nlohmann::json b = BestGainsJson(s.problem, best, with)["provenance"];
  EXPECT_FALSE(a.contains("step_check"));
  EXPECT_EQ(b["step_check"], c.ToJson());
  b.erase("step_check");
  for (auto* p : {&a, &b}) p->erase("created_utc");
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace fotune::tuning
