// The paper's case (T = 20 s, h = 1e-3, pece, 28 states), against the cost of its right-hand
// side alone: `ratio` = simulation time / time of the same number of rhs evaluations. sim_ms and
// rhs_only_ms are the benchmark thread's CPU time (CLOCK_THREAD_CPUTIME_ID), not wall time, so
// that other processes on a shared machine do not inflate them.
//
//   ./build/bench/closed_loop_bench
#include <benchmark/benchmark.h>
#include <time.h>

#include "sim/model/closed_loop.h"
#include "sim/model/simulation.h"
#include "util/heap.h"

namespace {

using namespace fotune;

double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

model::ClosedLoop PaperLoop(model::FilterKind filter) {
  std::vector<model::DisturbanceTerm> d = {{1, 1, 0, 0, ""}, {1, 0.5, 0, 0, ""}, {1, 2, 0, 0, ""}};
  return model::ClosedLoop(model::Plant::ChuaHartley(d), model::PaperGains(), model::Reference{},
                           0.98, filter);
}

fde::FdeOptions PaperSolver(const char* history) {
  fde::FdeOptions o;
  o.alpha = 0.98;
  o.final_time_s = 20.0;
  o.step_s = 1e-3;
  o.method = fde::Method::kPece;
  o.history = fde::HistoryAlgorithmFromName(history);
  return o;
}

void BM_PaperCase(benchmark::State& state, const char* history) {
  const model::ClosedLoop loop = PaperLoop(model::FilterKind::kNonlinear);
  const fde::FdeOptions options = PaperSolver(history);
  fde::FdeSolver solver(options, loop.dim());
  model::SimulationOptions so;
  so.record_trace = false;
  const Eigen::VectorXd x0 = Eigen::Vector3d(0.8, -2.0, 1.0);
  const Eigen::VectorXd X0 = loop.InitialState(x0);
  model::Simulate(loop, x0, options, so, &solver);  // warm-up
  double sim_s = 0, rhs_s = 0;
  long evals = 0;
  for (auto _ : state) {
    const double t0 = ThreadCpuSeconds();
    const auto r = model::Simulate(loop, x0, options, so, &solver);
    const double t1 = ThreadCpuSeconds();
    evals = r.solve.rhs_evaluations;
    // The model's own cost: the same number of rhs evaluations, at states that change a little.
    Eigen::VectorXd X = X0, dX(loop.dim());
    for (long k = 0; k < evals; ++k) {
      loop.Rhs(1e-3 * static_cast<double>(k / 2), X, dX);
      X[0] = X0[0] + 1e-9 * dX[0];
    }
    benchmark::DoNotOptimize(dX.data());
    const double t2 = ThreadCpuSeconds();
    sim_s += t1 - t0;
    rhs_s += t2 - t1;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["sim_ms"] = 1e3 * sim_s / n;
  state.counters["rhs_only_ms"] = 1e3 * rhs_s / n;
  state.counters["ratio"] = sim_s / rhs_s;
  state.counters["rhs_evals"] = static_cast<double>(evals);
}

BENCHMARK_CAPTURE(BM_PaperCase, fast, "fast")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_PaperCase, soe, "soe")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_PaperCase, direct, "direct")->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

int main(int argc, char** argv) {
  fotune::util::KeepLargeFreedBlocksInHeap();  // as the fotune CLI does
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
