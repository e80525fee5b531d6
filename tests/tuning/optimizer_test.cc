// The optimiser registry and the verdict rule (tuning/optimizer.h).
#include "tuning/optimizer.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tests/source_path.h"
#include "tuning/feasibility.h"
#include "tuning/nlopt_backend.h"

namespace fotune::tuning {
namespace {

using fotune::test_support::Source;

// The paper's case on a short horizon, tuning r_1 alone (r_1 < 0 makes A non-Hurwitz: the loop
// diverges), with the given conditions.
TuningProblem RProblem(const std::string& conditions, double T = 20.0) {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = T;
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Space space = Space::FromJson(nlohmann::json::parse(R"({"parameters": [
      {"name": "r", "index": 0, "lower": -50, "upper": 50}]})"),
                                      base);
  ConstraintOptions c;
  if (!conditions.empty()) c.conditions = ParseConditionList(conditions, 3);
  return TuningProblem(spec, space, Objective(), c);
}

std::string MessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(OptimizerRegistry, MakesEveryNamedBackendAndRefusesOthers) {
  const OptimizerSettings settings;
  for (const std::string& algorithm : NloptAlgorithmNames()) {
    const auto o = MakeOptimizer("nlopt:" + algorithm, settings);
    EXPECT_EQ(o->name(), "nlopt:" + algorithm);
    EXPECT_EQ(o->SettingsJson()["algorithm"], algorithm);
    EXPECT_EQ(o->SettingsJson()["max_evaluations"], settings.max_evaluations);
  }
  EXPECT_EQ(MakeOptimizer("ceres", settings)->name(), "ceres");
  EXPECT_EQ(MakeOptimizer("ceres", settings)->SettingsJson()["max_evaluations"],
            settings.max_evaluations);
  for (const char* bad : {"nlopt:FOO", "cobyla", "", "nlopt:", "ceres2"}) {
    const std::string m = MessageOf([&] { MakeOptimizer(bad, settings); });
    EXPECT_NE(m.find("must be ceres or nlopt:NAME with NAME one of GN_ISRES"), std::string::npos)
        << bad << ": " << m;
    EXPECT_NE(OptimizerNameProblem(bad), "") << bad;
  }
  EXPECT_EQ(OptimizerNameProblem("nlopt:LN_COBYLA"), "");
  OptimizerSettings zero;
  zero.max_evaluations = 0;
  EXPECT_NE(MessageOf([&] { MakeOptimizer("ceres", zero); }).find("max_evaluations"),
            std::string::npos);
  EXPECT_NE(MessageOf([&] { MakeOptimizer("nlopt:LN_COBYLA", zero); }).find("max_evaluations"),
            std::string::npos);
}

TEST(OptimizerRegistry, EachBackendDeclaresTheSettingsItUses) {
  const OptimizerSettings settings;
  const auto cobyla = MakeOptimizer("nlopt:LN_COBYLA", settings);
  const auto mlsl = MakeOptimizer("nlopt:GN_MLSL", settings);
  const auto ceres = MakeOptimizer("ceres", settings);
  const auto isres = MakeOptimizer("nlopt:GN_ISRES", settings);
  for (const char* s : {"max_evaluations", "max_time_s"}) {
    EXPECT_TRUE(cobyla->UsesSetting(s)) << s;
  }
  // The seed acts only on the stochastic algorithms (GN_MLSL's starts are a Sobol sequence).
  EXPECT_FALSE(cobyla->UsesSetting("seed"));
  EXPECT_FALSE(mlsl->UsesSetting("seed"));
  EXPECT_TRUE(isres->UsesSetting("seed"));
  EXPECT_FALSE(cobyla->UsesSetting("threads"));
  EXPECT_FALSE(cobyla->UsesSetting("local_algorithm"));
  EXPECT_TRUE(mlsl->UsesSetting("local_algorithm"));
  EXPECT_TRUE(ceres->UsesSetting("max_evaluations"));
  EXPECT_TRUE(ceres->UsesSetting("threads"));
  for (const char* s : {"max_time_s", "seed", "local_algorithm"}) {
    EXPECT_FALSE(ceres->UsesSetting(s)) << s;
  }
}

TEST(OptimizerRegistry, CheckProblemRefusesWhatABackendCannotRun) {
  const OptimizerSettings settings;
  const TuningProblem hard = RProblem("ab");
  EXPECT_NE(MessageOf([&] {
              MakeOptimizer("nlopt:LN_BOBYQA", settings)->CheckProblem(hard);
            }).find("nlopt:LN_BOBYQA does not take hard constraints"),
            std::string::npos);
  EXPECT_NO_THROW(MakeOptimizer("nlopt:LN_COBYLA", settings)->CheckProblem(hard));
  EXPECT_NO_THROW(MakeOptimizer("nlopt:LN_BOBYQA", settings)->CheckProblem(RProblem("")));
  EXPECT_NO_THROW(MakeOptimizer("ceres", settings)->CheckProblem(hard));
}

TEST(Verdict, FollowsTheBestPointAndTheConstraints) {
  const TuningProblem free = RProblem(""), constrained = RProblem("ab");
  TuningProblem::Workspace ws;
  const Evaluation diverged = free.Evaluate({-5.0}, ws), fine = free.Evaluate({5.0}, ws);
  ASSERT_TRUE(diverged.failed);
  ASSERT_FALSE(fine.failed);
  EXPECT_EQ(JudgeTuning(free, diverged), Verdict::kFailed);
  EXPECT_EQ(JudgeTuning(free, fine), Verdict::kUnconstrained);
  const Evaluation c_diverged = constrained.Evaluate({-5.0}, ws);
  EXPECT_EQ(JudgeTuning(constrained, c_diverged), Verdict::kFailed);
  const Evaluation c_fine = constrained.Evaluate({5.0}, ws);
  EXPECT_EQ(JudgeTuning(constrained, c_fine),
            c_fine.feasible ? Verdict::kFeasible : Verdict::kInfeasible);
  EXPECT_STREQ(VerdictName(Verdict::kFailed), "failed");
  EXPECT_STREQ(VerdictName(Verdict::kInfeasible), "infeasible");
}

// An optimiser whose every evaluated point diverged (here: a budget of one simulation at a
// diverging start) has failed, whatever the constraints; with room to move it finds r_1 > 0.
TEST(Verdict, ALocalRunThatNeverLeavesADivergingStartFails) {
  const TuningProblem problem = RProblem("");
  OptimizerSettings settings;
  settings.max_evaluations = 1;
  Tracker stuck;
  const OptimizerSummary s =
      MakeOptimizer("nlopt:LN_BOBYQA", settings)->Run(problem, {-40.0}, stuck);
  EXPECT_EQ(s.optimizer, "nlopt:LN_BOBYQA");
  EXPECT_EQ(s.evaluations, 1);
  EXPECT_EQ(stuck.count(), 1);
  EXPECT_TRUE(s.best.failed);
  EXPECT_EQ(JudgeTuning(problem, s.best), Verdict::kFailed);
  settings.max_evaluations = 8;
  Tracker moved;
  const OptimizerSummary t =
      MakeOptimizer("nlopt:LN_BOBYQA", settings)->Run(problem, {-40.0}, moved);
  EXPECT_FALSE(t.best.failed) << t.full;
  EXPECT_GT(t.best.x[0], 0.0);
  EXPECT_EQ(JudgeTuning(problem, t.best), Verdict::kUnconstrained);
}

}  // namespace
}  // namespace fotune::tuning
