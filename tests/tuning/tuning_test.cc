#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"
#include "tuning/nlopt_backend.h"
#include "tuning/objective.h"
#include "tuning/problem.h"

namespace fotune::tuning {
namespace {

std::string Source(const std::string& relative) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/" + relative;
}

io::CaseSpec ShortPaperCase(double T = 2.0) {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = T;
  return spec;
}

Space SmallSpace(const model::GainSet& base) {
  return Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"},
      {"name": "zeta", "shared": true, "lower": 0.01, "upper": 1, "scale": "log"}]})"),
                         base);
}

TEST(Objective, PartsAddUpToTheCost) {
  const Objective o = Objective::FromJson(nlohmann::json::parse(R"({"terms": [
      {"metric": "ise", "weight": 2}, {"metric": "iae", "weight": 0.5},
      {"metric": "control_energy", "weight": 1e-4}, {"metric": "max_abs_u", "weight": 0.01}]})"));
  const io::CaseSpec spec = ShortPaperCase();
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const model::ClosedLoop loop(spec.plant, gains, spec.reference, spec.alpha,
                               model::FilterKind::kNonlinear);
  model::SimulationOptions so;
  so.record_trace = false;
  const auto run = model::Simulate(loop, spec.x0, spec.solver, so);
  const ObjectiveValue v = o.Evaluate(run, spec.solver.final_time_s);
  ASSERT_EQ(v.parts.size(), 4u);
  EXPECT_DOUBLE_EQ(v.parts[0].second, run.metrics.ise);
  EXPECT_DOUBLE_EQ(v.parts[1].second, run.metrics.iae);
  EXPECT_DOUBLE_EQ(v.parts[2].second, run.metrics.control_energy);
  EXPECT_DOUBLE_EQ(v.parts[3].second, run.metrics.max_abs_u);
  const double sum = 2 * run.metrics.ise + 0.5 * run.metrics.iae +
                     1e-4 * run.metrics.control_energy + 0.01 * run.metrics.max_abs_u;
  EXPECT_NEAR(v.cost, sum, 1e-14 * sum);
  // A window: ISE over [1, 2] is the full ISE minus ISE over [0, 1].
  const Objective late = Objective::FromJson(
      nlohmann::json::parse(R"({"window": {"begin_s": 1}, "terms": [{"metric": "ise"}]})"));
  const Objective early = Objective::FromJson(
      nlohmann::json::parse(R"({"window": {"end_s": 1}, "terms": [{"metric": "ise"}]})"));
  EXPECT_NEAR(late.Evaluate(run, 2.0).cost + early.Evaluate(run, 2.0).cost, run.metrics.ise,
              1e-12 * run.metrics.ise);
}

TEST(Objective, ResidualsSquareToTheLeastSquaresCost) {
  const Objective o = Objective::FromJson(nlohmann::json::parse(R"({"terms": [
      {"metric": "ise", "weight": 3}, {"metric": "itse", "weight": 0.5},
      {"metric": "control_energy", "weight": 1e-3}, {"metric": "observer_error_ise", "weight": 0.1}],
      "window": {"begin_s": 0.5}})"));
  ASSERT_TRUE(o.IsLeastSquares());
  const io::CaseSpec spec = ShortPaperCase();
  const model::ClosedLoop loop(spec.plant, io::LoadGainFile(Source("studies/gains/paper.json")),
                               spec.reference, spec.alpha, model::FilterKind::kNonlinear);
  model::SimulationOptions so;
  so.record_trace = false;
  const auto run = model::Simulate(loop, spec.x0, spec.solver, so);
  std::vector<double> r(
      static_cast<size_t>(o.ResidualCount(spec.solver.NumSteps(), spec.solver.step_s, 3)));
  ASSERT_TRUE(o.Residuals(run, spec.solver.step_s, r.data()));
  double squares = 0;
  for (double v : r) squares += v * v;
  const double cost = o.Evaluate(run, spec.solver.final_time_s).cost;
  EXPECT_NEAR(squares, cost, 1e-12 * cost);
  EXPECT_TRUE(Objective().IsLeastSquares());  // the default: ISE
  EXPECT_FALSE(Objective::FromJson(nlohmann::json::parse(R"({"terms": [{"metric": "iae"}]})"))
                   .IsLeastSquares());
}

