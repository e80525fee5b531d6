// The pagmo: optimizers of the registry (tuning/pagmo_backend.h, tuning/pagmo_algorithms.h):
// every algorithm improves a short tuning and spends exactly its budget (every point served
// from its population's batch), seeded runs repeat bit for bit at any thread count, constraints
// go through the feasibility-first fitness (gaco: natively), and bad settings name the field.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <string>
#include <thread>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tests/source_path.h"
#include "tuning/feasibility.h"
#include "tuning/nsga2.h"
#include "tuning/optimizer.h"
#include "tuning/pagmo_backend.h"
#include "tuning/pareto.h"
#include "tuning/tuning_run.h"
#include "util/cancel.h"

namespace fotune::tuning {
namespace {

using fotune::test_support::Source;

// The paper's case over paper_core (8 coordinates) on a 2 s horizon: about 5 ms a simulation.
TuningProblem CoreProblem(const std::string& conditions = "") {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = 2.0;
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  ConstraintOptions c;
  if (!conditions.empty()) c.conditions = ParseConditionList(conditions, 3);
  return TuningProblem(spec, Space::Load(Source("studies/spaces/paper_core.json"), base),
                       Objective(), c);
}

model::GainSet Base() { return io::LoadGainFile(Source("studies/gains/paper.json")); }

OptimizerSettings Small(unsigned seed = 1) {
  OptimizerSettings s;
  s.population = 8;
  s.max_evaluations = 40;  // the first population and 4 generations of 8
  s.seed = seed;
  return s;
}

std::string MessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no exception)";
}

std::string HistoryBytes(const TuningRun& run) {
  std::string out;
  for (const Evaluation& e : run.history) out += EvaluationToJson(e).dump() + "\n";
  return out;
}

TuningRun Tune(const TuningProblem& problem, const std::string& name,
               const OptimizerSettings& settings, int threads = 0) {
  TuningRunOptions options;
  options.seed = settings.seed;
  options.threads = threads;
  return RunTuning(problem, *MakeOptimizer(name, settings), Base(), options);
}

TEST(PagmoOptimizers, EachImprovesOnItsStartWithinExactlyItsBudget) {
  const TuningProblem problem = CoreProblem();
  OptimizerSettings settings = Small();
  settings.population = 7;  // sade's minimum; the first 7 and 8 generations of 7
  settings.max_evaluations = 63;
  for (const std::string& a : PagmoAlgorithmNames()) {
    const TuningRun run = Tune(problem, "pagmo:" + a, settings);
    EXPECT_EQ(run.optimizer.optimizer, "pagmo:" + a);
    // 1 start, then 7 + 8 * 7: a point pagmo asked that the batch had not served would add one.
    EXPECT_EQ(run.evaluations, 1 + 7 * 9) << a;
    EXPECT_LT(run.best.cost, 0.5 * run.start.cost) << a << ": " << run.optimizer.full;
    EXPECT_EQ(run.optimizer.termination, "GENERATIONS: 8 of 7 points after a first population of 7")
        << a;
  }
}

TEST(PagmoOptimizers, ASeedRepeatsBitForBitAndAnotherSeedDiffers) {
  const TuningProblem problem = CoreProblem();
  for (const char* name : {"pagmo:sade", "pagmo:pso_gen"}) {
    const std::string once = HistoryBytes(Tune(problem, name, Small(3)));
    EXPECT_EQ(HistoryBytes(Tune(problem, name, Small(3))), once) << name;
    EXPECT_NE(HistoryBytes(Tune(problem, name, Small(4))), once) << name;
  }
}

// The populations are evaluated by fotune's batch, each result written by index: one thread or
// two give the same history and the same exported gains (wall time and provenance aside).
TEST(PagmoOptimizers, CmaesGivesTheSameBytesAtOneAndTwoThreads) {
  const TuningProblem problem = CoreProblem("ab");
  const TuningRun one = Tune(problem, "pagmo:cmaes", Small(5), 1);
  const TuningRun two = Tune(problem, "pagmo:cmaes", Small(5), 2);
  EXPECT_EQ(HistoryBytes(one), HistoryBytes(two));
  nlohmann::json a = one.best_gains, b = two.best_gains;
  for (nlohmann::json* j : {&a, &b}) {
    (*j)["provenance"].erase("wall_time_s");
    (*j)["provenance"].erase("created_utc");
  }
  EXPECT_EQ(a.dump(), b.dump());
  const TuningRun gaco = Tune(problem, "pagmo:gaco", Small(5), 1);
  EXPECT_EQ(HistoryBytes(gaco), HistoryBytes(Tune(problem, "pagmo:gaco", Small(5), 2)));
}

