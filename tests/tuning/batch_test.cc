// Batched simulation (sim/model/batch_simulation.h) on robustness_mc's scenarios of the paper's
// case: every lane bitwise equal to the one-at-a-time run, independent of K and of the lane's
// position, divergence in one lane, refusals; and the one-at-a-time path's bits against a hash
// computed on main before the batch path existed.
#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "sim/model/batch_simulation.h"
#include "tests/source_path.h"
#include "tuning/problem.h"
#include "tuning/robust.h"
#include "tuning/uncertainty.h"
#include "util/seed.h"

namespace fotune::model {
namespace {

using nlohmann::json;

using fotune::test_support::Source;

io::CaseSpec PaperCase(double T) {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = T;
  return spec;
}

// studies/robustness_mc.json's uncertainty, without its alpha draw unless `alpha` (then every
// scenario has its own alpha in [0.95, 1], and its solver options carry it).
std::vector<io::CaseSpec> Scenarios(const io::CaseSpec& base, int count, bool alpha = false) {
  json study = io::ReadJsonFile(Source("studies/robustness_mc.json"), "study");
  json& u = study["montecarlo"]["uncertainty"];
  if (!alpha) u.erase("alpha");
  const io::JsonReader reader(study["montecarlo"], "study.montecarlo");
  const tuning::Uncertainty uncertainty = tuning::ReadUncertainty(reader);
  std::vector<io::CaseSpec> out;
  for (int i = 0; i < count; ++i) {
    json desc;
    out.push_back(tuning::Perturb(base, uncertainty, util::SplitMix64Seed(2026, i), desc));
  }
  return out;
}

struct Lanes {
  std::vector<ClosedLoop> loops;
  std::vector<const ClosedLoop*> pointers;
  std::vector<Eigen::VectorXd> x0;
};

Lanes MakeLanes(const std::vector<io::CaseSpec>& cases, const GainSet& gains) {
  Lanes lanes;
  lanes.loops.reserve(cases.size());
  for (const io::CaseSpec& c : cases) {
    lanes.loops.emplace_back(c.plant, gains, c.reference, c.alpha, FilterKind::kNonlinear);
    lanes.x0.push_back(c.x0);
  }
  for (const ClosedLoop& loop : lanes.loops) lanes.pointers.push_back(&loop);
  return lanes;
}

// Every lane with the bits of its one-at-a-time run.
BatchOptions Exact() {
  BatchOptions o;
  o.vector_exp = false;
  o.vector_trig = false;
  return o;
}

SimulationOptions NoTrace() {
  SimulationOptions o;
  o.record_trace = false;
  return o;
}

bool SameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

// Series, status and every metric bit for bit.
void ExpectSameRun(const SimulationResult& a, const SimulationResult& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.solve.status, b.solve.status);
  EXPECT_EQ(a.solve.steps, b.solve.steps);
  EXPECT_EQ(a.solve.rhs_evaluations, b.solve.rhs_evaluations);
  EXPECT_EQ(a.solve.last_time_s, b.solve.last_time_s);
  EXPECT_EQ(a.solve.failure_time_s, b.solve.failure_time_s);
  EXPECT_EQ(a.solve.message, b.solve.message);
  EXPECT_TRUE(SameBits(a.series.t, b.series.t));
  EXPECT_TRUE(SameBits(a.series.s1, b.series.s1));
  EXPECT_TRUE(SameBits(a.series.u, b.series.u));
  EXPECT_TRUE(SameBits(a.series.y_d, b.series.y_d));
  ASSERT_EQ(a.series.observer_error.size(), b.series.observer_error.size());
  for (size_t i = 0; i < a.series.observer_error.size(); ++i) {
    EXPECT_TRUE(SameBits(a.series.observer_error[i], b.series.observer_error[i]));
  }
  for (const MetricInfo& m : MetricTable()) {
    const double x = a.metrics.*m.member, y = b.metrics.*m.member;
    EXPECT_EQ(std::memcmp(&x, &y, sizeof x), 0) << m.name << ": " << x << " vs " << y;
  }
}

TEST(Batch, EveryLaneHasTheBitsOfItsOneAtATimeRun) {
  const io::CaseSpec base = PaperCase(3);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const std::vector<io::CaseSpec> cases = Scenarios(base, 11);  // one full pack and a partial one
  const Lanes lanes = MakeLanes(cases, gains);
  BatchSimulator batch(Exact());
  const std::vector<SimulationResult> runs =
      batch.Simulate(lanes.pointers, lanes.x0, base.solver, NoTrace());
  ASSERT_EQ(runs.size(), cases.size());
  for (size_t k = 0; k < cases.size(); ++k) {
    const SimulationResult single = Simulate(lanes.loops[k], cases[k].x0, base.solver, NoTrace());
    EXPECT_TRUE(single.solve.ok());
    ExpectSameRun(runs[k], single, "lane " + std::to_string(k));
  }
}

// Lanes of different alpha share one pass (the per-lane pece and history, lane_pece.h), each
// with the bits of its own one-at-a-time run. Scenario 5 runs at alpha = 1 (one exponential
// mode against the others' 30-odd: the padded zero modes) and scenario 9 at lane 0's alpha.
TEST(Batch, LanesOfTheirOwnAlphaHaveTheBitsOfTheirOneAtATimeRuns) {
  const io::CaseSpec base = PaperCase(3);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<io::CaseSpec> cases = Scenarios(base, 16, true);
  cases[5].alpha = cases[5].solver.alpha = 1.0;
  cases[9].alpha = cases[9].solver.alpha = cases[0].alpha;
  for (size_t k = 1; k < cases.size(); ++k) {
    if (k != 5 && k != 9) {
      EXPECT_NE(cases[k].alpha, cases[0].alpha) << k;
    }
    EXPECT_GE(cases[k].alpha, 0.95);
  }
  const Lanes lanes = MakeLanes(cases, gains);
  BatchSimulator batch(Exact());
  const std::vector<SimulationResult> runs =
      batch.Simulate(lanes.pointers, lanes.x0, cases[0].solver, NoTrace());
  ASSERT_EQ(runs.size(), cases.size());
  for (size_t k = 0; k < cases.size(); ++k) {
    const SimulationResult single =
        Simulate(lanes.loops[k], cases[k].x0, cases[k].solver, NoTrace());
    EXPECT_TRUE(single.solve.ok());
    ExpectSameRun(runs[k], single, "lane " + std::to_string(k));
  }
  // The batch's solver options are lane 0's: another alpha is refused.
  EXPECT_NE(BatchRefusal(lanes.pointers, cases[1].solver).find("batch lane 0: alpha"),
            std::string::npos);
}

// With their own alpha too, a lane does not depend on K, on its position or on its neighbours'
// alphas (one alpha: the whole-vector path; several: the per-lane one), with either options.
TEST(Batch, ALaneOfItsOwnAlphaDoesNotDependOnKOrItsPosition) {
  const io::CaseSpec base = PaperCase(2);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<io::CaseSpec> cases = Scenarios(base, 10, true);
  cases[7].alpha = cases[7].solver.alpha = 1.0;
  const std::vector<io::CaseSpec> alone = {cases[3]};
  const std::vector<io::CaseSpec> three = {cases[3], cases[1], cases[7]};
  std::vector<io::CaseSpec> ten = cases;
  std::swap(ten[3], ten[9]);
  for (const bool exact : {true, false}) {
    SCOPED_TRACE(exact ? "libm" : "vector functions");
    BatchSimulator batch(exact ? Exact() : BatchOptions{});
    const Lanes a = MakeLanes(alone, gains), b = MakeLanes(three, gains), c = MakeLanes(ten, gains);
    const SimulationResult r1 = batch.Simulate(a.pointers, a.x0, alone[0].solver, NoTrace())[0];
    const std::vector<SimulationResult> r3 =
        batch.Simulate(b.pointers, b.x0, three[0].solver, NoTrace());
    const SimulationResult r10 = batch.Simulate(c.pointers, c.x0, ten[0].solver, NoTrace())[9];
    ExpectSameRun(r1, r3[0], "K = 1 against K = 3");
    ExpectSameRun(r1, r10, "K = 1 against K = 10");
    // The alpha = 1 lane against it alone.
    const Lanes d = MakeLanes({cases[7]}, gains);
    ExpectSameRun(batch.Simulate(d.pointers, d.x0, cases[7].solver, NoTrace())[0], r3[2],
                  "alpha = 1 alone against K = 3");
  }
}

// A diverging lane among lanes of their own alpha stops alone; its zeros in the history do not
// reach the others.
TEST(Batch, ADivergingLaneOfItsOwnAlphaDropsOutAlone) {
  const io::CaseSpec base = PaperCase(2);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<io::CaseSpec> cases = Scenarios(base, 5, true);
  cases[2].plant.mutable_disturbances()[0].amplitude = 5e4;
  cases[4].alpha = cases[4].solver.alpha = 1.0;
  const Lanes lanes = MakeLanes(cases, gains);
  BatchSimulator batch(Exact());
  const std::vector<SimulationResult> runs =
      batch.Simulate(lanes.pointers, lanes.x0, cases[0].solver, NoTrace());
  for (size_t k = 0; k < cases.size(); ++k) {
    const SimulationResult single =
        Simulate(lanes.loops[k], cases[k].x0, cases[k].solver, NoTrace());
    EXPECT_EQ(single.solve.ok(), k != 2) << k;
    ExpectSameRun(runs[k], single, "lane " + std::to_string(k));
  }
  EXPECT_EQ(runs[2].solve.status, fde::SolveStatus::kDiverged);
  EXPECT_LT(runs[2].solve.failure_time_s, 1.9);
}

TEST(Batch, ALaneDoesNotDependOnKOrItsPosition) {
  const io::CaseSpec base = PaperCase(2);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const std::vector<io::CaseSpec> cases = Scenarios(base, 10);
  // Scenario 3 alone, third of three, and tenth of ten (in the second pack).
  const std::vector<io::CaseSpec> alone = {cases[3]};
  const std::vector<io::CaseSpec> three = {cases[0], cases[1], cases[3]};
  std::vector<io::CaseSpec> ten = cases;
  std::swap(ten[3], ten[9]);
  for (const bool exact : {true, false}) {  // libm in the lanes, and the default options
    SCOPED_TRACE(exact ? "libm" : "vector functions");
    BatchSimulator batch(exact ? Exact() : BatchOptions{});
    const Lanes a = MakeLanes(alone, gains), b = MakeLanes(three, gains), c = MakeLanes(ten, gains);
    const SimulationResult r1 = batch.Simulate(a.pointers, a.x0, base.solver, NoTrace())[0];
    const SimulationResult r3 = batch.Simulate(b.pointers, b.x0, base.solver, NoTrace())[2];
    const SimulationResult r10 = batch.Simulate(c.pointers, c.x0, base.solver, NoTrace())[9];
    ExpectSameRun(r1, r3, "K = 1 against K = 3");
    ExpectSameRun(r1, r10, "K = 1 against K = 10");
  }
}

TEST(Batch, ADivergingLaneDropsOutAlone) {
  const io::CaseSpec base = PaperCase(2);
  GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<io::CaseSpec> cases = Scenarios(base, 4);
  // A disturbance far beyond what the controller can reject: the lane leaves the divergence bound.
  cases[2].plant.mutable_disturbances()[0].amplitude = 5e4;
  const Lanes lanes = MakeLanes(cases, gains);
  BatchSimulator batch(Exact());
  const std::vector<SimulationResult> runs =
      batch.Simulate(lanes.pointers, lanes.x0, base.solver, NoTrace());
  for (size_t k = 0; k < cases.size(); ++k) {
    const SimulationResult single = Simulate(lanes.loops[k], cases[k].x0, base.solver, NoTrace());
    EXPECT_EQ(single.solve.ok(), k != 2) << k;
    ExpectSameRun(runs[k], single, "lane " + std::to_string(k));
  }
  EXPECT_EQ(runs[2].solve.status, fde::SolveStatus::kDiverged);
  EXPECT_GT(runs[2].solve.failure_time_s, 0.0);
  EXPECT_LT(runs[2].solve.failure_time_s, 1.9);
  EXPECT_TRUE(runs[2].metrics.diverged);
  EXPECT_TRUE(runs[3].solve.ok());
  EXPECT_EQ(runs[3].solve.steps, base.solver.NumSteps());
}

TEST(Batch, RefusesWhatItCannotBatch) {
  const io::CaseSpec base = PaperCase(1);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<io::CaseSpec> cases = {base, base};
  Lanes lanes = MakeLanes(cases, gains);
  auto refusal = [&](const fde::FdeOptions& o) { return BatchRefusal(lanes.pointers, o); };
  EXPECT_EQ(refusal(base.solver), "");
  fde::FdeOptions pi2 = base.solver;
  pi2.method = fde::Method::kPi2Implicit;
  EXPECT_NE(refusal(pi2).find("solver.method: 'pi2-implicit' is not batched"), std::string::npos);
  fde::FdeOptions fast = base.solver;
  fast.history = fde::HistoryAlgorithm::kFast;
  EXPECT_NE(refusal(fast).find("solver.history: 'fast' is not batched"), std::string::npos);
  BatchSimulator batch(Exact());
  EXPECT_THROW(batch.Simulate(lanes.pointers, lanes.x0, pi2, NoTrace()), std::invalid_argument);
  SimulationOptions trace;
  EXPECT_THROW(batch.Simulate(lanes.pointers, lanes.x0, base.solver, trace), std::invalid_argument);

  // Lanes may differ in alpha; the solver options are lane 0's.
  cases[1].alpha = 0.97;
  cases[1].solver.alpha = 0.97;
  lanes = MakeLanes(cases, gains);
  EXPECT_EQ(refusal(base.solver), "");
  EXPECT_NE(
      refusal(cases[1].solver).find("batch lane 0: alpha 0.98 differs from the solver's 0.97"),
      std::string::npos)
      << refusal(cases[1].solver);

  cases[1] = base;
  cases[1].plant = Plant::FromExpressions({"-x1", "-x2", "-x3"}, base.plant.disturbances());
  lanes = MakeLanes(cases, gains);
  EXPECT_NE(refusal(base.solver).find("batch lane 1: an expression plant is not batched"),
            std::string::npos);
}

uint64_t Fnv1a(uint64_t h, const void* data, size_t size) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) {
    h ^= bytes[i];
    h *= 1099511628211ull;
  }
  return h;
}