// The metric table drives objectives: every metric is a term whose part is the metrics.json
// value (window [0, T]), and exactly the least-squares metrics give residuals squaring to it.
TEST(Objective, EveryMetricOfTheTableIsATerm) {
  const io::CaseSpec spec = ShortPaperCase();
  const model::ClosedLoop loop(spec.plant, io::LoadGainFile(Source("studies/gains/paper.json")),
                               spec.reference, spec.alpha, model::FilterKind::kNonlinear);
  model::SimulationOptions so;
  so.record_trace = false;
  const auto run = model::Simulate(loop, spec.x0, spec.solver, so);
  const nlohmann::json metrics = run.metrics.ToJson();
  int least_squares = 0;
  for (const model::MetricInfo& m : model::MetricTable()) {
    SCOPED_TRACE(m.name);
    const Objective o = Objective::FromJson({{"terms", {{{"metric", m.name}, {"weight", 2.0}}}}});
    const ObjectiveValue v = o.Evaluate(run, spec.solver.final_time_s);
    ASSERT_EQ(v.parts.size(), 1u);
    EXPECT_EQ(v.parts[0].second, metrics[m.name].get<double>());
    EXPECT_GT(v.parts[0].second, 0.0);
    EXPECT_EQ(v.cost, 2.0 * v.parts[0].second);
    EXPECT_EQ(o.IsLeastSquares(), m.least_squares);
    if (!m.least_squares) continue;
    ++least_squares;
    std::vector<double> r(
        static_cast<size_t>(o.ResidualCount(spec.solver.NumSteps(), spec.solver.step_s, 3)));
    ASSERT_TRUE(o.Residuals(run, spec.solver.step_s, r.data()));
    double squares = 0;
    for (double x : r) squares += x * x;
    EXPECT_NEAR(squares, v.cost, 1e-12 * v.cost);
  }
  EXPECT_EQ(least_squares, 4);
  EXPECT_EQ(ObjectiveMetricNames(), model::MetricNames());
}

// An unknown key's message lists every key the reader accepts, present in the file or not.
TEST(Objective, UnknownKeyErrorsListEveryAcceptedKey) {
  auto message = [](const char* text) {
    try {
      Objective::FromJson(nlohmann::json::parse(text));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_NE(message(R"({"terms": [{"metric": "ise"}], "limit": 1})")
                .find("objective.limit: unknown key (allowed: description, divergence_penalty, "
                      "limits, terms, window)"),
            std::string::npos)
      << message(R"({"terms": [{"metric": "ise"}], "limit": 1})");
  EXPECT_NE(message(R"({"terms": [{"metric": "ise"}], "limits": {"max_u": 3}})")
                .find("objective.limits.max_u: unknown key (allowed: max_abs_u, tail_abs_s1)"),
            std::string::npos)
      << message(R"({"terms": [{"metric": "ise"}], "limits": {"max_u": 3}})");
  EXPECT_NE(message(R"({"terms": [{"metric": "ise"}], "window": {"start": 1}})")
                .find("objective.window.start: unknown key (allowed: begin_s, end_s)"),
            std::string::npos)
      << message(R"({"terms": [{"metric": "ise"}], "window": {"start": 1}})");
}

TEST(Objective, BadFilesNameTheirJsonPath) {
  auto expect = [](const char* text, const std::string& fragment) {
    try {
      Objective::FromJson(nlohmann::json::parse(text));
      FAIL() << "accepted " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect(R"({"terms": [{"metric": "ise2"}]})", "objective.terms[0].metric: unknown value 'ise2'");
  expect(R"({"terms": [{"metric": "ise", "weight": -1}]})",
         "objective.terms[0].weight: must be >= 0");
  expect(R"({"terms": []})", "objective.terms: must be a non-empty array");
  expect(R"({"terms": [{"metric": "ise"}], "limits": {"max_u": 3}})",
         "objective.limits.max_u: unknown key");
  expect(R"({"terms": [{"metric": "ise"}], "limits": {"max_abs_u": 0}})",
         "objective.limits.max_abs_u: must be > 0");
  expect(R"({"terms": [{"metric": "ise"}], "window": {"begin_s": 2, "end_s": 1}})",
         "objective.window.end_s: must be > begin_s");
  expect(R"({"terms": [{"metric": "ise"}], "weights": 1})", "objective.weights: unknown key");
  EXPECT_NO_THROW(Objective::Load(Source("studies/objectives/ise.json")));
}

TEST(Problem, DivergedRunGetsAFinitePenaltyAndIsCounted) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "r", "index": 0, "lower": -50, "upper": 50}]})"),
                                      base);
  const TuningProblem problem(ShortPaperCase(20.0), space, Objective(), ConstraintOptions{});
  TuningProblem::Workspace ws;
  Tracker tracker;
  const Evaluation bad = problem.Evaluate({-5.0}, ws);  // r_1 < 0: A not Hurwitz, blows up
  tracker.Record(bad);
  EXPECT_TRUE(bad.failed);
  EXPECT_TRUE(std::isfinite(bad.cost));
  EXPECT_GE(bad.cost, 1e6);
  EXPECT_LE(bad.cost, 2e6);
  EXPECT_NE(bad.failure.find("diverged at t = "), std::string::npos) << bad.failure;
  const Evaluation good = problem.Evaluate({5.0}, ws);
  tracker.Record(good);
  EXPECT_FALSE(good.failed);
  EXPECT_LT(good.cost, 10.0);
  EXPECT_EQ(tracker.failures(), 1);
  Evaluation best;
  ASSERT_TRUE(tracker.Best(best));
  EXPECT_EQ(best.x, good.x);
}

