// A population of 32 evaluations of the paper's case (T = 2 s, paper_core, ISE and max|u|) as
// one batch (tuning::EvaluateBatch, what NSGA-II's offspring go through), in a oneTBB arena of 1
// and 2 threads. The ratio of the two is the batch's parallel speed-up (the issue asks >= 1.8x
// on two idle cores; a benchmark, not a timed test). Each also as tuning::EvaluatePacked (the
// simulations batched 8 to a pass, docs/performance.md "Batched simulation"). BM_Cmaes32: a
// pagmo:cmaes run with a population of 32 (the first population and 2 generations, 96
// evaluations, each population one EvaluateBatch batch) in the same arenas.
//
//   FOTUNE_SOURCE_DIR=. ./build/bench/pareto_bench
#include <benchmark/benchmark.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/task_arena.h>

#include <cstdlib>
#include <random>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tuning/nsga2.h"
#include "tuning/pagmo_backend.h"
#include "tuning/problem.h"

namespace {

using namespace fotune;

std::string Source(const std::string& relative) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/" + relative;
}

// Arg 0: threads; arg 1: 0 EvaluateBatch (one simulation per point), 1 EvaluatePacked (packs of
// 8 points, one batched pass each: pareto's "simulation": "batch").
tuning::TuningProblem Problem() {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = 2.0;
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const tuning::Space space = tuning::Space::Load(Source("studies/spaces/paper_core.json"), base);
  tuning::ConstraintOptions constraints;
  constraints.conditions = {"ab1", "ab2", "ab3", "bb1", "bb2", "bb3"};
  return tuning::TuningProblem(spec, space, tuning::Objective(), constraints);
}

void BM_Population32(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const bool packed = state.range(1) != 0;
  const tuning::TuningProblem problem = Problem();
  std::mt19937_64 rng(7);
  const auto lo = problem.LowerBounds(), hi = problem.UpperBounds();
  std::vector<std::vector<double>> population(32);
  for (auto& x : population) {
    for (size_t k = 0; k < lo.size(); ++k)
      x.push_back(std::uniform_real_distribution<double>(lo[k], hi[k])(rng));
  }
  oneapi::tbb::global_control allow(oneapi::tbb::global_control::max_allowed_parallelism,
                                    static_cast<size_t>(threads));
  oneapi::tbb::task_arena arena(threads);
  for (auto _ : state) {
    arena.execute([&] {
      benchmark::DoNotOptimize(packed ? tuning::EvaluatePacked(problem, population)
                                      : tuning::EvaluateBatch(problem, population));
    });
  }
  state.counters["evaluations/s"] = benchmark::Counter(
      static_cast<double>(state.iterations() * population.size()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_Population32)
    ->Args({1, 0})
    ->Args({1, 1})
    ->Args({2, 0})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Arg: threads.
void BM_Cmaes32(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const tuning::TuningProblem problem = Problem();
  tuning::PagmoOptions options;
  options.algorithm = "cmaes";
  options.population = 32;
  options.generations = 2;
  options.max_evaluations = 96;
  const std::vector<double> x0 =
      problem.space().Clamp(problem.space().FromGains(problem.space().base()));
  oneapi::tbb::global_control allow(oneapi::tbb::global_control::max_allowed_parallelism,
                                    static_cast<size_t>(threads));
  oneapi::tbb::task_arena arena(threads);
  for (auto _ : state) {
    arena.execute([&] {
      tuning::Tracker tracker;
      benchmark::DoNotOptimize(tuning::RunPagmo(problem, x0, options, tracker));
    });
  }
  state.counters["evaluations/s"] =
      benchmark::Counter(static_cast<double>(state.iterations() * options.max_evaluations),
                         benchmark::Counter::kIsRate);
}

BENCHMARK(BM_Cmaes32)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