// The one-at-a-time path keeps its bits: FNV-1a of the paper run's series and metrics (nonlinear
// filter, T = 20 s, no trace), computed with main's build at b863e5e, before ClosedLoop's
// right-hand side became loop_kernel.h's template.
TEST(Batch, TheOneAtATimePathKeepsItsBits) {
  const io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const ClosedLoop loop(spec.plant, gains, spec.reference, spec.alpha, FilterKind::kNonlinear);
  const SimulationResult r = Simulate(loop, spec.x0, spec.solver, NoTrace());
  uint64_t h = 14695981039346656037ull;
  for (const auto* v : {&r.series.t, &r.series.s1, &r.series.u, &r.series.y_d}) {
    h = Fnv1a(h, v->data(), sizeof(double) * v->size());
  }
  for (const auto& v : r.series.observer_error) h = Fnv1a(h, v.data(), sizeof(double) * v.size());
  for (const MetricInfo& m : MetricTable()) {
    const double x = r.metrics.*m.member;
    h = Fnv1a(h, &x, sizeof x);
  }
  EXPECT_EQ(r.series.t.size(), 20001u);
  EXPECT_EQ(h, 0x61f188f7805c3c79ull);
}

// The largest relative difference over every metric of the table (statuses must agree).
double MaxRelativeDifference(const SimulationResult& a, const SimulationResult& b) {
  EXPECT_EQ(a.solve.status, b.solve.status);
  double worst = 0;
  for (const MetricInfo& m : MetricTable()) {
    const double x = a.metrics.*m.member, y = b.metrics.*m.member;
    worst = std::max(worst, std::abs(x - y) / std::max(std::abs(y), 1e-300));
  }
  return worst;
}