// The workspace keeps one closed loop (an expression plant parsed once) and gives it each
// evaluation's gains: a reused workspace must give the bits of a fresh one, in any order.
TEST(Problem, AReusedWorkspaceGivesTheBitsOfAFreshOne) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  for (const char* file : {"studies/cases/paper_chua.json", "studies/cases/chua_expression.json"}) {
    io::CaseSpec spec = io::LoadCaseFile(Source(file));
    spec.solver.final_time_s = 1.0;
    // c and b16: b16 enters the loop through a constant precomputed from the gains (tau_1's).
    const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
        {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"},
        {"name": "b16", "lower": 0.01, "upper": 10, "scale": "log"}]})"),
                                        base);
    const TuningProblem problem(spec, space, Objective(), ConstraintOptions{});
    model::GainSet stiffer = base, softer = base;
    for (double& c : stiffer.c) c *= 2.0;
    softer.b16 *= 3.0;
    const std::vector<std::vector<double>> points = {problem.space().FromGains(base),
                                                     problem.space().FromGains(stiffer),
                                                     problem.space().FromGains(softer)};
    TuningProblem::Workspace reused;
    std::vector<double> costs;
    for (const auto& x : points) costs.push_back(problem.Evaluate(x, reused).cost);
    for (size_t k = points.size(); k-- > 0;) {
      TuningProblem::Workspace fresh;
      EXPECT_EQ(problem.Evaluate(points[k], fresh).cost, costs[k]) << file << " point " << k;
      EXPECT_EQ(problem.Evaluate(points[k], reused).cost, costs[k]) << file << " point " << k;
    }
    EXPECT_NE(costs[0], costs[1]);
    EXPECT_NE(costs[0], costs[2]);
    // A workspace that served another problem is rebuilt for this one.
    io::CaseSpec other = spec;
    other.x0[0] = 0.1;
    const TuningProblem moved(other, space, Objective(), ConstraintOptions{});
    TuningProblem::Workspace fresh;
    EXPECT_EQ(moved.Evaluate(points[0], reused).cost, moved.Evaluate(points[0], fresh).cost);
    EXPECT_NE(moved.Evaluate(points[0], reused).cost, costs[0]);
  }
}

TEST(Problem, PenaltyModeAddsSquaredViolations) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  ConstraintOptions hard{{"H", "bb1"}, ConstraintMode::kHard, 10.0};
  ConstraintOptions soft{{"H", "bb1"}, ConstraintMode::kPenalty, 10.0};
  const TuningProblem ph(ShortPaperCase(), SmallSpace(base), Objective(), hard);
  const TuningProblem ps(ShortPaperCase(), SmallSpace(base), Objective(), soft);
  TuningProblem::Workspace ws;
  const std::vector<double> x = SmallSpace(base).Clamp(SmallSpace(base).FromGains(base));
  const Evaluation eh = ph.Evaluate(x, ws), es = ps.Evaluate(x, ws);
  ASSERT_EQ(eh.margins.size(), 2u);
  ASSERT_EQ(eh.constraints.size(), 2u);
  EXPECT_TRUE(es.constraints.empty());
  EXPECT_FALSE(eh.feasible);  // the paper's gains fail H and bb (MODEL.md 6)
  double violation = 0;
  for (const auto& [name, m] : eh.margins) {
    EXPECT_LT(m, 0.0) << name;
    violation += m * m;
  }
  EXPECT_DOUBLE_EQ(eh.constraints[0], -eh.margins[0].second);
  EXPECT_DOUBLE_EQ(eh.cost, eh.objective);
  EXPECT_NEAR(es.cost, es.objective + 10.0 * violation, 1e-12 * es.cost);
}

// A toy constrained problem with a known optimum: min (x-1)^2 + (y-2)^2 s.t. x + y <= 2, in
// [-5, 5]^2. The optimum is (0.5, 1.5), cost 0.5.
Evaluation Toy(const std::vector<double>& x) {
  Evaluation e;
  e.x = x;
  e.objective = e.cost = (x[0] - 1) * (x[0] - 1) + (x[1] - 2) * (x[1] - 2);
  const double margin = 2.0 - x[0] - x[1];
  e.margins = {{"sum", margin}};
  e.constraints = {-margin};
  e.feasible = margin >= -1e-9;
  return e;
}

