// One tuning evaluation (TuningProblem::Evaluate: gains -> closed loop -> simulation -> cost) on
// a short horizon, for the built-in plant and the same plant written as muparser expressions
// (studies/cases/chua_expression.json). The difference between the two is the cost of the
// expression plant: its evaluation, and whatever is rebuilt per evaluation.
//
//   FOTUNE_SOURCE_DIR=. ./build/bench/tuning_bench
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tuning/problem.h"

namespace {

using namespace fotune;

std::string Source(const std::string& relative) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/" + relative;
}

void BM_Evaluate(benchmark::State& state, const char* case_file, double horizon_s) {
  io::CaseSpec spec = io::LoadCaseFile(Source(case_file));
  spec.solver.final_time_s = horizon_s;
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const tuning::Space space = tuning::Space::FromJson(
      nlohmann::json::parse(
          R"({"parameters": [{"name": "c", "lower": 0.5, "upper": 20, "scale": "log"}]})"),
      base);
  const tuning::TuningProblem problem(spec, space, tuning::Objective(), {});
  tuning::TuningProblem::Workspace workspace;
  std::vector<double> x = space.FromGains(base);
  problem.Evaluate(x, workspace);  // warm-up: the solver's workspace
  for (auto _ : state) {
    x[0] += 1e-9;  // a new point each time, as in a search
    benchmark::DoNotOptimize(problem.Evaluate(x, workspace).cost);
  }
}

BENCHMARK_CAPTURE(BM_Evaluate, builtin_T0_1, "studies/cases/paper_chua.json", 0.1)
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(1.0);
BENCHMARK_CAPTURE(BM_Evaluate, expression_T0_1, "studies/cases/chua_expression.json", 0.1)
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(1.0);
BENCHMARK_CAPTURE(BM_Evaluate, builtin_T2, "studies/cases/paper_chua.json", 2.0)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);
BENCHMARK_CAPTURE(BM_Evaluate, expression_T2, "studies/cases/chua_expression.json", 2.0)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
