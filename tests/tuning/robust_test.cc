// Robust objectives (tuning/robust.h): aggregates, refusals, determinism across thread counts,
// failed scenarios, the yield surrogate.
#include "tuning/robust.h"

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tests/source_path.h"
#include "tuning/export.h"
#include "tuning/optimizer.h"
#include "tuning/problem.h"
#include "tuning/scenario_bound.h"
#include "tuning/step_check.h"

namespace fotune::tuning {
namespace {

using nlohmann::json;

using fotune::test_support::Source;

io::CaseSpec ShortCase(const std::string& file = "studies/cases/paper_chua.json", double T = 2) {
  io::CaseSpec spec = io::LoadCaseFile(Source(file));
  spec.solver.final_time_s = T;
  return spec;
}

Space SmallSpace() {
  return Space::FromJson(json::parse(R"({"parameters": [
      {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"},
      {"name": "zeta", "shared": true, "lower": 0.01, "upper": 1, "scale": "log"}]})"),
                         io::LoadGainFile(Source("studies/gains/paper.json")));
}

// An objective with `robust` merged into {"terms": [ise]} (and `extra` at the top level).
Objective RobustObjective(const json& robust, const json& extra = json::object()) {
  json j = {{"terms", {{{"metric", "ise"}}}}, {"robust", robust}};
  j.update(extra);
  return Objective::FromJson(j);
}

// A point of SmallSpace: c = (c, c, c), zeta shared.
std::vector<double> Point(double c, double zeta) {
  return {std::log(c), std::log(c), std::log(c), std::log(zeta)};
}

const json kUncertainty = {{"plant_parameters_pct", 10}, {"x0_abs", 0.2}, {"alpha", {0.95, 1.0}}};

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(RobustAggregate, MeanWorstAndCvarOfAKnownSet) {
  const std::vector<double> v = {3, 1, 4, 1, 5, 9, 2, 6};  // sorted: 9 6 5 4 3 2 1 1
  EXPECT_DOUBLE_EQ(Aggregate::Parse("mean", "a", true).Of(v), 31.0 / 8);
  EXPECT_DOUBLE_EQ(Aggregate::Parse("worst", "a", true).Of(v), 9);
  EXPECT_DOUBLE_EQ(Aggregate::Parse("cvar:0.75", "a", true).Of(v), (9 + 6) / 2.0);  // worst 2
  EXPECT_DOUBLE_EQ(Aggregate::Parse("cvar:0.5", "a", true).Of(v), (9 + 6 + 5 + 4) / 4.0);
  EXPECT_DOUBLE_EQ(Aggregate::Parse("cvar:0.99", "a", true).Of(v), 9);     // at least one value
  EXPECT_DOUBLE_EQ(Aggregate::Parse("yield", "a", true).Of(v), 31.0 / 8);  // metrics: the mean
  EXPECT_EQ(Aggregate::Parse("cvar:0.9", "a", true).Name(), "cvar:0.9");
}

TEST(RobustAggregate, BadAggregatesAreRefusedWithTheirPath) {
  for (const char* bad :
       {"cvar:0", "cvar:1", "cvar:1.5", "cvar:-0.1", "cvar:", "cvar:0.9x", "median", "Mean"}) {
    SCOPED_TRACE(bad);
    EXPECT_NE(ErrorOf([&] {
                Aggregate::Parse(bad, "objective.robust.aggregate", true);
              }).find("objective.robust.aggregate: "),
              std::string::npos);
  }
  EXPECT_NE(ErrorOf([] {
              Aggregate::Parse("yield", "objective.limits[0].aggregate", false);
            }).find("unknown aggregate 'yield'"),
            std::string::npos);
}

TEST(RobustObjective, BadInputIsRefusedNamingTheField) {
  const json u = kUncertainty;
  const std::vector<std::pair<json, std::string>> cases = {
      {{{"samples", 0}, {"uncertainty", u}}, "objective.robust.samples"},
      {{{"samples", -3}, {"uncertainty", u}}, "objective.robust.samples"},
      {{{"aggregate", "median"}, {"uncertainty", u}}, "objective.robust.aggregate: unknown"},
      {{{"aggregate", "cvar:1"}, {"uncertainty", u}}, "objective.robust.aggregate: 'cvar:1'"},
      {{{"uncertainty", u}, {"pass", {{"max_abs_v", 1}}}}, "objective.robust.pass.max_abs_v"},
      {{{"uncertainty", u}, {"sample", 3}}, "objective.robust.sample: unknown key"},
      {{{"uncertainty", {{"x0_ab", 1}}}}, "objective.robust.uncertainty.x0_ab: unknown key"},
      {{{"samples", 4}}, "objective.robust.uncertainty: is required"},
      {{{"uncertainty", u}, {"aggregate", "yield"}}, "objective.robust.pass: aggregate yield"},
      {{{"uncertainty", u}, {"tie_break", 0.1}}, "objective.robust.tie_break: only with"},
      {{{"uncertainty", u}, {"seed", 1.5}}, "objective.robust.seed"},
      {{{"uncertainty", u}, {"certificate_beta", 0}}, "objective.robust.certificate_beta: 0 is"},
      {{{"uncertainty", u}, {"certificate_beta", 1}}, "objective.robust.certificate_beta: 1 is"},
      {{{"uncertainty", u}, {"certificate_beta", -0.5}}, "objective.robust.certificate_beta"},
  };
  for (const auto& [robust, expected] : cases) {
    SCOPED_TRACE(robust.dump());
    const std::string error = ErrorOf([&] { RobustObjective(robust); });
    EXPECT_NE(error.find(expected), std::string::npos) << error;
  }
  // A limit's own aggregate needs a robust objective, and is never yield.
  EXPECT_NE(ErrorOf([] {
              Objective::FromJson(json::parse(R"({"terms": [{"metric": "ise"}],
                  "limits": [{"metric": "max_abs_u", "max": 150, "aggregate": "worst"}]})"));
            }).find("objective.limits[0].aggregate: only in a robust objective"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              RobustObjective(
                  {{"uncertainty", u}},
                  {{"limits", {{{"metric", "max_abs_u"}, {"max", 150}, {"aggregate", "yield"}}}}});
            }).find("objective.limits[0].aggregate: unknown aggregate 'yield'"),
            std::string::npos);
}