TEST(NloptBackend, ReachesTheKnownConstrainedOptimum) {
  for (const char* algorithm : {"LN_COBYLA", "AUGLAG", "GN_ISRES"}) {
    NloptOptions o;
    o.algorithm = algorithm;
    o.local_algorithm = "LN_COBYLA";
    o.max_evaluations = std::string(algorithm) == "GN_ISRES" ? 20000 : 2000;
    o.xtol_rel = 1e-10;
    o.ftol_rel = 0.0;  // stop on x only: the cost is flat to second order along x + y = 2
    Tracker tracker;
    const NloptSummary s =
        MinimizeWithNlopt(Toy, {-5, -5}, {5, 5}, 1, {"sum"}, {-3.0, 4.0}, o, tracker);
    SCOPED_TRACE(algorithm);
    EXPECT_TRUE(s.feasible) << s.FullReport();
    const double tol = std::string(algorithm) == "GN_ISRES" ? 2e-2 : 1e-4;
    EXPECT_NEAR(s.best.x[0], 0.5, tol);
    EXPECT_NEAR(s.best.x[1], 1.5, tol);
    EXPECT_NEAR(s.best.cost, 0.5, tol);
    EXPECT_EQ(s.evaluations, tracker.count());
  }
}

TEST(NloptBackend, HardConstraintsNeedAnAlgorithmThatTakesThem) {
  NloptOptions o;
  o.algorithm = "LN_BOBYQA";
  Tracker tracker;
  try {
    MinimizeWithNlopt(Toy, {-5, -5}, {5, 5}, 1, {"sum"}, {0, 0}, o, tracker);
    FAIL() << "BOBYQA accepted a hard constraint";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("does not take hard constraints (sum)"),
              std::string::npos);
  }
  o.algorithm = "LN_FOO";
  EXPECT_NE(o.Validate().find("unknown NLopt algorithm 'LN_FOO'"), std::string::npos);
}

struct CustomError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

TEST(NloptBackend, CallbackExceptionSurfacesAsTheOriginal) {
  NloptOptions o;
  o.algorithm = "LN_COBYLA";
  Tracker tracker;
  int calls = 0;
  auto throwing = [&](const std::vector<double>& x) {
    if (++calls == 5) throw CustomError("evaluation 5 failed");
    return Toy(x);
  };
  try {
    MinimizeWithNlopt(throwing, {-5, -5}, {5, 5}, 1, {"sum"}, {0, 0}, o, tracker);
    FAIL() << "no exception";
  } catch (const CustomError& e) {
    EXPECT_STREQ(e.what(), "evaluation 5 failed");
  }
  EXPECT_EQ(calls, 5);
}

TEST(NloptBackend, TuningImprovesThePaperCaseWithAbBbHard) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  ConstraintOptions c{ParseConditionList("ab,bb", 3), ConstraintMode::kHard, 1e3};
  // eta and etab free too, so that bb can be met.
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"},
      {"name": "eta", "shared": true, "lower": 1e-6, "upper": 1e-2, "scale": "log"},
      {"name": "etab", "shared": true, "lower": 0.1, "upper": 1e3, "scale": "log"}]})"),
                                      base);
  const TuningProblem problem(ShortPaperCase(3.0), space, Objective(), c);
  Tracker tracker;
  TuningProblem::Workspace ws;
  const std::vector<double> x0 = space.Clamp(space.FromGains(base));
  const Evaluation start = problem.Evaluate(x0, ws);
  tracker.Record(start);
  NloptOptions o;
  o.algorithm = "LN_COBYLA";
  o.max_evaluations = 60;
  const NloptSummary s = RunNlopt(problem, x0, o, tracker);
  EXPECT_TRUE(s.feasible) << s.FullReport();
  EXPECT_LT(s.best.cost, start.cost);
  for (const auto& [name, m] : s.best.margins) EXPECT_GT(m, 0.0) << name;
  // Export: a complete gain file, its provenance, and the same cost when re-simulated.
  Provenance p{"paper_chua.json",
               "nlopt:LN_COBYLA",
               {},
               tracker.count(),
               s.wall_time_s,
               1,
               "feasible",
               nullptr};
  const nlohmann::json file = BestGainsJson(problem, s.best, p);
  const model::GainSet back = io::GainSetFromJson(nlohmann::json::parse(file.dump()));
  const model::GainSet expected = space.ToGains(s.best.x);
  EXPECT_EQ(back.c, expected.c);
  EXPECT_EQ(back.eta, expected.eta);
  EXPECT_EQ(back.etab, expected.etab);
  EXPECT_EQ(file["provenance"]["objective"]["parts"]["ise"].get<double>(), s.best.parts[0].second);
  const model::SimulationResult again = problem.Simulate(back, ws);
  EXPECT_NEAR(again.metrics.ise, s.best.objective, 1e-12 * s.best.objective);
}

}  // namespace
}  // namespace fotune::tuning
