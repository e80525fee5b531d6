// The pareto kind and its pieces: the nondominated filter, the hypervolume, the
// feasibility-first fitness, the archive of a trial, refusals, NSGA-II at 1 and 2 threads, and
// resume after a partial journal.
#include "tuning/pareto.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "studies/engine/engine.h"
#include "studies/kinds/pareto_front.h"
#include "studies/kinds/study_file.h"
#include "tests/source_path.h"

namespace fotune::studies {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using fotune::test_support::Source;

TEST(ParetoFront, NondominatedFilterOnAKnownSet) {
  const std::vector<std::vector<double>> points = {{1, 5}, {2, 3}, {3, 4},   {2, 3},
                                                   {4, 1}, {5, 1}, {0.5, 9}, {3, 3}};
  // {3,4} by {2,3}; the second {2,3} equals the first; {5,1} by {4,1}; {3,3} by {2,3}.
  EXPECT_EQ(tuning::NondominatedIndices(points), (std::vector<size_t>{0, 1, 4, 6}));
  EXPECT_TRUE(tuning::Dominates({1, 2}, {1, 3}));
  EXPECT_FALSE(tuning::Dominates({1, 3}, {1, 3}));
  EXPECT_FALSE(tuning::Dominates({0, 4}, {1, 3}));
  const std::vector<std::vector<double>> three = {{1, 1, 3}, {1, 2, 2}, {2, 2, 2}, {1, 1, 4}};
  EXPECT_EQ(tuning::NondominatedIndices(three), (std::vector<size_t>{0, 1}));
}

TEST(ParetoFront, HypervolumeOnAKnownSet) {
  // A staircase against (4, 4): columns of widths 1, 1, 1 and heights 1, 2, 3; (5, 1) is
  // outside the reference box and adds nothing.
  const tuning::HypervolumeResult hv =
      tuning::Hypervolume({{1, 3}, {2, 2}, {3, 1}, {5, 1}}, {4, 4});
  EXPECT_DOUBLE_EQ(hv.value, 6.0);
  EXPECT_EQ(hv.counted, 3);
  EXPECT_EQ(hv.excluded, 1);
  // Three objectives: one point (1, 1, 1) against (2, 3, 4) bounds a 1 x 2 x 3 box.
  EXPECT_DOUBLE_EQ(tuning::Hypervolume({{1, 1, 1}}, {2, 3, 4}).value, 6.0);
  EXPECT_DOUBLE_EQ(tuning::Hypervolume({}, {2, 3}).value, 0.0);
  EXPECT_THROW(tuning::Hypervolume({{1, 1, 1}}, {2, 3}), std::invalid_argument);
}

tuning::Evaluation Eval(double ise, double u, std::vector<std::pair<std::string, double>> margins,
                        bool failed = false) {
  tuning::Evaluation e;
  e.metrics = {{"ise", ise}, {"max_abs_u", u}, {"tv_u", 7.0}};
  e.margins = std::move(margins);
  e.failed = failed;
  e.objective = failed ? 1.5e6 : ise;
  return e;
}

TEST(ParetoFront, FeasibilityFirstFitnessAndFailedRunsAreNeverPoints) {
  const tuning::ParetoAxes axes({"ise", "max_abs_u"}, {"max_abs_u"});
  const tuning::Evaluation point = Eval(0.2, 80, {{"ab1", 0.1}, {"max_abs_u", -0.5}});
  const tuning::Evaluation slightly = Eval(0.01, 10, {{"ab1", -0.1}});
  const tuning::Evaluation badly = Eval(0.01, 10, {{"ab1", -2.0}});
  const tuning::Evaluation failed = Eval(0.01, 10, {{"ab1", 0.5}}, true);
  // The level margin (max_abs_u) does not restrict the front.
  EXPECT_TRUE(axes.IsPoint(point));
  EXPECT_FALSE(axes.IsPoint(slightly));
  EXPECT_FALSE(axes.IsPoint(failed));
  const auto f = [&](const tuning::Evaluation& e) { return axes.RankedFitness(e, 1e6); };
  EXPECT_EQ(f(point), (std::vector<double>{0.2, 80}));
  EXPECT_TRUE(tuning::Dominates(f(point), f(slightly)));
  EXPECT_TRUE(tuning::Dominates(f(slightly), f(badly)));
  EXPECT_TRUE(tuning::Dominates(f(badly), f(failed)));
  EXPECT_NEAR(axes.Violation(badly), 2.0, 0);

  const json archive = ArchiveJson(axes, {failed, point, slightly, Eval(0.3, 90, {{"ab1", 1}})});
  EXPECT_EQ(archive["failed"], 1);
  EXPECT_EQ(archive["infeasible"], 1);
  EXPECT_EQ(archive["points_seen"], 2);
  ASSERT_EQ(archive["archive"].size(), 1u);  // (0.3, 90) is dominated by (0.2, 80)
  EXPECT_EQ(archive["archive"][0]["objectives"], json({0.2, 80.0}));
  EXPECT_FALSE(archive["archive"][0]["margins"].contains("max_abs_u"));
}

class ParetoStudy : public testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() / ("fotune_pareto_" + std::to_string(::getpid()) + "_" +
                                     testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A tiny study: T = 1 s, the paper's case and gains, paper_core, ISE against max|u|.
  json Study(const std::string& method) const {
    json j = {
        {"name", "tiny_" + method},
        {"kind", "pareto"},
        {"seed", 5},
        {"case", Source("studies/cases/paper_chua.json")},
        {"gains", Source("studies/gains/paper.json")},
        {"space", Source("studies/spaces/paper_core.json")},
        {"horizon_s", 1.0},
        {"pareto",
         {{"objectives", {"ise", "max_abs_u"}}, {"method", method}, {"conditions", "ab,bb"}}}};
    if (method == "epsilon") {
      j["pareto"]["epsilon"] = {
          {"levels", 2}, {"bounds", {{50, 200}}}, {"starts", 2}, {"max_evals", 8}};
    } else {
      j["pareto"]["nsga2"] = {{"population", 16}, {"generations", 3}};
    }
    return j;
  }

  std::string Write(const json& j) const {
    const fs::path p = dir_ / "study.json";
    std::ofstream(p) << j.dump(2);
    return p.string();
  }

  EngineResult Run(const json& j, int threads, const std::string& out, bool resume = false) const {
    const LoadedStudy s = LoadStudy(Write(j));
    EngineOptions o;
    o.out_dir = (dir_ / out).string();
    o.threads = threads;
    o.quiet = true;
    o.sync = false;
    o.resume = resume;
    return RunStudy(s.study, o);
  }

  void ExpectRefused(const json& j, const std::string& fragment) const {
    try {
      LoadStudy(Write(j));
      ADD_FAILURE() << "accepted " << j.dump();
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  }

  fs::path dir_;
};

TEST_F(ParetoStudy, BadInputIsRefusedWithItsJsonPath) {
  json j = Study("epsilon");
  j["pareto"]["objectives"] = {"ise", "max_abs_uu"};
  ExpectRefused(j, "study.pareto.objectives[1]: unknown metric 'max_abs_uu'");
  j["pareto"]["objectives"] = {"ise"};
  ExpectRefused(j, "study.pareto.objectives: 1 given, a front has 2 or 3");
  j["pareto"]["objectives"] = {"ise", "max_abs_u", "tv_u", "iae"};
  ExpectRefused(j, "study.pareto.objectives: 4 given");
  j["pareto"]["objectives"] = {"ise", "ise"};
  ExpectRefused(j, "study.pareto.objectives[1]: 'ise' is objectives[0] already");

  j = Study("epsilon");
  j["pareto"]["limits"] = {{{"metric", "tv_u"}, {"max", 1e4}},
                           {{"metric", "max_abs_u"}, {"max", 85}}};
  ExpectRefused(j, "study.pareto.limits[1]: a limit on 'max_abs_u', which is a Pareto axis");
  j["pareto"]["limits"] = {{{"metric", "tv_uu"}, {"max", 1e4}}};
  ExpectRefused(j, "study.pareto.limits[0].metric: unknown metric 'tv_uu'");
  j = Study("epsilon");
  std::ofstream(dir_ / "objective.json")
      << json{{"terms", {{{"metric", "ise"}}}}, {"limits", {{"max_abs_u", 85}}}}.dump();
  j["objective"] = (dir_ / "objective.json").string();
  ExpectRefused(j, "study.objective.limits: a limit on 'max_abs_u', which is a Pareto axis");

  for (const char* key : {"levels", "starts"}) {
    j = Study("epsilon");
    j["pareto"]["epsilon"][key] = 0;
    ExpectRefused(j, std::string("study.pareto.epsilon.") + key);
  }
  j = Study("epsilon");
  j["pareto"]["epsilon"]["bounds"] = {{50, 200}, {1, 2}};
  ExpectRefused(j, "study.pareto.epsilon.bounds: must list 1 pair(s)");
  j["pareto"]["epsilon"]["bounds"] = {{200, 50}};
  ExpectRefused(j, "study.pareto.epsilon.bounds[0]: [200, 50] must have 0 < lo <= hi");
  j = Study("epsilon");
  j["pareto"]["epsilon"]["optimizer"] = "nlopt:LN_BOBYQA";
  ExpectRefused(j, "study.pareto.epsilon.optimizer");

  for (const char* at : {"", "epsilon"}) {
    j = Study("epsilon");
    (*at ? j["pareto"][at] : j["pareto"])["zz_unknown"] = 1;
    ExpectRefused(j, "zz_unknown: unknown key (allowed: ");
  }
  j = Study("epsilon");
  j["pareto"]["nsga2"] = {{"population", 8}};
  ExpectRefused(j, "study.pareto.nsga2: only with \"method\": \"nsga2\"");
  j = Study("nsga2");
  j["pareto"]["nsga2"]["population"] = 10;
  ExpectRefused(j, "study.pareto.nsga2.population: 10 must be a multiple of 4");
  j["pareto"]["nsga2"] = {{"population", 8}, {"crossover_probability", 1.0}};
  ExpectRefused(j, "crossover_probability: 1 must be in [0, 1)");
  j = Study("nsga2");
  j["pareto"]["nsga2"]["zz_unknown"] = 1;
  ExpectRefused(j, "study.pareto.nsga2.zz_unknown: unknown key (allowed: ");
  j = Study("nsga2");
  j["pareto"]["reference"] = {1.0};
  ExpectRefused(j, "study.pareto.reference");
  j = Study("nsga2");
  j["pareto"]["simulation"] = "fast";
  ExpectRefused(j, "study.pareto.simulation: unknown value 'fast' (valid: single, batch)");
  j["pareto"]["simulation"] = 8;
  ExpectRefused(j, "study.pareto.simulation");
  j = Study("epsilon");
  j["pareto"]["simulation"] = "batch";
  ExpectRefused(j, "study.pareto.simulation: \"batch\" only with \"method\": \"nsga2\"");
}

// Everything but the wall times: the summary and every trial's result.
void ExpectSameRun(const EngineResult& a, const EngineResult& b) {
  EXPECT_EQ(a.summary.dump(), b.summary.dump());
  ASSERT_EQ(a.trials.size(), b.trials.size());
  for (size_t i = 0; i < a.trials.size(); ++i) {
    ASSERT_TRUE(a.trials[i] && b.trials[i]) << i;
    EXPECT_EQ(a.trials[i]->result.dump(), b.trials[i]->result.dump()) << "trial " << i;
  }
}

TEST_F(ParetoStudy, Nsga2FrontIsIdenticalAtOneAndTwoThreadsAndAfterResume) {
  const json j = Study("nsga2");
  const EngineResult one = Run(j, 1, "one");
  const EngineResult two = Run(j, 2, "two");
  ASSERT_EQ(one.failed, 0) << one.summary.dump();
  const json& r = one.summary["result"];
  EXPECT_EQ(r["evaluations"], 16 * 4);  // the first population and 3 generations of 16 offspring
  EXPECT_GT(r["front_size"].get<int>(), 0) << r.dump();
  ExpectSameRun(one, two);

  // A journal cut after generation 1 (as kill -9 would leave it), then --resume.
  fs::create_directories(dir_ / "resumed");
  std::ifstream in(dir_ / "one" / "trials.jsonl");
  std::ofstream cut(dir_ / "resumed" / "trials.jsonl");
  std::string line;
  for (int k = 0; k < 3 && std::getline(in, line); ++k) cut << line << "\n";
  cut << line.substr(0, 10);  // and a torn line
  cut.close();
  const EngineResult resumed = Run(j, 2, "resumed", true);
  EXPECT_EQ(resumed.skipped, 2);
  EXPECT_EQ(resumed.ran, 2);
  ExpectSameRun(one, resumed);
}

// NSGA-II computes its front's exports as tasks (Study::finish), sent as JSON text; the gain
// files are those the kind computes itself without them (the epsilon method's way), byte for
// byte but for the time of writing.
TEST_F(ParetoStudy, Nsga2FrontExportsAsTasksAreTheFilesComputedInPlace) {
  const json j = Study("nsga2");
  const LoadedStudy s = LoadStudy(Write(j));
  const EngineResult r = Run(j, 2, "run");
  ASSERT_TRUE(r.finished.is_array());
  const int front = r.summary["result"]["front_size"].get<int>();
  ASSERT_GT(front, 0);
  EXPECT_EQ(r.finished.size(), static_cast<size_t>(front));
  EXPECT_EQ(r.tasks, 16 * 4 + front);  // the populations' points, then one task per front point
  s.write_outputs(dir_ / "tasks", r.summary, r.trials, r.finished);
  s.write_outputs(dir_ / "in_place", r.summary, r.trials, json());
  const auto without_time = [](const fs::path& file) {
    json g = json::parse(std::ifstream(file));
    g["provenance"].erase("created_utc");
    return g.dump(2);
  };
  for (int k = 0; k < front; ++k) {
    const std::string name = "front/point_" + std::to_string(k) + ".json";
    EXPECT_EQ(without_time(dir_ / "tasks" / name), without_time(dir_ / "in_place" / name)) << k;
  }
  // A result that is not the front point's (another point) is refused: no front files.
  json wrong = r.finished;
  wrong[0]["evaluation"] = wrong[front > 1 ? 1 : 0]["evaluation"];
  if (front > 1) {
    EXPECT_THROW(s.write_outputs(dir_ / "wrong", r.summary, r.trials, wrong), std::runtime_error);
  }
}

TEST_F(ParetoStudy, Nsga2BatchIsIdenticalAtOneAndTwoThreadsAndAgreesWithSingle) {
  json j = Study("nsga2");
  const EngineResult single = Run(j, 2, "single");
  j["pareto"]["simulation"] = "batch";
  const EngineResult one = Run(j, 1, "one");
  const EngineResult two = Run(j, 2, "two");
  ASSERT_EQ(one.failed, 0) << one.summary.dump();
  ExpectSameRun(one, two);
  EXPECT_NE(one.header.fingerprint, single.header.fingerprint);  // part of the definition
  // The path is recorded: in every generation and in the result; "single" records nothing.
  const json& r = one.summary["result"];
  EXPECT_EQ(r["simulation"], "batch");
  EXPECT_EQ(r["batched_evaluations"], 16 * 4);  // two packs of 8 per population, all batched
  EXPECT_FALSE(single.summary["result"].contains("simulation"));
  for (size_t g = 0; g < one.trials.size(); ++g) {
    EXPECT_EQ(one.trials[g]->result["simulation"], "batch");
    EXPECT_EQ(one.trials[g]->result["batched_evaluations"], 16) << g;
    EXPECT_FALSE(single.trials[g]->result.contains("simulation"));
  }
  // Batch against single: the same populations (rounding did not change a selection here) and
  // fronts within the bound of PointBatch.EvaluateManyAgreesWithEvaluateWithinTheMeasuredBound.
  const json& s = single.summary["result"];
  double largest = 0.0;
  for (size_t g = 0; g < one.trials.size(); ++g) {
    EXPECT_EQ(one.trials[g]->result["population"]["x"], single.trials[g]->result["population"]["x"])
        << g;
  }
  ASSERT_EQ(r["front"].size(), s["front"].size());
  for (size_t k = 0; k < s["front"].size(); ++k) {
    EXPECT_EQ(r["front"][k]["trial"], s["front"][k]["trial"]);
    for (const auto& [name, value] : s["front"][k]["objectives"].items()) {
      const double b = r["front"][k]["objectives"][name].get<double>(), v = value.get<double>();
      largest = std::max(largest, std::abs(b - v) / std::abs(v));
    }
  }
  std::printf("front: %zu points, largest relative difference batch - single %.3g\n",
              s["front"].size(), largest);
  EXPECT_LE(largest, 1e-4);
}

TEST_F(ParetoStudy, EpsilonFrontIsIdenticalAtOneAndTwoThreadsAndAfterResume) {
  const json j = Study("epsilon");
  const EngineResult one = Run(j, 1, "one");
  const EngineResult two = Run(j, 2, "two");
  ASSERT_EQ(one.failed, 0) << one.summary.dump();
  EXPECT_EQ(one.trials.size(), 4u);  // 2 levels x 2 starts
  ExpectSameRun(one, two);
  fs::create_directories(dir_ / "resumed");
  std::ifstream in(dir_ / "one" / "trials.jsonl");
  std::ofstream cut(dir_ / "resumed" / "trials.jsonl");
  std::string line;
  for (int k = 0; k < 2 && std::getline(in, line); ++k) cut << line << "\n";
  cut.close();
  const EngineResult resumed = Run(j, 2, "resumed", true);
  EXPECT_EQ(resumed.skipped, 1);
  ExpectSameRun(one, resumed);
}

TEST_F(ParetoStudy, Nsga2CannotBeSharded) {
  const LoadedStudy s = LoadStudy(Write(Study("nsga2")));
  EngineOptions o;
  o.out_dir = (dir_ / "shard").string();
  o.shard = Shard{0, 2};
  o.quiet = true;
  EXPECT_THROW(RunStudy(s.study, o), std::invalid_argument);
  EXPECT_FALSE(fs::exists(dir_ / "shard"));
}

}  // namespace
}  // namespace fotune::studies