TEST(PagmoOptimizers, HardConstraintsRankFeasibleFirstOrGoToGacoNatively) {
  const TuningProblem problem = CoreProblem("ab,bb");
  TuningProblem::Workspace ws;
  const Evaluation e =
      problem.Evaluate(problem.space().Clamp(problem.space().FromGains(Base())), ws);
  const double penalty = problem.objective().divergence_penalty();
  const std::vector<double> f = PagmoFitness(problem, "cmaes", e);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0], FeasibilityFirstCost(e, penalty));
  const std::vector<double> g = PagmoFitness(problem, "gaco", e);
  ASSERT_EQ(g.size(), 1u + static_cast<size_t>(problem.num_hard_constraints()));
  EXPECT_EQ(g[0], e.cost);
  for (size_t k = 0; k < e.constraints.size(); ++k) EXPECT_EQ(g[1 + k], e.constraints[k]);
  // The tiers: a feasible cost < every infeasible one (by violation) < every failed run.
  Evaluation ok;
  ok.cost = ok.objective = 3.0;
  Evaluation slightly = ok, badly = ok, failed = ok;
  slightly.feasible = badly.feasible = false;
  slightly.margins = {{"ab1", -0.1}};
  badly.margins = {{"ab1", -0.5}};
  failed.failed = true;
  failed.cost = failed.objective = penalty;
  EXPECT_EQ(FeasibilityFirstCost(ok, penalty), 3.0);
  EXPECT_LT(FeasibilityFirstCost(ok, penalty), FeasibilityFirstCost(slightly, penalty));
  EXPECT_DOUBLE_EQ(FeasibilityFirstCost(slightly, penalty), 1.1e100);
  EXPECT_LT(FeasibilityFirstCost(slightly, penalty), FeasibilityFirstCost(badly, penalty));
  EXPECT_LT(FeasibilityFirstCost(badly, penalty), FeasibilityFirstCost(failed, penalty));
  // A constrained run ends on a feasible point (the paper's gains are one).
  const TuningRun run = Tune(problem, "pagmo:gaco", Small());
  EXPECT_TRUE(run.best.feasible) << run.optimizer.full;
}

// A cancel flag set while pagmo evolves (after the first population) ends the run with
// util::Cancelled, thrown through pagmo's evolve: from a probed generation (cmaes) and from a
// bfe batch (gaco).
TEST(PagmoOptimizers, ACancelDuringTheGenerationsEndsTheRunWithCancelled) {
  TuningProblem problem = CoreProblem();
  for (const char* name : {"pagmo:cmaes", "pagmo:gaco"}) {
    OptimizerSettings settings = Small();
    settings.max_evaluations = 8 * 10001;  // far more than the run gets to
    const std::unique_ptr<Optimizer> optimizer = MakeOptimizer(name, settings);
    util::CancelFlag cancel;
    problem.set_cancel(&cancel);
    Tracker tracker;
    std::atomic<bool> done = false;
    std::thread watcher([&] {
      while (!done && tracker.count() <= 8) std::this_thread::yield();
      cancel.Cancel();
    });
    const std::vector<double> x0 = problem.space().Clamp(problem.space().FromGains(Base()));
    EXPECT_THROW(optimizer->Run(problem, x0, tracker), util::Cancelled) << name;
    done = true;
    watcher.join();
    EXPECT_GT(tracker.count(), 8) << name;
    problem.set_cancel(nullptr);
  }
}