// The default BatchOptions (vector exp, sin and cos): lanes differ from one-at-a-time runs by
// rounding. Over 256 of these scenarios with the paper's gains the largest relative difference
// on any metric was 3.5e-12 (bench/batch_bench.cc, BM_BatchBound; the runs' own sensitivity to
// one ulp of x1(0) is 3.1e-12), 2.3e-12 on the first 16 that this test runs; the bound asserted
// here is 1e-11.
TEST(Batch, VectorFunctionsDifferByRoundingOnlyOnThePaperGains) {
  const io::CaseSpec base = PaperCase(20);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const std::vector<io::CaseSpec> cases = Scenarios(base, 16);
  const Lanes lanes = MakeLanes(cases, gains);
  BatchSimulator batch;  // the defaults
  std::vector<SimulationResult> runs;
  for (size_t first = 0; first < cases.size(); first += 8) {
    const std::vector<const ClosedLoop*> group(lanes.pointers.begin() + first,
                                               lanes.pointers.begin() + first + 8);
    const std::vector<Eigen::VectorXd> x0(lanes.x0.begin() + first, lanes.x0.begin() + first + 8);
    for (SimulationResult& r : batch.Simulate(group, x0, base.solver, NoTrace())) {
      runs.push_back(std::move(r));
    }
  }
  for (size_t k = 0; k < cases.size(); ++k) {
    const SimulationResult single = Simulate(lanes.loops[k], cases[k].x0, base.solver, NoTrace());
    EXPECT_TRUE(single.solve.ok());
    EXPECT_LE(MaxRelativeDifference(runs[k], single), 1e-11) << "scenario " << k;
  }
}

}  // namespace
}  // namespace fotune::model

