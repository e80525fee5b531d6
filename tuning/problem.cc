#include "tuning/problem.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "sim/model/batch_plan.h"
#include "tuning/conditions.h"
#include "tuning/feasibility.h"

namespace fotune::tuning {

ConstraintMode ConstraintModeFromName(const std::string& name) {
  if (name == "hard") return ConstraintMode::kHard;
  if (name == "penalty") return ConstraintMode::kPenalty;
  throw std::invalid_argument(
      fmt::format("--constraint-mode: unknown mode '{}' (valid: hard, penalty)", name));
}

const char* ConstraintModeName(ConstraintMode mode) {
  return mode == ConstraintMode::kHard ? "hard" : "penalty";
}

TuningProblem::TuningProblem(io::CaseSpec spec, Space space, Objective objective,
                             ConstraintOptions constraints, model::FilterKind filter)
    : spec_(std::move(spec)),
      space_(std::move(space)),
      objective_(std::move(objective)),
      constraints_(std::move(constraints)),
      filter_(filter) {
  if (space_.order() != spec_.order()) {
    throw std::invalid_argument(fmt::format(
        "space: its base gain set has n = {}, the case has n = {}", space_.order(), spec_.order()));
  }
  if (!(constraints_.penalty_weight > 0 && constraints_.penalty_weight <= 1e100)) {
    throw std::invalid_argument(fmt::format(
        "penalty_weight: {} is outside the allowed range (0, 1e100]", constraints_.penalty_weight));
  }
  objective_.CheckHorizon(spec_.solver.final_time_s);
  if (objective_.robust()) scenarios_ = MakeScenarios(*objective_.robust(), spec_);
  for (const auto& c : constraints_.conditions) hard_names_.push_back(c);
  for (const auto& l : objective_.limits()) hard_names_.push_back(l.name);
  if (constraints_.mode == ConstraintMode::kPenalty) hard_names_.clear();
}

std::vector<std::pair<std::string, double>> TuningProblem::ConditionMargins(
    const model::GainSet& g) const {
  std::vector<std::pair<std::string, double>> out;
  if (constraints_.conditions.empty()) return out;
  const ConditionReport report = CheckConditions(g);
  double max_real = 0.0;
  for (const auto& e : report.eig_A) max_real = std::max(max_real, e.real());
  const double unstable = -2.0 - std::log1p(max_real);
  const std::vector<NormalisedMargin> all = NormalisedMargins(report, g);
  for (const auto& name : constraints_.conditions) {
    const auto it = std::find_if(all.begin(), all.end(),
                                 [&](const NormalisedMargin& m) { return m.name == name; });
    if (it == all.end()) throw std::invalid_argument("unknown condition " + name);
    const double m = std::isfinite(it->normalised) && report.hurwitz ? it->normalised : unstable;
    out.emplace_back(name, m);
  }
  return out;
}

model::SimulationResult TuningProblem::Simulate(const model::GainSet& gains, Workspace& workspace,
                                                bool record_trace) const {
  return SimulateCase(spec_, gains, workspace, record_trace);
}

const model::ClosedLoop& TuningProblem::PrepareLoop(const io::CaseSpec& spec,
                                                    const model::GainSet& gains,
                                                    Workspace& workspace) const {
  if (!workspace.loop || workspace.loop_owner != this) {
    workspace.loop =
        std::make_unique<model::ClosedLoop>(spec.plant, gains, spec.reference, spec.alpha, filter_);
    workspace.loop_owner = this;
  } else {
    workspace.loop->SetGains(gains);
  }
  return *workspace.loop;
}

model::SimulationResult TuningProblem::SimulateCase(const io::CaseSpec& spec,
                                                    const model::GainSet& gains,
                                                    Workspace& workspace, bool record_trace) const {
  const model::ClosedLoop& loop = PrepareLoop(spec, gains, workspace);
  if (!workspace.solver || workspace.solver->dim() != loop.dim()) {
    workspace.solver =
        std::make_unique<fde::FdeSolver>(model::LoopSolverOptions(loop, spec.solver), loop.dim());
  }
  model::SimulationOptions options;
  options.record_trace = record_trace;
  options.cancel = cancel_;
  return model::Simulate(loop, spec.x0, spec.solver, options, workspace.solver.get());
}

Evaluation TuningProblem::Evaluate(const std::vector<double>& x, Workspace& workspace) const {
  return Evaluate(x, workspace, nullptr, nullptr);
}

Evaluation TuningProblem::Evaluate(const std::vector<double>& x, Workspace& workspace,
                                   double* residuals, bool* residuals_ok) const {
  if (residuals != nullptr && !objective_.IsLeastSquares()) {
    throw std::invalid_argument(
        "objective: Ceres needs a least-squares objective (terms among ise, itse, "
        "control_energy, observer_error_ise)");
  }
  if (residuals != nullptr && objective_.robust()) {
    throw std::invalid_argument(
        "objective.robust: the least-squares residuals (Ceres) of a robust objective are not "
        "available; tune it with an NLopt algorithm");
  }
  const model::GainSet gains = space_.ToGains(x);
  Evaluation e = BeginEvaluation(x, gains);
  model::SimulationResult run;
  if (objective_.robust()) {
    EvaluateRobust(gains, workspace, e);
  } else {
    run = Simulate(gains, workspace);
    ScoreNominal(run, e);
  }
  FinishEvaluation(e);
  if (residuals != nullptr) {
    const fde::FdeOptions& solver = spec_.solver;
    *residuals_ok = objective_.Residuals(run, solver.step_s, residuals);
    if (*residuals_ok) {
      int at = objective_.ResidualCount(solver.NumSteps(), solver.step_s, spec_.order());
      const double scale = std::sqrt(constraints_.penalty_weight);
      for (const auto& [name, m] : e.margins) residuals[at++] = scale * std::min(0.0, m);
    }
  }
  return e;
}

Evaluation TuningProblem::BeginEvaluation(const std::vector<double>& x,
                                          const model::GainSet& gains) const {
  Evaluation e;
  e.x = x;
  e.margins = ConditionMargins(gains);
  return e;
}

void TuningProblem::ScoreNominal(const model::SimulationResult& run, Evaluation& e) const {
  const ObjectiveValue v = objective_.Evaluate(run, spec_.solver.final_time_s);
  e.objective = v.cost;
  e.parts = v.parts;
  e.metrics = v.metrics;
  e.failed = v.failed;
  e.failure = v.failure;
  e.rhs_evals = run.solve.rhs_evaluations;
  for (const auto& l : v.limit_margins) e.margins.push_back(l);
}

void TuningProblem::FinishEvaluation(Evaluation& e) const {
  // A limit's tolerance, normalised as its margin is: tol / bound (conditions have none).
  e.margin_tolerances.clear();
  bool any_tolerance = false;
  for (const auto& [name, m] : e.margins) {
    double t = 0.0;
    for (const ObjectiveLimit& l : objective_.limits()) {
      if (l.name == name) t = l.tol / l.bound;
    }
    e.margin_tolerances.push_back(t);
    any_tolerance = any_tolerance || t > 0;
  }
  if (!any_tolerance) e.margin_tolerances.clear();
  e.feasible = !e.failed;
  double penalty = 0.0;
  for (size_t k = 0; k < e.margins.size(); ++k) {
    if (!e.Holds(k)) e.feasible = false;
    const double m = e.margins[k].second + e.Tolerance(k);
    penalty += std::min(0.0, m) * std::min(0.0, m);
  }
  e.cost = e.objective;
  if (constraints_.mode == ConstraintMode::kPenalty) {
    e.cost += constraints_.penalty_weight * penalty;
  } else {
    // The optimiser's constraint c = -(margin + tolerance) <= 0: the tolerance is its slack.
    for (size_t k = 0; k < e.margins.size(); ++k) {
      e.constraints.push_back(-(e.margins[k].second + e.Tolerance(k)));
    }
  }
}

std::vector<Evaluation> TuningProblem::EvaluateMany(const std::vector<std::vector<double>>& points,
                                                    Workspace& workspace) const {
  if (objective_.robust()) {
    std::vector<Evaluation> each;
    for (const auto& x : points) each.push_back(Evaluate(x, workspace));
    return each;
  }
  // Every point's loop prepared in its own lane workspace, then model::PlanBatches' rule.
  if (workspace.lanes.size() < points.size()) workspace.lanes.resize(points.size());
  std::vector<model::GainSet> gains;
  std::vector<const model::ClosedLoop*> loops;
  for (size_t k = 0; k < points.size(); ++k) {
    gains.push_back(space_.ToGains(points[k]));
    loops.push_back(&PrepareLoop(spec_, gains.back(), workspace.lanes[k]));
  }
  const model::BatchPlan plan = model::PlanBatches(
      loops, std::vector<fde::FdeOptions>(points.size(), spec_.solver), kPointBatchLanes, 2);
  std::vector<Evaluation> out(points.size());
  for (const size_t k : plan.singles) out[k] = Evaluate(points[k], workspace);
  if (!plan.passes.empty() && !workspace.lane_batch) {
    workspace.lane_batch = std::make_unique<model::BatchSimulator>();
  }
  model::SimulationOptions options;
  options.record_trace = false;
  options.cancel = cancel_;
  for (const std::vector<size_t>& pass : plan.passes) {
    std::vector<const model::ClosedLoop*> lanes;
    for (const size_t k : pass) lanes.push_back(loops[k]);
    const std::vector<model::SimulationResult> runs = workspace.lane_batch->Simulate(
        lanes, std::vector<Eigen::VectorXd>(pass.size(), spec_.x0), spec_.solver, options);
    for (size_t j = 0; j < pass.size(); ++j) {
      Evaluation& e = out[pass[j]];
      e = BeginEvaluation(points[pass[j]], gains[pass[j]]);
      ScoreNominal(runs[j], e);
      e.batched = true;
      FinishEvaluation(e);
    }
  }
  return out;
}

int TuningProblem::ResidualCount() const {
  const int margins = static_cast<int>(constraints_.conditions.size() + objective_.limits().size());
  return objective_.ResidualCount(spec_.solver.NumSteps(), spec_.solver.step_s, spec_.order()) +
         margins;
}

bool TuningProblem::Residuals(const std::vector<double>& x, Workspace& workspace,
                              double* residuals) const {
  bool ok = false;
  Evaluate(x, workspace, residuals, &ok);
  return ok;
}

double SmallestMargin(const Evaluation& e) {
  double m = std::numeric_limits<double>::infinity();
  for (const auto& [name, value] : e.margins) m = std::min(m, value);
  return m;
}

namespace {

// Whether a is better than b: feasible beats infeasible; among feasible, lower cost; among
// infeasible, larger smallest margin, then lower cost.
bool Better(const Evaluation& a, const Evaluation& b) {
  if (a.feasible != b.feasible) return a.feasible;
  if (a.feasible) return a.cost < b.cost;
  if (a.failed != b.failed) return !a.failed;
  const double ma = SmallestMargin(a), mb = SmallestMargin(b);
  if (ma != mb) return ma > mb;
  return a.cost < b.cost;
}

}  // namespace

int Tracker::Record(const Evaluation& e) {
  std::lock_guard<std::mutex> lock(mutex_);
  history_.push_back(e);
  if (e.failed) ++failures_;
  const int index = static_cast<int>(history_.size()) - 1;
  if (best_ < 0 || Better(e, history_[static_cast<size_t>(best_)])) best_ = index;
  return index + 1;
}

bool Tracker::Best(Evaluation& out) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (best_ < 0) return false;
  out = history_[static_cast<size_t>(best_)];
  return true;
}

bool Tracker::AnyFeasible() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return best_ >= 0 && history_[static_cast<size_t>(best_)].feasible;
}

int Tracker::count() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(history_.size());
}

int Tracker::failures() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return failures_;
}

std::vector<Evaluation> Tracker::History() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return history_;
}

}  // namespace fotune::tuning
