#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "tests/source_path.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"
#include "tuning/nlopt_backend.h"
#include "tuning/nsga2.h"
#include "tuning/objective.h"
#include "tuning/optimizer.h"
#include "tuning/problem.h"
#include "tuning/tuning_run.h"

namespace fotune::tuning {
namespace {

using fotune::test_support::Source;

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

// The paper's gains on the short case (T = 2 s), for objective, limit and window tests.
model::SimulationResult ShortPaperRun() {
  const io::CaseSpec spec = ShortPaperCase();
  const model::ClosedLoop loop(spec.plant, io::LoadGainFile(Source("studies/gains/paper.json")),
                               spec.reference, spec.alpha, model::FilterKind::kNonlinear);
  model::SimulationOptions so;
  so.record_trace = false;
  return model::Simulate(loop, spec.x0, spec.solver, so);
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
  const auto run = ShortPaperRun();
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
  const auto run = ShortPaperRun();
  const nlohmann::json metrics = run.metrics.ToJson();
  int least_squares = 0;
  for (const model::MetricInfo& m : model::MetricTable()) {
    SCOPED_TRACE(m.name);
    const Objective o = Objective::FromJson({{"terms", {{{"metric", m.name}, {"weight", 2.0}}}}});
    const ObjectiveValue v = o.Evaluate(run, spec.solver.final_time_s);
    ASSERT_EQ(v.parts.size(), 1u);
    EXPECT_EQ(v.parts[0].second, metrics[m.name].get<double>());
    // On this 2 s run y stays below y_d's peak (no overshoot) and no point is after the
    // default settle_time_s = 5 s; every other metric is positive.
    const std::string name = m.name;
    if (name != "overshoot" && name != "max_abs_s1_after") {
      EXPECT_GT(v.parts[0].second, 0.0);
    }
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
                      "limits, metric_options, robust, terms, window)"),
            std::string::npos)
      << message(R"({"terms": [{"metric": "ise"}], "limit": 1})");
  EXPECT_NE(message(R"({"terms": [{"metric": "ise"}], "limits": {"max_u": 3}})")
                .find("objective.limits.max_u: unknown key (allowed: control_energy, iae, ise, "
                      "itae, itse, max_abs_du_dt, max_abs_s1_after, max_abs_s1_tail, max_abs_u, "
                      "observer_error_ise, overshoot, rms_s1_tail, rms_u_tail, settling_time_s, "
                      "tail_abs_s1, tv_u)"),
            std::string::npos)
      << message(R"({"terms": [{"metric": "ise"}], "limits": {"max_u": 3}})");
  EXPECT_NE(message(R"({"terms": [{"metric": "ise"}], "window": {"start": 1}})")
                .find("objective.window.start: unknown key (allowed: begin_s, end_s)"),
            std::string::npos)
      << message(R"({"terms": [{"metric": "ise"}], "window": {"start": 1}})");
}

// Penalties stay finite: a divergence penalty that could overflow the cost is refused.
TEST(Objective, PenaltiesThatCouldOverflowAreRefused) {
  for (const char* text : {R"({"terms": [{"metric": "ise"}], "divergence_penalty": 1e308})",
                           R"({"terms": [{"metric": "ise"}], "divergence_penalty": 0})"}) {
    try {
      Objective::FromJson(nlohmann::json::parse(text));
      ADD_FAILURE() << "accepted " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(
          std::string(e.what()).find(
              "objective.divergence_penalty: " +
              std::string(std::string(text).find("1e308") != std::string::npos ? "1e+308" : "0") +
              " is outside the allowed range (0, 1e100]"),
          std::string::npos)
          << e.what();
    }
  }
  EXPECT_NO_THROW(Objective::FromJson(
      nlohmann::json::parse(R"({"terms": [{"metric": "ise"}], "divergence_penalty": 1e100})")));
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

// Limits on any metric: the list form and the object form give the same limits and margins,
// each margin (max - value) / max with the value of the metric over the window; the legacy
// tail_abs_s1 stays max |S_1| on [T/2, T] of the whole run.
TEST(Objective, LimitsOnAnyMetricInListAndObjectForm) {
  const auto run = ShortPaperRun();
  const nlohmann::json metrics = run.metrics.ToJson();
  const Objective list = Objective::FromJson(nlohmann::json::parse(R"({"terms": [{"metric": "ise"}],
      "limits": [{"metric": "tv_u", "max": 2000}, {"metric": "tail_abs_s1", "max": 0.2},
                 {"metric": "max_abs_u", "max": 85}, {"metric": "settling_time_s", "max": 1.5}]})"));
  const Objective object =
      Objective::FromJson(nlohmann::json::parse(R"({"terms": [{"metric": "ise"}],
      "limits": {"tail_abs_s1": 0.2, "settling_time_s": 1.5, "tv_u": 2000, "max_abs_u": 85}})"));
  const ObjectiveValue a = list.Evaluate(run, 2.0), b = object.Evaluate(run, 2.0);
  // The list keeps its order; the object is read in table order (tail_abs_s1 last).
  const std::vector<std::string> list_order = {"tv_u", "tail_abs_s1", "max_abs_u",
                                               "settling_time_s"};
  const std::vector<std::string> table_order = {"max_abs_u", "tv_u", "settling_time_s",
                                                "tail_abs_s1"};
  ASSERT_EQ(a.limit_margins.size(), 4u);
  ASSERT_EQ(b.limit_margins.size(), 4u);
  std::map<std::string, double> from_list, from_object;
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(a.limit_margins[k].first, list_order[k]);
    EXPECT_EQ(b.limit_margins[k].first, table_order[k]);
    from_list[a.limit_margins[k].first] = a.limit_margins[k].second;
    from_object[b.limit_margins[k].first] = b.limit_margins[k].second;
  }
  EXPECT_EQ(from_list, from_object);
  const double max_u = metrics["max_abs_u"].get<double>(), tv = metrics["tv_u"].get<double>();
  const double settle = metrics["settling_time_s"].get<double>();
  EXPECT_EQ(from_list["max_abs_u"], (85.0 - max_u) / 85.0);
  EXPECT_EQ(from_list["tv_u"], (2000.0 - tv) / 2000.0);
  EXPECT_EQ(from_list["settling_time_s"], (1.5 - settle) / 1.5);
  EXPECT_EQ(from_list["tail_abs_s1"], (0.2 - metrics["max_abs_s1_tail"].get<double>()) / 0.2);
  ASSERT_GT(tv, 0.0);
  // The written form reads back to the same limits.
  const Objective again = Objective::FromJson(list.ToJson());
  ASSERT_EQ(again.limits().size(), 4u);
  EXPECT_EQ(again.Evaluate(run, 2.0).limit_margins, b.limit_margins);
  // Every metric of the table is reported over the window, in table order.
  ASSERT_EQ(a.metrics.size(), model::MetricTable().size());
  for (size_t k = 0; k < a.metrics.size(); ++k) {
    EXPECT_EQ(a.metrics[k].first, model::MetricTable()[k].name);
    EXPECT_EQ(a.metrics[k].second, metrics[a.metrics[k].first].get<double>()) << k;
  }
}

TEST(Objective, BadLimitsAndMetricOptionsNameTheirJsonPath) {
  auto message = [](const std::string& limits) {
    try {
      Objective::FromJson(
          nlohmann::json::parse(R"({"terms": [{"metric": "ise"}], )" + limits + "}"));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  const std::string unknown = message(R"("limits": [{"metric": "max_u", "max": 3}])");
  EXPECT_EQ(
      unknown.rfind("objective.limits[0].metric: unknown metric 'max_u' (valid: ise, iae, ", 0), 0u)
      << unknown;
  EXPECT_NE(unknown.find("tv_u, max_abs_du_dt, overshoot"), std::string::npos) << unknown;
  const std::string twice =
      message(R"("limits": [{"metric": "tv_u", "max": 3}, {"metric": "iae", "max": 1},
                            {"metric": "tv_u", "max": 5}])");
  EXPECT_NE(twice.find("objective.limits[2].metric: duplicate limit on 'tv_u' (also "
                       "objective.limits[0])"),
            std::string::npos)
      << twice;
  EXPECT_NE(message(R"("limits": [{"metric": "tv_u", "max": 0}])")
                .find("objective.limits[0].max: must be > 0"),
            std::string::npos);
  EXPECT_NE(message(R"("limits": [{"metric": "tv_u", "max": -2}])")
                .find("objective.limits[0].max: must be > 0"),
            std::string::npos);
  EXPECT_NE(message(R"("limits": [{"metric": "tv_u"}])").find("objective.limits[0].max"),
            std::string::npos);
  EXPECT_NE(message(R"("limits": [{"metric": "tv_u", "max": 1, "min": 0}])")
                .find("objective.limits[0].min: unknown key"),
            std::string::npos);
  EXPECT_NE(
      message(R"("limits": {"overshoot": -1})").find("objective.limits.overshoot: must be > 0"),
      std::string::npos);
  EXPECT_NE(message(R"("limits": 85)").find("objective.limits: must be an array of"),
            std::string::npos);
  EXPECT_NE(message(R"("metric_options": {"settle_band": 0})")
                .find("objective.metric_options.settle_band: 0 must be finite and > 0"),
            std::string::npos);
  EXPECT_NE(message(R"("metric_options": {"settle_time": 1})")
                .find("objective.metric_options.settle_time: unknown key"),
            std::string::npos);
  EXPECT_EQ(message(R"("limits": [], "metric_options": {"settle_time_s": 0.5})"), "(accepted)");
}

// metric_options reach the settling metrics of an objective, and are written back.
TEST(Objective, MetricOptionsSetTheSettlingMetrics) {
  const auto run = ShortPaperRun();
  const Objective late = Objective::FromJson(nlohmann::json::parse(
      R"({"terms": [{"metric": "max_abs_s1_after"}], "metric_options": {"settle_time_s": 1.5}})"));
  double expected = 0;
  for (size_t k = 0; k < run.series.t.size(); ++k) {
    if (run.series.t[k] >= 1.5) expected = std::max(expected, std::abs(run.series.s1[k]));
  }
  ASSERT_GT(expected, 0.0);
  EXPECT_EQ(late.Evaluate(run, 2.0).cost, expected);
  EXPECT_EQ(late.ToJson()["metric_options"]["settle_time_s"].get<double>(), 1.5);
  EXPECT_FALSE(Objective().ToJson().contains("metric_options"));
}

// The window must lie in [0, T] of the case: beyond it the objective would silently measure
// nothing (cost 0, "feasible"). The problem refuses it, naming the JSON path.
TEST(Problem, RefusesAWindowOutsideTheHorizon) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  auto message = [&](const char* objective) {
    try {
      const TuningProblem problem(ShortPaperCase(), SmallSpace(base),
                                  Objective::FromJson(nlohmann::json::parse(objective)),
                                  ConstraintOptions{});
      (void)problem;
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_EQ(message(R"({"window": {"end_s": 3}, "terms": [{"metric": "ise"}]})"),
            "objective.window.end_s: 3 must be <= T = 2 s (the case's horizon; omit end_s for T)");
  EXPECT_NE(message(R"({"window": {"begin_s": 2}, "terms": [{"metric": "ise"}]})")
                .find("objective.window.begin_s: 2 must be < T = 2 s"),
            std::string::npos);
  EXPECT_NE(message(R"({"window": {"begin_s": 5, "end_s": 6}, "terms": [{"metric": "ise"}]})")
                .find("objective.window.begin_s"),
            std::string::npos);
  EXPECT_NE(message(R"({"terms": [{"metric": "max_abs_s1_after"}]})")
                .find("objective.metric_options.settle_time_s: 5 must be < the window's end 2 s"),
            std::string::npos);
  EXPECT_EQ(message(R"({"window": {"begin_s": 1, "end_s": 2}, "terms": [{"metric": "ise"}]})"),
            "(accepted)");
  EXPECT_EQ(message(R"({"terms": [{"metric": "max_abs_s1_after"}],
                        "metric_options": {"settle_time_s": 1}})"),
            "(accepted)");
}

// An evaluation carries every metric of its run over the window; a diverged one carries NaN.
TEST(Problem, EvaluationsCarryTheWindowMetrics) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "r", "index": 0, "lower": -50, "upper": 50}]})"),
                                      base);
  const TuningProblem problem(ShortPaperCase(), space,
                              Objective::FromJson(nlohmann::json::parse(
                                  R"({"window": {"begin_s": 1}, "terms": [{"metric": "ise"}],
              "limits": [{"metric": "max_abs_u", "max": 1e4}]})")),
                              ConstraintOptions{});
  TuningProblem::Workspace ws;
  const Evaluation good = problem.Evaluate(problem.space().FromGains(base), ws);
  ASSERT_FALSE(good.failed);
  ASSERT_EQ(good.metrics.size(), model::MetricTable().size());
  const auto run = ShortPaperRun();
  EXPECT_EQ(good.metrics[0].first, "ise");
  EXPECT_EQ(good.metrics[0].second, good.objective);
  EXPECT_LT(good.metrics[0].second, run.metrics.ise);  // over [1, 2] only
  const auto max_u = std::find_if(good.metrics.begin(), good.metrics.end(),
                                  [](const auto& m) { return m.first == "max_abs_u"; });
  ASSERT_NE(max_u, good.metrics.end());
  EXPECT_LT(max_u->second, run.metrics.max_abs_u);  // the peak at t = 0 is outside the window
  EXPECT_EQ(good.margins.back().second, (1e4 - max_u->second) / 1e4);
  // r_1 < 0: A is not Hurwitz and the loop blows up before t = 20 s.
  const TuningProblem long_problem(ShortPaperCase(20.0), space, problem.objective(),
                                   ConstraintOptions{});
  const Evaluation bad = long_problem.Evaluate({-5.0}, ws);
  ASSERT_TRUE(bad.failed);
  ASSERT_EQ(bad.metrics.size(), model::MetricTable().size());
  for (const auto& [name, v] : bad.metrics) EXPECT_TRUE(std::isnan(v)) << name;
}