namespace fotune::tuning {
namespace {

using nlohmann::json;

std::string Source(const std::string& relative) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/" + relative;
}

// robustness_mc's uncertainty (with or without its alpha draw) on the paper's case, T = 4 s.
TuningProblem RobustProblem(const std::string& simulation, bool alpha, int samples = 11) {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = 4;
  json study = io::ReadJsonFile(Source("studies/robustness_mc.json"), "study");
  json uncertainty = study["montecarlo"]["uncertainty"];
  if (!alpha) uncertainty.erase("alpha");
  json robust = {{"samples", samples},
                 {"seed", 5},
                 {"uncertainty", uncertainty},
                 {"pass", study["montecarlo"]["pass"]}};
  if (!simulation.empty()) robust["simulation"] = simulation;
  const json objective = {
      {"terms", {{{"metric", "ise"}}, {{"metric", "control_energy"}, {"weight", 1e-4}}}},
      {"robust", robust}};
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  Space space = Space::FromJson(json::parse(R"({"parameters": [
      {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"}]})"),
                                gains);
  return TuningProblem(spec, space, Objective::FromJson(objective), {});
}

std::vector<double> PaperPoint(const TuningProblem& p) {
  return p.space().Clamp(p.space().FromGains(io::LoadGainFile(Source("studies/gains/paper.json"))));
}

TEST(RobustBatch, ABadSimulationIsRefusedNamingTheField) {
  try {
    RobustProblem("fast", false);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "objective.robust.simulation: unknown simulation 'fast' (valid: single, batch)"),
              std::string::npos)
        << e.what();
  }
}

