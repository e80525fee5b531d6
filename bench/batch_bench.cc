// 32 scenarios of the paper's case (T = 20 s, h = 1e-3, pece, soe) under studies/robustness_mc's
// uncertainty, without its alpha draw (every lane at the case's alpha) or with it (every scenario
// its own alpha in [0.95, 1]: the batch's per-lane pece, sim/fde/lane_pece.h), simulated one at a
// time (model::Simulate, one reused solver per alpha) and as batches (model::BatchSimulator, one
// per pass, as robust objectives keep them) of `lanes` loops, paired: each iteration runs both on
// the same thread, so load on a shared machine affects both alike. Counters are the thread's CPU
// time (CLOCK_THREAD_CPUTIME_ID) per simulation:
//   single_ms   one-at-a-time
//   batch_ms    batched, `lanes` lanes per pass (32 / lanes passes)
//   speedup     single_ms / batch_ms (per core: one thread)
//
//   FOTUNE_SOURCE_DIR=. ./build/bench/batch_bench --benchmark_repetitions=5
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "sim/model/batch_simulation.h"
#include "sim/model/simulation.h"
#include "tuning/uncertainty.h"
#include "util/heap.h"
#include "util/seed.h"

namespace {

using namespace fotune;

double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::string Source(const std::string& relative) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/" + relative;
}

constexpr int kScenarios = 32;

// The scenarios (seed 2026), with or without robustness_mc's alpha draw, and their loops.
struct Scenarios {
  std::vector<io::CaseSpec> cases;
  std::vector<model::ClosedLoop> loops;
};
Scenarios MakeScenarios(int count, const model::GainSet& gains, bool alpha) {
  const io::CaseSpec base = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  nlohmann::json study = io::ReadJsonFile(Source("studies/robustness_mc.json"), "study");
  if (!alpha) study["montecarlo"]["uncertainty"].erase("alpha");
  const tuning::Uncertainty u =
      tuning::ReadUncertainty(io::JsonReader(study["montecarlo"], "study.montecarlo"));
  Scenarios out;
  out.loops.reserve(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    nlohmann::json desc;
    out.cases.push_back(tuning::Perturb(base, u, util::SplitMix64Seed(2026, i), desc));
    const io::CaseSpec& c = out.cases.back();
    out.loops.emplace_back(c.plant, gains, c.reference, c.alpha, model::FilterKind::kNonlinear);
  }
  return out;
}

// One path alone, for profiles (perf record ... --benchmark_filter=BM_OnePath/1): 0 the 32 runs
// one at a time, 1 batched 8 to a pass, 2 batched 8 to a pass with the alpha draw (each lane its
// own alpha).
void BM_OnePath(benchmark::State& state) {
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Scenarios sc = MakeScenarios(kScenarios, gains, state.range(0) == 2);
  model::SimulationOptions so;
  so.record_trace = false;
  fde::FdeSolver solver(sc.cases[0].solver, sc.loops[0].dim());
  std::vector<model::BatchSimulator> batches(kScenarios / 8);
  for (auto _ : state) {
    if (state.range(0) == 0) {
      for (int i = 0; i < kScenarios; ++i) {
        benchmark::DoNotOptimize(
            model::Simulate(sc.loops[i], sc.cases[i].x0, sc.cases[i].solver, so, &solver)
                .metrics.ise);
      }
    } else {
      for (int first = 0; first < kScenarios; first += 8) {
        std::vector<const model::ClosedLoop*> group;
        std::vector<Eigen::VectorXd> x0;
        for (int i = first; i < first + 8; ++i) {
          group.push_back(&sc.loops[i]);
          x0.push_back(sc.cases[i].x0);
        }
        benchmark::DoNotOptimize(
            batches[first / 8].Simulate(group, x0, sc.cases[first].solver, so).back().metrics.ise);
      }
    }
  }
}
BENCHMARK(BM_OnePath)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(3);