TEST(RobustObjective, UncertaintyThatCannotApplyToTheCaseIsRefused) {
  // chain_expression's disturbances are all expressions: they have no frequency.
  const Objective o = RobustObjective({{"uncertainty", {{"disturbance_frequency_pct", 10}}}});
  const std::string error = ErrorOf([&] {
    TuningProblem(ShortCase("studies/cases/chain_expression.json"), SmallSpace(), o, {});
  });
  EXPECT_NE(error.find("objective.robust.uncertainty.disturbance_frequency_pct: 10 would change "
                       "nothing"),
            std::string::npos)
      << error;
}

TEST(RobustObjective, CeresRefusesARobustObjective) {
  const TuningProblem problem(ShortCase(), SmallSpace(),
                              RobustObjective({{"samples", 2}, {"uncertainty", kUncertainty}}), {});
  const auto ceres = MakeOptimizer("ceres", {});
  EXPECT_NE(
      ErrorOf([&] { ceres->CheckProblem(problem); }).find("optimizer ceres: objective.robust: "),
      std::string::npos);
  EXPECT_NO_THROW(MakeOptimizer("nlopt:LN_COBYLA", {})->CheckProblem(problem));
}

// The aggregates of a robust evaluation are those of the scenarios run one by one as nominal
// problems, and the evaluation is bitwise the same with 1 and 2 threads.
TEST(RobustObjective, AggregatesTheScenariosBitwiseAtAnyThreadCount) {
  const json robust = {{"samples", 7},
                       {"seed", 5},
                       {"uncertainty", kUncertainty},
                       {"aggregate", "cvar:0.75"},
                       {"pass", {{"max_abs_u", 150}}}};
  const json limits = {{"limits",
                        {{{"metric", "max_abs_u"}, {"max", 100}, {"aggregate", "worst"}},
                         {{"metric", "iae"}, {"max", 10}}}}};
  const Objective objective = RobustObjective(robust, limits);
  const TuningProblem problem(ShortCase(), SmallSpace(), objective, {});
  ASSERT_EQ(problem.scenarios().size(), 8u);  // nominal + 7
  const std::vector<double> x = Point(3.0, 0.05);
  Evaluation one, two;
  {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    TuningProblem::Workspace ws;
    one = problem.Evaluate(x, ws);
  }
  {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    TuningProblem::Workspace ws;
    two = problem.Evaluate(x, ws);
    // The same workspace again (reused per-scenario solvers and loops): the same numbers.
    const Evaluation again = problem.Evaluate(x, ws);
    EXPECT_EQ(again.cost, two.cost);
  }
  EXPECT_EQ(one.cost, two.cost);
  EXPECT_EQ(one.metrics, two.metrics);
  EXPECT_EQ(one.margins, two.margins);
  EXPECT_EQ(one.scenarios, 8);
  EXPECT_EQ(one.failed_scenarios, 0);

  // One by one: the nominal objective over each scenario.
  const Objective nominal = Objective::FromJson(json::parse(R"({"terms": [{"metric": "ise"}]})"));
  std::vector<double> ise, u, iae;
  int passed = 0;
  for (const io::CaseSpec& scenario : problem.scenarios()) {
    const TuningProblem single(scenario, SmallSpace(), nominal, {});
    TuningProblem::Workspace ws;
    const Evaluation e = single.Evaluate(x, ws);
    for (const auto& [name, v] : e.metrics) {
      if (name == "ise") ise.push_back(v);
      if (name == "max_abs_u") u.push_back(v);
      if (name == "iae") iae.push_back(v);
    }
    if (u.back() <= 150) ++passed;
  }
  EXPECT_EQ(problem.scenarios()[0].x0, ShortCase().x0);  // scenario 0: the nominal case
  EXPECT_NE(problem.scenarios()[1].x0, ShortCase().x0);
  const Aggregate cvar = Aggregate::Parse("cvar:0.75", "", false);
  EXPECT_EQ(one.objective, cvar.Of(ise));
  EXPECT_EQ(one.parts.at(0).second, cvar.Of(ise));
  ASSERT_EQ(one.margins.size(), 2u);
  EXPECT_EQ(one.margins[0].second,
            (100 - Aggregate::Parse("worst", "", false).Of(u)) / 100);  // its own aggregate
  EXPECT_EQ(one.margins[1].second, (10 - cvar.Of(iae)) / 10);           // the objective's
  EXPECT_EQ(one.yield, passed / 8.0);
}

