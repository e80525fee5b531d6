// One robust evaluation (TuningProblem::Evaluate of studies/objectives/robust_ise.json with its
// 32 drawn scenarios, include_nominal off) of the paper's case on a 5 s horizon, with oneTBB
// limited to 1 and to 2 threads (tbb::global_control; first argument). Second argument: 0 the
// objective as shipped (its uncertainty draws alpha), one scenario at a time,
// 1 without the alpha draw, one scenario at a time, 2 without it and "simulation": "batch"
// (every scenario batched: `batched` = 32), 3 as shipped with "simulation": "batch" (every
// scenario batched, each lane its own alpha). The ratio of 1 and 2 threads is the parallel
// speed-up of the scenario loop, that of 1 and 2 (or 0 and 3) the batch's; the results are bitwise
// the same at any thread count (tests/tuning/robust_test.cc, batch_test.cc).
//
// BM_RobustPaired: the objective as shipped (its 33 scenarios, alpha drawn), "single" against
// "batch" (lanes may differ in alpha: `batched` = 32, the 33rd alone one at a time,
// tuning::kRobustBatchMinLanes), evaluated alternately in each iteration on one thread and timed
// by the thread's CPU clock (paired in one process): single_ms, batch_ms per evaluation and
// speedup.
//
//   FOTUNE_SOURCE_DIR=. ./build/bench/robust_bench
#include <benchmark/benchmark.h>
#include <oneapi/tbb/global_control.h>
#include <time.h>

#include <cstdlib>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "tuning/problem.h"
#include "util/heap.h"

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
  if (state.range(1) == 1 || state.range(1) == 2) {
    objective["robust"]["uncertainty"].erase("alpha");
  }
  if (state.range(1) >= 2) objective["robust"]["simulation"] = "batch";
  const tuning::TuningProblem problem(spec, space, tuning::Objective::FromJson(objective), {});
  tuning::TuningProblem::Workspace workspace;
  std::vector<double> x = space.Clamp(space.FromGains(base));
  problem.Evaluate(x, workspace);  // warm-up: the 32 scenario workspaces
  for (auto _ : state) {
    x[0] += 1e-9;
    benchmark::DoNotOptimize(problem.Evaluate(x, workspace).cost);
  }
  state.counters["scenarios"] = static_cast<double>(problem.scenarios().size());
  state.counters["batched"] = problem.Evaluate(x, workspace).batched_scenarios;
}
BENCHMARK(BM_RobustEvaluate)
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({1, 1})
    ->Args({1, 2})
    ->Args({2, 1})
    ->Args({2, 2})
    ->Args({1, 3})
    ->Args({2, 3})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void BM_RobustPaired(benchmark::State& state) {
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, 1);
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = 5;
  const model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  const tuning::Space space = tuning::Space::Load(Source("studies/spaces/paper_core.json"), base);
  nlohmann::json objective =
      io::ReadJsonFile(Source("studies/objectives/robust_ise.json"), "objective");
  const tuning::TuningProblem single(spec, space, tuning::Objective::FromJson(objective), {});
  objective["robust"]["simulation"] = "batch";
  const tuning::TuningProblem batch(spec, space, tuning::Objective::FromJson(objective), {});
  tuning::TuningProblem::Workspace ws, wb;
  std::vector<double> x = space.Clamp(space.FromGains(base));
  single.Evaluate(x, ws);  // warm-up: the scenario workspaces
  batch.Evaluate(x, wb);
  double single_s = 0, batch_s = 0;
  for (auto _ : state) {
    x[0] += 1e-9;
    const double t0 = ThreadCpuSeconds();
    benchmark::DoNotOptimize(single.Evaluate(x, ws).cost);
    const double t1 = ThreadCpuSeconds();
    benchmark::DoNotOptimize(batch.Evaluate(x, wb).cost);
    const double t2 = ThreadCpuSeconds();
    single_s += t1 - t0;
    batch_s += t2 - t1;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["single_ms"] = 1e3 * single_s / n;
  state.counters["batch_ms"] = 1e3 * batch_s / n;
  state.counters["speedup"] = single_s / batch_s;
  state.counters["scenarios"] = static_cast<double>(batch.scenarios().size());
  state.counters["batched"] = batch.Evaluate(x, wb).batched_scenarios;
}
BENCHMARK(BM_RobustPaired)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace

int main(int argc, char** argv) {
  fotune::util::KeepLargeFreedBlocksInHeap();  // as the fotune CLI does
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