TEST(Problem, DivergedRunGetsAFinitePenaltyAndIsCounted) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "r", "index": 0, "lower": -50, "upper": 50}]})"),
                                      base);
  const TuningProblem problem(ShortPaperCase(20.0), space, Objective(), ConstraintOptions{});
  TuningProblem::Workspace ws;
  Tracker tracker;
  // r_1 < 0: A is not Hurwitz and the loop blows up before t = 20 s.
  const TuningProblem long_problem(ShortPaperCase(20.0), space, problem.objective(),
                                   ConstraintOptions{});
  const Evaluation bad = long_problem.Evaluate({-5.0}, ws);  // r_1 < 0: A not Hurwitz, blows up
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

// The same bits (NaN payloads aside: a NaN must stay a NaN of the same sign).
bool SameBits(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) {
    return std::isnan(a) && std::isnan(b) && std::signbit(a) == std::signbit(b);
  }
  return std::memcmp(&a, &b, sizeof a) == 0;
}

void ExpectSameEvaluation(const Evaluation& a, const Evaluation& b) {
  const auto same_reals = [](const std::vector<double>& u, const std::vector<double>& v) {
    if (u.size() != v.size()) return false;
    for (size_t k = 0; k < u.size(); ++k)
      if (!SameBits(u[k], v[k])) return false;
    return true;
  };
  const auto same_named = [](const auto& u, const auto& v) {
    if (u.size() != v.size()) return false;
    for (size_t k = 0; k < u.size(); ++k)
      if (u[k].first != v[k].first || !SameBits(u[k].second, v[k].second)) return false;
    return true;
  };
  EXPECT_TRUE(same_reals(a.x, b.x));
  EXPECT_TRUE(SameBits(a.cost, b.cost)) << a.cost << " " << b.cost;
  EXPECT_TRUE(SameBits(a.objective, b.objective)) << a.objective << " " << b.objective;
  EXPECT_TRUE(same_named(a.parts, b.parts));
  EXPECT_TRUE(same_named(a.metrics, b.metrics));
  EXPECT_TRUE(same_named(a.margins, b.margins));
  EXPECT_TRUE(same_reals(a.constraints, b.constraints));
  EXPECT_EQ(a.feasible, b.feasible);
  EXPECT_EQ(a.failed, b.failed);
  EXPECT_EQ(a.failure, b.failure);
  EXPECT_EQ(a.rhs_evals, b.rhs_evals);
  EXPECT_EQ(a.scenarios, b.scenarios);
  EXPECT_TRUE(SameBits(a.yield, b.yield));
  EXPECT_EQ(a.failed_scenarios, b.failed_scenarios);
  EXPECT_EQ(a.violated_draws, b.violated_draws);
  EXPECT_EQ(a.batched_scenarios, b.batched_scenarios);
  EXPECT_EQ(a.batched, b.batched);
}