TEST(RobustBatch, TheObjectiveRecordsTheBatchPathOnly) {
  EXPECT_FALSE(RobustProblem("", false).objective().robust()->ToJson().contains("simulation"));
  EXPECT_FALSE(
      RobustProblem("single", false).objective().robust()->ToJson().contains("simulation"));
  EXPECT_EQ(RobustProblem("batch", false).objective().robust()->ToJson()["simulation"], "batch");
}

void ExpectSameEvaluation(const Evaluation& a, const Evaluation& b) {
  EXPECT_EQ(std::memcmp(&a.objective, &b.objective, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.cost, &b.cost, sizeof(double)), 0);
  ASSERT_EQ(a.metrics.size(), b.metrics.size());
  for (size_t k = 0; k < a.metrics.size(); ++k) {
    EXPECT_EQ(std::memcmp(&a.metrics[k].second, &b.metrics[k].second, sizeof(double)), 0)
        << a.metrics[k].first;
  }
  EXPECT_EQ(a.yield, b.yield);
  EXPECT_EQ(a.failed_scenarios, b.failed_scenarios);
}

// The robust evaluation with "batch" against "single" and at 1 and 2 threads, with
// robustness_mc's uncertainty without its alpha draw (lanes of one alpha) or with it (every
// scenario its own alpha: the per-lane pece). `samples` draws and the nominal case; `batched` of
// them run in batches (11 draws: one pass of 8, one of 4; 8 draws: one pass of 8, and the ninth
// scenario, fewer than kRobustBatchMinLanes, alone).
void ExpectBatchedAgreesWithSingle(bool alpha, int samples = 11, int batched = 12) {
  SCOPED_TRACE(alpha ? "alpha drawn" : "one alpha");
  SCOPED_TRACE(samples);
  const TuningProblem single = RobustProblem("single", alpha, samples);
  const TuningProblem batch = RobustProblem("batch", alpha, samples);
  const std::vector<double> x = PaperPoint(single);
  TuningProblem::Workspace ws, wb1, wb2;
  const Evaluation es = single.Evaluate(x, ws);
  Evaluation eb1, eb2;
  {
    const tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    eb1 = batch.Evaluate(x, wb1);
  }
  {
    const tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
    eb2 = batch.Evaluate(x, wb2);
  }
  EXPECT_EQ(es.batched_scenarios, 0);
  EXPECT_EQ(eb1.batched_scenarios, batched);
  EXPECT_EQ(eb2.batched_scenarios, batched);
  ExpectSameEvaluation(eb1, eb2);
  EXPECT_EQ(eb1.scenarios, es.scenarios);
  EXPECT_EQ(eb1.yield, es.yield);
  EXPECT_EQ(eb1.failed_scenarios, es.failed_scenarios);
  EXPECT_EQ(eb1.rhs_evals, es.rhs_evals);
  // Means and weighted sums of non-negative metrics keep the per-scenario bound of
  // Batch.VectorFunctionsDifferByRoundingOnlyOnThePaperGains.
  EXPECT_LE(std::abs(eb1.objective - es.objective), 1e-11 * std::abs(es.objective));
  for (size_t k = 0; k < es.metrics.size(); ++k) {
    const double s = es.metrics[k].second, b = eb1.metrics[k].second;
    EXPECT_LE(std::abs(b - s), 1e-11 * std::abs(s)) << es.metrics[k].first;
  }
}

TEST(RobustBatch, BatchedScenariosAgreeWithSingleRunsAndAcrossThreadCounts) {
  ExpectBatchedAgreesWithSingle(false);
}

TEST(RobustBatch, ScenariosOfTheirOwnAlphaAreBatchedToo) { ExpectBatchedAgreesWithSingle(true); }

TEST(RobustBatch, ALastChunkOfFewerThanFourRunsOneAtATime) {
  ExpectBatchedAgreesWithSingle(true, 8, 8);
  ExpectBatchedAgreesWithSingle(true, 2, 0);  // three scenarios: none batched
}

}  // namespace
}  // namespace fotune::tuning