TEST(PagmoOptimizers, SettingsAreReportedWithPagmosDefaults) {
  const auto cmaes = MakeOptimizer("pagmo:cmaes", Small());
  const nlohmann::json j = cmaes->SettingsJson();
  EXPECT_EQ(j["population"], 8);
  EXPECT_EQ(j["generations"], 4);
  EXPECT_EQ(j["seed"], 1);
  EXPECT_EQ(j["algorithm_options"].dump(),
            R"({"c1":-1.0,"cc":-1.0,"cmu":-1.0,"cs":-1.0,"sigma0":0.5})");
  EXPECT_EQ(j["constraints"], "feasibility-first fitness");
  OptimizerSettings s = Small();
  s.generations = 2;
  s.algorithm_options = {{"variant", 7}};
  const nlohmann::json sade = MakeOptimizer("pagmo:sade", s)->SettingsJson();
  EXPECT_EQ(sade["generations"], 2);
  EXPECT_EQ(sade["algorithm_options"]["variant"], 7);
  // gaco's archive: min(63, population) unless given.
  EXPECT_EQ(MakeOptimizer("pagmo:gaco", Small())->SettingsJson()["algorithm_options"]["ker"], 8);
  for (const char* setting :
       {"max_evaluations", "seed", "population", "generations", "algorithm_options"}) {
    EXPECT_TRUE(cmaes->UsesSetting(setting)) << setting;
  }
  for (const char* setting : {"max_time_s", "local_algorithm", "threads"}) {
    EXPECT_FALSE(cmaes->UsesSetting(setting)) << setting;
  }
  EXPECT_FALSE(MakeOptimizer("nlopt:LN_COBYLA", Small())->UsesSetting("population"));
  EXPECT_FALSE(MakeOptimizer("ceres", Small())->UsesSetting("algorithm_options"));
}

TEST(PagmoOptimizers, BadSettingsNameTheFieldAndTheAllowedValues) {
  EXPECT_NE(MessageOf([] {
              MakeOptimizer("pagmo:cobyla", {});
            }).find("pagmo:NAME with NAME one of cmaes, xnes, sade, pso_gen, gaco"),
            std::string::npos);
  EXPECT_NE(OptimizerNameProblem("pagmo:"), "");
  const std::vector<std::pair<std::string, int>> minimum = {
      {"cmaes", 5}, {"xnes", 4}, {"sade", 7}, {"pso_gen", 2}, {"gaco", 2}};
  for (const auto& [a, least] : minimum) {
    OptimizerSettings s = Small();
    s.population = least - 1;
    EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:" + a, s); }),
              fmt::format("population: {} must be in [{}, 100000] (pagmo:{} needs >= {})",
                          least - 1, least, a, least));
    s.population = least;
    s.max_evaluations = 100;
    if (a == "pso_gen") s.algorithm_options = {{"neighb_param", 2}};
    EXPECT_NO_THROW(MakeOptimizer("pagmo:" + a, s)) << a;
  }
  OptimizerSettings s = Small();
  s.algorithm_options = {{"sigma", 0.3}};
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:cmaes", s); }),
            "algorithm_options.sigma: pagmo:cmaes has no such option (allowed: sigma0, cc, cs, "
            "c1, cmu)");
  s.algorithm_options = {{"sigma0", 0.0}};
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:cmaes", s); }),
            "algorithm_options.sigma0: 0 must be in (0, 1]");
  s.algorithm_options = {{"variant", 2.5}};
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:pso_gen", s); }),
            "algorithm_options.variant: 2.5 must be in [1, 6], a whole number");
  s.algorithm_options = {{"ker", 9}};
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:gaco", s); }),
            "algorithm_options.ker: 9 must be <= population 8 (pagmo:gaco's archive)");
  // Values pagmo accepts and then crashes on (measured): an archive of 1, an lbest ring of fewer
  // than 2 neighbours or more than the swarm.
  s.algorithm_options = {{"ker", 1}};
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:gaco", s); }),
            "algorithm_options.ker: 1 must be in [2, 100000], a whole number, or -1 (automatic)");
  s.algorithm_options = {{"neighb_param", 9}};
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:pso_gen", s); }),
            "algorithm_options.neighb_param: 9 must be in [2, population 8] with neighb_type 2 "
            "(lbest)");
  s.algorithm_options = {{"neighb_param", 9}, {"neighb_type", 3}};
  EXPECT_NO_THROW(MakeOptimizer("pagmo:pso_gen", s));
  s.algorithm_options = {{"threshold", 5}};
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:gaco", s); }),
            "algorithm_options.threshold: 5 must be <= the generations, 4");
  s.algorithm_options.clear();
  s.max_evaluations = 15;
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:xnes", s); }),
            "max_evaluations: 1 generation(s) of 8 after a first population of 8 need 16 "
            "evaluations, max_evaluations is 15");
  s.max_evaluations = 40;
  s.generations = 5;
  EXPECT_EQ(MessageOf([&] { MakeOptimizer("pagmo:xnes", s); }),
            "generations: 5 generation(s) of 8 after a first population of 8 need 48 "
            "evaluations, max_evaluations is 40");
}

}  // namespace
}  // namespace fotune::tuning