// Through the JSON text, as a batch evaluated by another process (an MPI worker rank) returns it.
Evaluation RoundTrip(const Evaluation& e) {
  return EvaluationFromJson(nlohmann::json::parse(EvaluationToJson(e).dump()));
}

TEST(Problem, AnEvaluationSurvivesItsJsonTextExactly) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "r", "index": 0, "lower": -50, "upper": 50}]})"),
                                      base);
  ConstraintOptions constraints;
  constraints.conditions = {"ab1"};
  const TuningProblem problem(ShortPaperCase(20.0), space, Objective(), constraints);
  TuningProblem::Workspace ws;
  // A finished run and a diverged one (its metrics NaN).
  for (const double r : {5.0, -5.0}) {
    const Evaluation e = problem.Evaluate({r}, ws);
    ASSERT_FALSE(e.metrics.empty());
    EXPECT_EQ(e.failed, r < 0);
    ExpectSameEvaluation(e, RoundTrip(e));
  }
  // Every field set, with the doubles JSON numbers cannot hold and some that are easy to lose.
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = HUGE_VAL;
  Evaluation e;
  e.x = {0.1 + 0.2, -0.0, 5e-324, 1.7976931348623157e308};
  e.cost = inf;
  e.objective = -inf;
  e.parts = {{"ise", 1.0 / 3.0}, {"ise", 2.0}};  // order and repeats kept
  e.metrics = {{"iae", nan}, {"max_abs_u", -nan}, {"tv_u", 123456789.123456789}};
  e.margins = {{"ab1", -inf}, {"max_abs_u", 1e-300}};
  e.constraints = {nan, 0.0};
  e.feasible = false;
  e.failed = true;
  e.failure = "diverged at t = 1.5 s: \"x\"\n\u00e9";
  e.rhs_evals = 9007199254740993L;  // 2^53 + 1: not a double
  e.scenarios = 64;
  e.yield = 0.984375;
  e.failed_scenarios = 1;
  e.violated_draws = 3;
  e.batched_scenarios = 56;
  e.batched = true;
  const nlohmann::json j = EvaluationToJson(e);
  EXPECT_EQ(j["cost"], "inf");
  EXPECT_EQ(j["metrics"][0][1], "nan");
  EXPECT_EQ(j["metrics"][1][1], "-nan");
  ExpectSameEvaluation(e, RoundTrip(e));
  ExpectSameEvaluation(EvaluationFromJson(j), RoundTrip(RoundTrip(e)));

  // JSON it did not write names the field.
  nlohmann::json bad = j;
  bad["metrics"][2][1] = "NaN";
  try {
    EvaluationFromJson(bad);
    ADD_FAILURE() << "accepted " << bad.dump();
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("evaluation.metrics[2][1]: \"NaN\" must be a number"),
              std::string::npos)
        << error.what();
  }
  bad = j;
  bad.erase("rhs_evals");
  EXPECT_THROW(EvaluationFromJson(bad), std::invalid_argument);
  bad = j;
  bad["feasible"] = 1;
  EXPECT_THROW(EvaluationFromJson(bad), std::invalid_argument);
  // An integer field holds an integer in range: 1.5 is not read as 1.
  for (const nlohmann::json& wrong : {nlohmann::json(1.5), nlohmann::json(1LL << 40)}) {
    bad = j;
    bad["scenarios"] = wrong;
    try {
      EvaluationFromJson(bad);
      ADD_FAILURE() << "accepted " << wrong.dump();
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what())
                    .find("evaluation.scenarios: " + wrong.dump() +
                          " must be an integer in [-2147483648, 2147483647]"),
                std::string::npos)
          << error.what();
    }
  }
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
  EXPECT_FALSE(eh.feasible);  // the paper's gains fail H and bb (docs/model.md 7)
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
  EXPECT_NE(o.Validate().Lines().find("unknown NLopt algorithm 'LN_FOO'"), std::string::npos);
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

