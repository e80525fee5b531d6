#include "sim/model/simulation.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace fotune::model {

std::vector<std::string> TraceColumns(int n, bool applied) {
  std::vector<std::string> c = {"t"};
  for (int i = 1; i <= n; ++i) c.push_back(fmt::format("x{}", i));
  for (int i = 1; i <= n; ++i) c.push_back(fmt::format("xh{}", i));
  c.push_back("y_d");
  c.push_back("u");
  for (int i = 1; i <= n; ++i) c.push_back(fmt::format("S{}", i));
  for (int i = 1; i < n; ++i) c.push_back(fmt::format("theta{}", i));
  for (int i = 1; i < n; ++i) c.push_back(fmt::format("Mh{}", i));
  for (int i = 1; i <= n; ++i) c.push_back(fmt::format("Dh{}", i));
  for (int i = 1; i <= n; ++i) c.push_back(fmt::format("xi_norm{}", i));
  if (applied) c.push_back("u_applied");
  return c;
}

namespace {

int SampleStride(const fde::FdeOptions& solver_options, const SimulationOptions& options) {
  if (!(options.sample_dt_s > 0.0) || !std::isfinite(options.sample_dt_s)) {
    throw std::invalid_argument(
        fmt::format("sample_dt: {} must be finite and > 0", options.sample_dt_s));
  }
  const double h = solver_options.step_s;
  if (!(options.sample_dt_s <= solver_options.final_time_s)) {
    throw std::invalid_argument(fmt::format("sample_dt: {} must be <= T = {}", options.sample_dt_s,
                                            solver_options.final_time_s));
  }
  const double ratio = options.sample_dt_s / h;
  const long stride = std::lround(ratio);
  if (stride < 1) {
    throw std::invalid_argument(
        fmt::format("sample_dt: {} must be >= h = {}", options.sample_dt_s, h));
  }
  if (std::abs(ratio - static_cast<double>(stride)) > 1e-9 * ratio) {
    const long below = static_cast<long>(std::floor(ratio));
    throw std::invalid_argument(fmt::format(
        "sample_dt: {} is not a multiple of h = {} (nearest: {} or {})", options.sample_dt_s, h,
        static_cast<double>(below) * h, static_cast<double>(below + 1) * h));
  }
  return static_cast<int>(stride);
}

}  // namespace

namespace internal {

void FinishRun(SimulationResult& r, double horizon_s) {
  r.metrics = ComputeMetrics(r.series, horizon_s);
  r.metrics.diverged = r.solve.status != fde::SolveStatus::kOk;
  r.metrics.diverged_at = r.solve.failure_time_s;
  r.metrics.status = fde::SolveStatusName(r.solve.status);
  r.metrics.message = r.solve.message;
  r.metrics.wall_time_s = r.solve.wall_time_s;
  r.metrics.steps = r.solve.steps;
  r.metrics.rhs_evals = r.solve.rhs_evaluations;
}

}  // namespace internal

