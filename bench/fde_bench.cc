// Timing of the FDE solvers with the soe, fast and direct histories, on a 28-dimensional linear
// system D^a X = A X (A tridiagonal, stable), alpha = 0.98, for N = 2^10 .. 2^17 steps. The direct
// O(N^2) history is timed up to 2^15 only (2^17 would take minutes per run).
//
//   ./build/bench/fde_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include "sim/fde/solver.h"

namespace {

using fotune::fde::FdeOptions;
using fotune::fde::FdeSolver;
using fotune::fde::FdeSystem;

constexpr int kDim = 28;

FdeSystem LinearSystem() {
  FdeSystem s;
  s.dim = kDim;
  s.rhs = [](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
    for (int i = 0; i < kDim; ++i) {
      dx[i] = -2.0 * x[i] + (i > 0 ? x[i - 1] : 0.0) + (i + 1 < kDim ? 0.5 * x[i + 1] : 0.0);
    }
  };
  s.jacobian = [](double, const Eigen::VectorXd&, Eigen::MatrixXd& j) {
    j.setZero();
    for (int i = 0; i < kDim; ++i) {
      j(i, i) = -2.0;
      if (i > 0) j(i, i - 1) = 1.0;
      if (i + 1 < kDim) j(i, i + 1) = 0.5;
    }
  };
  return s;
}

void BM_Solve(benchmark::State& state, const char* method, const char* history) {
  const int steps = static_cast<int>(state.range(0));
  FdeOptions options;
  options.alpha = 0.98;
  options.method = fotune::fde::MethodFromName(method);
  options.history = fotune::fde::HistoryAlgorithmFromName(history);
  options.step_s = 1e-3;
  options.final_time_s = steps * options.step_s;
  FdeSolver solver(options, kDim);
  const FdeSystem system = LinearSystem();
  const Eigen::VectorXd x0 = Eigen::VectorXd::LinSpaced(kDim, 1.0, -1.0);
  solver.Solve(system, x0);  // warm-up: first touch of the workspace
  for (auto _ : state) {
    const auto summary = solver.Solve(system, x0);
    benchmark::DoNotOptimize(summary.steps);
  }
  state.counters["steps"] = steps;
  // Seconds per step (the rate of steps, inverted).
  state.counters["s_per_step"] =
      benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsIterationInvariantRate |
                                                         benchmark::Counter::kInvert);
}

void FastRange(benchmark::internal::Benchmark* b) {
  for (int e = 10; e <= 17; ++e) b->Arg(1 << e);
  b->Unit(benchmark::kMillisecond);
}
void DirectRange(benchmark::internal::Benchmark* b) {
  for (int e = 10; e <= 15; ++e) b->Arg(1 << e);
  b->Unit(benchmark::kMillisecond);
}

BENCHMARK_CAPTURE(BM_Solve, pi1_fast, "pi1-explicit", "fast")->Apply(FastRange);
BENCHMARK_CAPTURE(BM_Solve, pi1_soe, "pi1-explicit", "soe")->Apply(FastRange);
BENCHMARK_CAPTURE(BM_Solve, pi1_direct, "pi1-explicit", "direct")->Apply(DirectRange);
BENCHMARK_CAPTURE(BM_Solve, pece_fast, "pece", "fast")->Apply(FastRange);
BENCHMARK_CAPTURE(BM_Solve, pece_soe, "pece", "soe")->Apply(FastRange);
BENCHMARK_CAPTURE(BM_Solve, pece_direct, "pece", "direct")->Apply(DirectRange);
BENCHMARK_CAPTURE(BM_Solve, pi2_fast, "pi2-implicit", "fast")->Apply(FastRange);
BENCHMARK_CAPTURE(BM_Solve, pi2_soe, "pi2-implicit", "soe")->Apply(FastRange);
BENCHMARK_CAPTURE(BM_Solve, pi2_direct, "pi2-implicit", "direct")->Apply(DirectRange);

}  // namespace

BENCHMARK_MAIN();