// RunTuning (what `fotune tune` and the Python module run): the start is evaluation 1, the best
// is the history's lowest cost, the summary and the exported gains agree with both, and the
// history table has a row per evaluation.
TEST(TuningRun, StartBestHistoryAndSummaryAgree) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const TuningProblem problem(ShortPaperCase(1.0), SmallSpace(base), Objective(),
                              ConstraintOptions{});
  OptimizerSettings settings;
  settings.max_evaluations = 6;
  const std::unique_ptr<Optimizer> optimizer = MakeOptimizer("nlopt:LN_COBYLA", settings);
  int started = 0;
  const TuningRun run =
      RunTuning(problem, *optimizer, base, TuningRunOptions{}, [&](const TuningRun& r) {
        ++started;
        EXPECT_GT(r.start.cost, 0.0);
      });
  EXPECT_EQ(started, 1);
  ASSERT_EQ(static_cast<int>(run.history.size()), run.evaluations);
  EXPECT_GT(run.evaluations, 2);
  EXPECT_EQ(run.history.front().cost, run.start.cost);
  double lowest = run.start.cost;
  for (const Evaluation& e : run.history) lowest = std::min(lowest, e.cost);
  EXPECT_EQ(run.best.cost, lowest);
  EXPECT_LT(run.best.cost, run.start.cost);
  EXPECT_EQ(run.summary["best_cost"].get<double>(), run.best.cost);
  EXPECT_EQ(run.summary["evaluations"].get<int>(), run.evaluations);
  EXPECT_EQ(run.summary["verdict"].get<std::string>(), run.verdict);
  EXPECT_EQ(run.best_gains["provenance"]["evaluations"].get<int>(), run.evaluations);
  EXPECT_TRUE(run.start_clamped.empty());
  const HistoryTable table = MakeHistoryTable(problem, run.history);
  ASSERT_EQ(table.rows.size(), run.history.size());
  EXPECT_EQ(table.columns[0], "evaluation");
  EXPECT_EQ(table.rows.back()[0], static_cast<double>(run.evaluations));
  const std::string csv = HistoryCsv(table);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), run.evaluations + 1);
}

