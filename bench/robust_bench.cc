// One robust evaluation (TuningProblem::Evaluate of studies/objectives/robust_ise.json with its
// 32 drawn scenarios, include_nominal off) of the paper's case on a 5 s horizon, with oneTBB
// limited to 1 and to 2 threads (tbb::global_control). The ratio of the two is the parallel
// speed-up of the scenario loop; the results are bitwise the same (tests/tuning/robust_test.cc).
//
//   FOTUNE_SOURCE_DIR=. ./build/bench/robust_bench
#include <benchmark/benchmark.h>
#include <oneapi/tbb/global_control.h>

#include <cstdlib>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "tuning/problem.h"

namespace {

using namespace fotune;

std::string Source(const std::string& relative) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/" + relative;
}

void BM_RobustEvaluate(benchmark::State& state) {
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                                    static_cast<size_t>(state.range(0)));
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = 5;
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const tuning::Space space = tuning::Space::Load(Source("studies/spaces/paper_core.json"), base);
  nlohmann::json objective =
      io::ReadJsonFile(Source("studies/objectives/robust_ise.json"), "objective");
  objective["robust"]["include_nominal"] = false;  // exactly 32 scenarios
  const tuning::TuningProblem problem(spec, space, tuning::Objective::FromJson(objective), {});
  tuning::TuningProblem::Workspace workspace;
  std::vector<double> x = space.Clamp(space.FromGains(base));
  problem.Evaluate(x, workspace);  // warm-up: the 32 scenario workspaces
  for (auto _ : state) {
    x[0] += 1e-9;
    benchmark::DoNotOptimize(problem.Evaluate(x, workspace).cost);
  }
  state.counters["scenarios"] = static_cast<double>(problem.scenarios().size());
}
BENCHMARK(BM_RobustEvaluate)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