SimulationResult Simulate(const ClosedLoop& loop, const Eigen::VectorXd& x0,
                          const fde::FdeOptions& requested_options,
                          const SimulationOptions& options, fde::FdeSolver* solver) {
  // The case's orders: the plant's states at theirs, the controller's at the design order.
  const fde::FdeOptions solver_options = LoopSolverOptions(loop, requested_options);
  const int stride = SampleStride(solver_options, options);
  loop.UseGrid(solver_options.step_s, solver_options.NumSteps());
  std::unique_ptr<fde::FdeSolver> own;
  if (solver == nullptr || solver->dim() != loop.dim() || solver->options() != solver_options) {
    own = std::make_unique<fde::FdeSolver>(solver_options, loop.dim());
    solver = own.get();
  }
  const int n = loop.order();
  const Layout& L = loop.layout();
  SimulationResult r;
  const bool applied = loop.plant().actuator().saturates();
  r.series.Reserve(n, static_cast<size_t>(solver_options.NumSteps()) + 1, applied);
  if (options.record_trace) r.trace_columns = TraceColumns(n, applied);

  Signals s;
  const Eigen::VectorXd X0 = loop.InitialState(x0);
  r.solve = solver->Solve(loop.AsSystem(), X0, [&](int step, double t, const Eigen::VectorXd& X) {
    if (step % util::kCancelPollSteps == 0) util::ThrowIfCancelled(options.cancel);
    // Every signal on the trace's steps, S_1, u and y_d (the same values) on the others.
    const bool trace_row = options.record_trace && step % stride == 0;
    ClosedLoop::StepSignals step_signals;
    if (trace_row) {
      loop.Evaluate(t, X, s);
      step_signals = {s.S[0], s.u, s.y_d, s.u_applied};
    } else {
      step_signals = loop.EvaluateStep(t, X);
    }
    r.series.t.push_back(t);
    r.series.s1.push_back(step_signals.s1);
    r.series.u.push_back(step_signals.u);
    r.series.y_d.push_back(step_signals.y_d);
    if (applied) r.series.u_applied.push_back(step_signals.u_applied);
    for (int i = 0; i < n; ++i) {
      r.series.observer_error[static_cast<size_t>(i)].push_back(X[L.x + i] - X[L.xh + i]);
    }
    if (!trace_row) return;
    std::vector<double> row;
    row.reserve(r.trace_columns.size());
    row.push_back(t);
    for (int i = 0; i < n; ++i) row.push_back(X[L.x + i]);
    for (int i = 0; i < n; ++i) row.push_back(X[L.xh + i]);
    row.push_back(s.y_d);
    row.push_back(s.u);
    for (int i = 0; i < n; ++i) row.push_back(s.S[static_cast<size_t>(i)]);
    for (int i = 0; i < n - 1; ++i) row.push_back(X[L.theta + i]);
    for (int i = 0; i < n - 1; ++i) row.push_back(X[L.Mh + i]);
    for (int i = 0; i < n; ++i) row.push_back(s.Dh[static_cast<size_t>(i)]);
    for (int i = 0; i < n; ++i) row.push_back(s.xi_norm[static_cast<size_t>(i)]);
    if (applied) row.push_back(s.u_applied);
    r.trace.push_back(std::move(row));
  });
  internal::FinishRun(r, solver_options.final_time_s);
  return r;
}

nlohmann::json RunMetricsJson(const SimulationResult& result, const std::string& case_name,
                              const std::string& filter, const fde::FdeOptions& solver_options,
                              bool free) {
  nlohmann::json metrics = result.metrics.ToJson();
  metrics["case"] = case_name;
  metrics["filter"] = free ? "none (free plant)" : filter;
  metrics["method"] = fde::MethodName(solver_options.method);
  metrics["history"] = fde::HistoryAlgorithmName(solver_options.history);
  metrics["h"] = solver_options.step_s;
  metrics["T"] = solver_options.final_time_s;
  if (free) {
    for (const std::string& key : MetricNames()) metrics.erase(key);
    metrics.erase("max_obs_err_tail");
  }
  return metrics;
}

SimulationResult SimulateFree(const Plant& plant, const Eigen::VectorXd& x0,
                              const fde::FdeOptions& requested_options,
                              const SimulationOptions& options) {
  const fde::FdeOptions solver_options = FreePlantSolverOptions(plant, requested_options);
  const int stride = SampleStride(solver_options, options);
  const int n = plant.order();
  fde::FdeSolver solver(solver_options, n);
  SimulationResult r;
  r.trace_columns = {"t"};
  for (int i = 1; i <= n; ++i) r.trace_columns.push_back(fmt::format("x{}", i));
  r.solve =
      solver.Solve(FreePlantSystem(plant), x0, [&](int step, double t, const Eigen::VectorXd& x) {
        if (step % util::kCancelPollSteps == 0) util::ThrowIfCancelled(options.cancel);
        if (!options.record_trace || step % stride != 0) return;
        std::vector<double> row = {t};
        for (int i = 0; i < n; ++i) row.push_back(x[i]);
        r.trace.push_back(std::move(row));
      });
  internal::FinishRun(r, solver_options.final_time_s);
  return r;
}

}  // namespace fotune::model