// Base gains outside the space start at the bounds, said in the run and its provenance.
TEST(TuningRun, ABaseOutsideTheSpaceStartsClamped) {
  model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  base.c = {40.0, 2.0, 2.0};  // c is in [0.5, 20]
  const TuningProblem problem(ShortPaperCase(0.5), SmallSpace(base), Objective(),
                              ConstraintOptions{});
  OptimizerSettings settings;
  settings.max_evaluations = 2;
  const TuningRun run = RunTuning(problem, *MakeOptimizer("nlopt:LN_COBYLA", settings), base, {});
  ASSERT_EQ(run.start_clamped.size(), 1u);
  EXPECT_EQ(run.start_clamped[0].given, 40.0);
  EXPECT_DOUBLE_EQ(run.start_clamped[0].used, 20.0);  // through the log scale and back
  EXPECT_EQ(run.best_gains["provenance"]["start_clamped"].size(), 1u);
}

// A set cancel flag ends a tuning with util::Cancelled, through NLopt and through Ceres.
TEST(TuningRun, ACancelledProblemEndsTheRunWithCancelled) {
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  TuningProblem problem(ShortPaperCase(0.5), SmallSpace(base), Objective(), ConstraintOptions{});
  OptimizerSettings settings;
  settings.max_evaluations = 10;  // Ceres' first Jacobian takes 2 D + 1 = 9
  settings.threads = 1;
  for (const char* name : {"nlopt:LN_COBYLA", "ceres"}) {
    const std::unique_ptr<Optimizer> optimizer = MakeOptimizer(name, settings);
    util::CancelFlag cancel;
    problem.set_cancel(&cancel);
    // Not cancelled: the run ends normally; then cancelled from the first evaluation on.
    EXPECT_NO_THROW(RunTuning(problem, *optimizer, base, {})) << name;
    cancel.Cancel();
    EXPECT_THROW(RunTuning(problem, *optimizer, base, {}), util::Cancelled) << name;
    TuningProblem::Workspace workspace;
    EXPECT_THROW(problem.Evaluate(problem.space().FromGains(base), workspace), util::Cancelled);
    problem.set_cancel(nullptr);
    EXPECT_NO_THROW(problem.Evaluate(problem.space().FromGains(base), workspace));
  }
}

}  // namespace
}  // namespace fotune::tuning
