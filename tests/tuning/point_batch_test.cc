// TuningProblem::EvaluateMany (several points of a nominal objective in one batched pass) and
// tuning::EvaluatePacked (NSGA-II's offspring in packs): agreement with Evaluate within the
// measured bound, independence of a lane from its pass and of the thread count, refusals and
// robust objectives falling back to Evaluate's bits.
#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "tests/source_path.h"
#include "tuning/conditions.h"
#include "tuning/feasibility.h"
#include "tuning/nsga2.h"
#include "tuning/problem.h"

namespace fotune::tuning {
namespace {

using nlohmann::json;

using fotune::test_support::Source;

// paper_pareto's problem on a short horizon: the paper's case, paper_core, ISE with ab and bb
// as hard constraints and a limit on tv_u (a limit margin from the run).
TuningProblem PaperProblem(double T, const json& robust = nullptr) {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = T;
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Space space = Space::Load(Source("studies/spaces/paper_core.json"), gains);
  json objective = {{"terms", {{{"metric", "ise"}}}}, {"limits", {{"tv_u", 2e4}}}};
  if (!robust.is_null()) objective["robust"] = robust;
  ConstraintOptions constraints;
  constraints.conditions = ParseConditionList("ab,bb", spec.order());
  return TuningProblem(spec, space, Objective::FromJson(objective), constraints);
}

// The paper's gains (clamped) then uniform draws in the bounds: a first NSGA-II population.
std::vector<std::vector<double>> Population(const TuningProblem& p, int count) {
  std::vector<std::vector<double>> out = {
      p.space().Clamp(p.space().FromGains(io::LoadGainFile(Source("studies/gains/paper.json"))))};
  std::mt19937_64 rng(7);
  const auto lo = p.LowerBounds(), hi = p.UpperBounds();
  while (static_cast<int>(out.size()) < count) {
    std::vector<double> x;
    for (size_t k = 0; k < lo.size(); ++k) {
      x.push_back(std::uniform_real_distribution<double>(lo[k], hi[k])(rng));
    }
    out.push_back(x);
  }
  return out;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

// Every field bitwise.
void ExpectSameBits(const Evaluation& a, const Evaluation& b) {
  EXPECT_EQ(EvaluationToJson(a).dump(), EvaluationToJson(b).dump());
}

TEST(PointBatch, EvaluateManyAgreesWithEvaluateWithinTheMeasuredBound) {
  const TuningProblem problem = PaperProblem(2.0);
  const auto points = Population(problem, 24);
  TuningProblem::Workspace ws, wm;
  const std::vector<Evaluation> many = problem.EvaluateMany(points, wm);
  ASSERT_EQ(many.size(), points.size());
  double largest = 0.0, cost = 0.0;  // relative differences: any metric or margin; the cost
  int finished = 0;
  for (size_t k = 0; k < points.size(); ++k) {
    const Evaluation single = problem.Evaluate(points[k], ws);
    const Evaluation& batch = many[k];
    EXPECT_TRUE(batch.batched) << k;  // three passes of 8
    EXPECT_FALSE(single.batched);
    EXPECT_EQ(batch.x, points[k]);
    EXPECT_EQ(batch.failed, single.failed) << k;
    EXPECT_EQ(batch.feasible, single.feasible) << k;
    EXPECT_EQ(batch.rhs_evals, single.rhs_evals) << k;
    ASSERT_EQ(batch.margins.size(), single.margins.size());
    ASSERT_EQ(batch.constraints.size(), single.constraints.size());
    const size_t conditions = problem.constraints().conditions.size();
    ASSERT_EQ(batch.margins.size(), conditions + 1);  // and tv_u's limit
    for (size_t m = 0; m < conditions; ++m) {         // of the gains alone
      EXPECT_TRUE(SameBits(batch.margins[m].second, single.margins[m].second)) << k;
    }
    ASSERT_EQ(batch.metrics.size(), single.metrics.size());
    if (single.failed) {
      EXPECT_EQ(batch.failure, single.failure) << k;
      EXPECT_TRUE(SameBits(batch.cost, single.cost)) << k;  // the divergence penalty
      continue;
    }
    ++finished;
    const auto relative = [](double b, double s) {
      return s == b ? 0.0 : std::abs(b - s) / std::max(std::abs(s), 1e-300);
    };
    largest =
        std::max(largest, relative(batch.margins.back().second, single.margins.back().second));
    cost = std::max(cost, relative(batch.cost, single.cost));
    for (size_t m = 0; m < single.metrics.size(); ++m) {
      largest = std::max(largest, relative(batch.metrics[m].second, single.metrics[m].second));
    }
  }
  std::printf("finished runs %d of %zu; largest relative difference %.3g (cost %.3g)\n", finished,
              points.size(), largest, cost);
  EXPECT_GT(finished, 0);
  // Measured on these 24 points (the same bits on every x86-64 machine: batch_simulation.h): the
  // cost (ISE) 1.7e-10; any metric or margin 4.1e-5 (tv_u of point 10, a sensitive run), 2.3e-13
  // and less on 19 of the 24 points.
  EXPECT_LE(cost, 1e-9);
  EXPECT_LE(largest, 1e-4);
}

TEST(PointBatch, ALaneDoesNotDependOnItsPassNorOnTheThreads) {
  const TuningProblem problem = PaperProblem(1.0);
  const auto points = Population(problem, 20);
  TuningProblem::Workspace w;
  const std::vector<Evaluation> all = problem.EvaluateMany(points, w);
  // Point 5 in a pass of three, at another position, with a fresh workspace and a reused one.
  const std::vector<std::vector<double>> three = {points[11], points[5], points[0]};
  TuningProblem::Workspace fresh;
  for (TuningProblem::Workspace* ws : {&fresh, &w}) {
    const std::vector<Evaluation> some = problem.EvaluateMany(three, *ws);
    ExpectSameBits(some[1], all[5]);
    ExpectSameBits(some[0], all[11]);
    ExpectSameBits(some[2], all[0]);
  }
  // Packs of 8, 8 and 4 on 1 and 2 threads: EvaluateMany's bits.
  for (const int threads : {1, 2}) {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    const std::vector<Evaluation> packed = EvaluatePacked(problem, points);
    ASSERT_EQ(packed.size(), points.size());
    for (size_t k = 0; k < points.size(); ++k) {
      EXPECT_TRUE(packed[k].batched);
      ExpectSameBits(packed[k], all[k]);
    }
  }
  const auto packs = Packs(points, kPointBatchLanes);
  ASSERT_EQ(packs.size(), 3u);
  EXPECT_EQ(packs[2].size(), 4u);
  EXPECT_EQ(packs[2][0], points[16]);
}

TEST(PointBatch, WhatCannotBatchRunsOneAtATimeWithEvaluatesBits) {
  const TuningProblem problem = PaperProblem(1.0);
  const auto points = Population(problem, 9);
  TuningProblem::Workspace w, ws;
  // The ninth point is a pass of one: alone.
  const std::vector<Evaluation> many = problem.EvaluateMany(points, w);
  EXPECT_TRUE(many[7].batched);
  EXPECT_FALSE(many[8].batched);
  ExpectSameBits(many[8], problem.Evaluate(points[8], ws));

  // A method BatchRefusal refuses: every point alone, Evaluate's bits.
  io::CaseSpec spec = problem.spec();
  spec.solver.method = fde::Method::kPi2Implicit;
  const TuningProblem refused(spec, problem.space(), problem.objective(), problem.constraints());
  const std::vector<Evaluation> alone = refused.EvaluateMany({points[0], points[1]}, w);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_FALSE(alone[k].batched);
    ExpectSameBits(alone[k], refused.Evaluate(points[k], ws));
  }
}

TEST(PointBatch, ARobustObjectiveEvaluatesPointByPoint) {
  const json robust = {{"samples", 3},
                       {"seed", 5},
                       {"uncertainty", {{"plant_parameters_pct", 10}, {"x0_abs", 0.2}}},
                       {"simulation", "batch"}};
  const TuningProblem problem = PaperProblem(1.0, robust);
  const auto points = Population(problem, 3);
  TuningProblem::Workspace w, ws;
  const std::vector<Evaluation> many = problem.EvaluateMany(points, w);
  for (size_t k = 0; k < points.size(); ++k) {
    EXPECT_FALSE(many[k].batched);
    EXPECT_EQ(many[k].scenarios, 4);
    EXPECT_EQ(many[k].batched_scenarios, 4);
    ExpectSameBits(many[k], problem.Evaluate(points[k], ws));
  }
}

}  // namespace
}  // namespace fotune::tuning