TEST(RobustObjective, AFailedScenarioCountsAsAFailureNotAsNaN) {
  // A divergence bound inside the range the scenarios' closed-loop states reach on [0, 2] (the
  // largest state entry is below 60 for some draws, above it for others): some scenarios fail.
  io::CaseSpec spec = ShortCase();
  spec.solver.divergence_bound = 60;
  const Objective objective = RobustObjective(
      {{"samples", 12}, {"seed", 3}, {"uncertainty", {{"x0_abs", 0.2}}}, {"aggregate", "mean"}},
      {{"limits", {{{"metric", "max_abs_u"}, {"max", 1000}}}}});
  const TuningProblem problem(spec, SmallSpace(), objective, {});
  TuningProblem::Workspace ws;
  const Evaluation e = problem.Evaluate(
      problem.space().Clamp(problem.space().FromGains(problem.space().base())), ws);
  ASSERT_GT(e.failed_scenarios, 0);
  ASSERT_LT(e.failed_scenarios, e.scenarios);
  EXPECT_FALSE(e.failed);
  EXPECT_TRUE(std::isfinite(e.cost));
  for (const auto& [name, v] : e.metrics) EXPECT_TRUE(std::isfinite(v)) << name;
  // Each failed scenario adds at least divergence_penalty / S to the mean ISE, and the limit
  // (mean max|u| <= 1000) fails for the same reason.
  EXPECT_GE(e.objective, e.failed_scenarios * objective.divergence_penalty() / e.scenarios);
  EXPECT_FALSE(e.feasible);
  EXPECT_LE(e.yield, 1.0 - static_cast<double>(e.failed_scenarios) / e.scenarios);
}