// Arguments: lanes per pass; 0 without the alpha draw, 1 with it.
void BM_Batch32(benchmark::State& state) {
  const int lanes = static_cast<int>(state.range(0));
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const Scenarios sc = MakeScenarios(kScenarios, gains, state.range(1) != 0);
  const std::vector<io::CaseSpec>& cases = sc.cases;
  const std::vector<model::ClosedLoop>& loops = sc.loops;
  model::SimulationOptions so;
  so.record_trace = false;
  // Without the alpha draw one solver and one batch simulator for all (as before the per-lane
  // pece); with it one solver per scenario (its alpha) and one batch simulator per pass (its
  // lanes' alphas), as robust objectives keep them.
  const bool alpha = state.range(1) != 0;
  std::vector<std::unique_ptr<fde::FdeSolver>> solvers;
  for (int i = 0; i < (alpha ? kScenarios : 1); ++i) {
    solvers.push_back(std::make_unique<fde::FdeSolver>(cases[i].solver, loops[i].dim()));
  }
  std::vector<model::BatchSimulator> batches(alpha ? (kScenarios + lanes - 1) / lanes : 1);
  auto run_single = [&] {
    for (int i = 0; i < kScenarios; ++i) {
      benchmark::DoNotOptimize(
          model::Simulate(loops[i], cases[i].x0, cases[i].solver, so, solvers[alpha ? i : 0].get())
              .metrics.ise);
    }
  };
  auto run_batch = [&] {
    for (int first = 0; first < kScenarios; first += lanes) {
      std::vector<const model::ClosedLoop*> group;
      std::vector<Eigen::VectorXd> x0;
      for (int i = first; i < first + lanes && i < kScenarios; ++i) {
        group.push_back(&loops[i]);
        x0.push_back(cases[i].x0);
      }
      benchmark::DoNotOptimize(batches[alpha ? first / lanes : 0]
                                   .Simulate(group, x0, cases[first].solver, so)
                                   .back()
                                   .metrics.ise);
    }
  };
  run_single();  // warm-up
  run_batch();
  double single_s = 0, batch_s = 0;
  for (auto _ : state) {
    const double t0 = ThreadCpuSeconds();
    run_single();
    const double t1 = ThreadCpuSeconds();
    run_batch();
    const double t2 = ThreadCpuSeconds();
    single_s += t1 - t0;
    batch_s += t2 - t1;
  }
  const double sims = static_cast<double>(state.iterations()) * kScenarios;
  state.counters["single_ms"] = 1e3 * single_s / sims;
  state.counters["batch_ms"] = 1e3 * batch_s / sims;
  state.counters["speedup"] = single_s / batch_s;
}
BENCHMARK(BM_Batch32)
    ->ArgsProduct({{8, 16, 32}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

// The bound on the difference: `count` scenarios (as above, seed 2026) with the gains of
// `gain_file`, batched (8 lanes a pass) and one at a time; counters: the largest
// relative difference |batch - single| / max(|single|, 1e-300) over every metric of the table and
// every scenario (max_rel_diff), that metric's table index (worst_metric) and scenario
// (worst_scenario); statuses must agree (status_mismatches). Second argument: the default
// BatchOptions (1) or vector_exp and vector_trig off (0: max_rel_diff must be 0); third: without
// robustness_mc's alpha draw (0) or with it (1: every scenario its own alpha).
// For scale, ulp_x0_max_rel is the same largest relative difference between the one-at-a-time
// run and itself with x1(0) moved by one ulp (the dynamics' own amplification of a rounding),
// and metrics_above_1e-12 counts the (scenario, metric) pairs whose batch difference is above
// 1e-12 relative.
void BM_BatchBound(benchmark::State& state, const char* gain_file) {
  const int count = static_cast<int>(state.range(0));
  const model::GainSet gains = io::LoadGainFile(Source(gain_file));
  const Scenarios sc = MakeScenarios(count, gains, state.range(2) != 0);
  const std::vector<io::CaseSpec>& cases = sc.cases;
  const std::vector<model::ClosedLoop>& loops = sc.loops;
  model::SimulationOptions so;
  so.record_trace = false;
  model::BatchOptions batch_options;
  batch_options.vector_exp = batch_options.vector_trig = state.range(1) != 0;
  model::BatchSimulator batch(batch_options);
  double worst = 0, worst_metric = -1, mismatches = 0, failed = 0, worst_scenario = -1;
  double sensitivity = 0, above = 0;
  for (auto _ : state) {
    for (int first = 0; first < count; first += 8) {
      std::vector<const model::ClosedLoop*> group;
      std::vector<Eigen::VectorXd> x0;
      for (int i = first; i < first + 8 && i < count; ++i) {
        group.push_back(&loops[static_cast<size_t>(i)]);
        x0.push_back(cases[static_cast<size_t>(i)].x0);
      }
      const std::vector<model::SimulationResult> runs =
          batch.Simulate(group, x0, cases[static_cast<size_t>(first)].solver, so);
      for (size_t k = 0; k < runs.size(); ++k) {
        const size_t i = static_cast<size_t>(first) + k;
        const model::SimulationResult single =
            model::Simulate(loops[i], cases[i].x0, cases[i].solver, so);
        // The run's own sensitivity: x1(0) one ulp higher, one at a time.
        Eigen::VectorXd nudged = cases[i].x0;
        nudged[0] = std::nextafter(nudged[0], INFINITY);
        const model::SimulationResult ulp = model::Simulate(loops[i], nudged, cases[i].solver, so);
        if (single.solve.status != runs[k].solve.status) ++mismatches;
        if (!single.solve.ok()) ++failed;
        const auto& table = model::MetricTable();
        for (size_t m = 0; m < table.size(); ++m) {
          const double a = runs[k].metrics.*table[m].member;
          const double b = single.metrics.*table[m].member;
          const double rel = std::abs(a - b) / std::max(std::abs(b), 1e-300);
          const double c = ulp.metrics.*table[m].member;
          sensitivity = std::max(sensitivity, std::abs(c - b) / std::max(std::abs(b), 1e-300));
          if (rel > 1e-12) ++above;
          if (rel > worst) {
            worst = rel;
            worst_metric = static_cast<double>(m);
            worst_scenario = static_cast<double>(i);
          }
        }
      }
    }
  }
  state.counters["max_rel_diff"] = worst;
  state.counters["worst_metric"] = worst_metric;
  state.counters["status_mismatches"] = mismatches;
  state.counters["failed_runs"] = failed;
  state.counters["worst_scenario"] = worst_scenario;
  state.counters["metrics_above_1e-12"] = above;
  state.counters["ulp_x0_max_rel"] = sensitivity;
}
BENCHMARK_CAPTURE(BM_BatchBound, paper, "studies/gains/paper.json")
    ->Args({256, 1, 0})
    ->Args({256, 0, 0})
    ->Args({256, 1, 1})
    ->Args({256, 0, 1})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_BatchBound, ceres_tuned_900131d, "tests/data/ceres_tuned_900131d.json")
    ->Args({256, 1, 0})
    ->Args({256, 0, 0})
    ->Args({256, 1, 1})
    ->Args({256, 0, 1})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

}  // namespace

int main(int argc, char** argv) {
  fotune::util::KeepLargeFreedBlocksInHeap();  // as the fotune CLI does
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