TEST(RobustObjective, YieldSurrogateIsMonotoneAndTheCostMovesWhileTheYieldDoesNot) {
  EXPECT_EQ(YieldSurrogate(-INFINITY, 0.05), 0.0);
  EXPECT_EQ(YieldSurrogate(0.0, 0.05), 0.5);
  double previous = 0.0;
  for (double m = -1; m <= 1; m += 0.05) {
    const double s = YieldSurrogate(m, 0.05);
    EXPECT_GT(s, previous) << m;
    previous = s;
  }
  // Every scenario passes a loose bound at both points: the yield is 1 at both, the cost still
  // differs (the surrogate and the tie-break move), and it is 1 - mean sigma + tie_break mean ISE.
  const Objective objective = RobustObjective({{"samples", 5},
                                               {"uncertainty", kUncertainty},
                                               {"aggregate", "yield"},
                                               {"tie_break", 0.1},
                                               {"pass", {{"max_abs_u", 400}}}});
  const TuningProblem problem(ShortCase(), SmallSpace(), objective, {});
  TuningProblem::Workspace ws;
  const Evaluation a = problem.Evaluate(Point(2.0, 0.0667), ws);
  const Evaluation b = problem.Evaluate(Point(2.5, 0.0667), ws);
  EXPECT_EQ(a.yield, 1.0);
  EXPECT_EQ(b.yield, 1.0);
  EXPECT_NE(a.cost, b.cost);
  const Objective nominal = Objective::FromJson(json::parse(R"({"terms": [{"metric": "ise"}]})"));
  double sigma = 0, ise = 0;
  for (const io::CaseSpec& scenario : problem.scenarios()) {
    const TuningProblem single(scenario, SmallSpace(), nominal, {});
    TuningProblem::Workspace w;
    const Evaluation e = single.Evaluate(Point(2.0, 0.0667), w);
    for (const auto& [name, v] : e.metrics) {
      if (name == "ise") ise += v / 6;
      if (name == "max_abs_u") sigma += YieldSurrogate((400 - v) / 400, 0.05) / 6;
    }
  }
  EXPECT_NEAR(a.cost, 1 - sigma + 0.1 * ise, 1e-12);
  // A tighter bound that some scenarios miss lowers the yield and raises the cost.
  const Objective tight = RobustObjective({{"samples", 5},
                                           {"uncertainty", kUncertainty},
                                           {"aggregate", "yield"},
                                           {"pass", {{"max_abs_u", 1e-3}}}});
  const TuningProblem tight_problem(ShortCase(), SmallSpace(), tight, {});
  const Evaluation t = tight_problem.Evaluate(Point(2.0, 0.0667), ws);
  EXPECT_EQ(t.yield, 0.0);
  EXPECT_GT(t.cost, 0.99);
}

TEST(RobustObjective, TheStepCheckRunsOnTheNominalCase) {
  const TuningProblem problem(ShortCase(), SmallSpace(),
                              RobustObjective({{"samples", 3}, {"uncertainty", kUncertainty}}), {});
  const std::vector<double> x = Point(2.0, 0.0667);
  const StepCheck check = CheckStep(problem, x);
  TuningProblem::Workspace ws;
  const model::SimulationResult nominal = problem.Simulate(problem.space().ToGains(x), ws);
  // The term, then the effort (max_abs_u, tv_u), each the nominal run's value.
  const ObjectiveValue value = problem.objective().Evaluate(nominal, 2.0);
  ASSERT_EQ(check.metrics.size(), 3u);
  EXPECT_EQ(check.metrics[0].at_h, value.parts.at(0).second);
  EXPECT_EQ(check.metrics[1].name, "max_abs_u");
  EXPECT_EQ(check.metrics[1].at_h, nominal.metrics.max_abs_u);
  EXPECT_EQ(check.metrics[2].name, "tv_u");
  EXPECT_EQ(check.metrics[2].at_h, nominal.metrics.tv_u);
}

// provenance.robust.scenario_bound of an exported gain set: N the drawn scenarios (the nominal one
// aside), d the space's coordinates, k the draws that do not pass, beta certificate_beta.
TEST(RobustObjective, TheExportedGainSetCarriesTheScenarioBound) {
  for (const double bound : {1e9, 1e-9}) {  // every scenario passes | none does
    for (const bool given : {false, true}) {
      SCOPED_TRACE(bound);
      json robust = {
          {"samples", 6}, {"uncertainty", kUncertainty}, {"pass", {{"max_abs_u", bound}}}};
      if (given) robust["certificate_beta"] = 0.01;
      const TuningProblem problem(ShortCase(), SmallSpace(), RobustObjective(robust), {});
      TuningProblem::Workspace ws;
      const Evaluation e = problem.Evaluate(Point(2.0, 0.0667), ws);
      const int k = bound > 1 ? 0 : 6;
      EXPECT_EQ(e.violated_draws, k);
      EXPECT_EQ(e.yield, bound > 1 ? 1.0 : 0.0);  // the nominal scenario counts in the yield
      const json j = BestGainsJson(problem, e, Provenance{});
      const double beta = given ? 0.01 : 1e-6;
      const json expected = {{"scenarios", 6},
                             {"coordinates", 4},
                             {"violated", k},
                             {"beta", beta},
                             {"epsilon", k == 0 ? ScenarioEpsilon(6, 4, 0, beta) : 1.0}};
      EXPECT_EQ(j["provenance"]["robust"]["scenario_bound"], expected);
      // certificate_beta is in the objective's definition only when the file gave it.
      EXPECT_EQ(j["provenance"]["objective"]["definition"]["robust"].contains("certificate_beta"),
                given);
      EXPECT_EQ(io::GainSetFromJson(j).c, problem.space().ToGains(e.x).c);  // still a gain file
    }
  }
}

}  // namespace
}  // namespace fotune::tuning
