// The tuning problem: the one abstraction every optimiser backend adapts to (pagmo2's idea).
//
// A point x (optimiser coordinates of a Space) maps to a gain set; Evaluate() simulates the
// case's closed loop with it, scores the run with the Objective, and computes the margins of the
// chosen stability conditions (docs/model.md 7, normalised as in feasibility.h) and of the
// objective's hard limits. Constraints are either hard (returned to the backend as c_k(x) <= 0,
// c_k = -normalised margin) or penalties added to the cost:
//   cost = objective + penalty_weight * sum_k min(0, margin_k)^2.
// A run that diverges gets the objective's finite divergence penalty; nothing returned is NaN.
// A robust objective (robust.h) makes one evaluation simulate every scenario of its fixed set
// (drawn here, at construction) in parallel with oneTBB, one per-scenario workspace each, and
// aggregate serially in scenario order: the result is bitwise the same at any thread count
// (robust_problem.cc). Condition margins depend on the gains only and are computed once.
//
// Thread safety: Evaluate() is const and thread-safe when each thread passes its own Workspace
// (which holds the FDE solver, reused across evaluations). The Tracker records evaluations in
// the order the backend hands them over (backends call Record serially, in a deterministic
// order), keeps the history and the best point.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/model/batch_simulation.h"
#include "sim/model/closed_loop.h"
#include "tuning/objective.h"
#include "tuning/space.h"
#include "util/cancel.h"

namespace fotune::tuning {

enum class ConstraintMode { kHard, kPenalty };
// "hard" | "penalty".
ConstraintMode ConstraintModeFromName(const std::string& name);
const char* ConstraintModeName(ConstraintMode mode);

struct ConstraintOptions {
  std::vector<std::string> conditions;  // margin names (ParseConditionList); empty: none
  ConstraintMode mode = ConstraintMode::kHard;
  double penalty_weight = 1e3;  // penalty mode
};

// A new field must also go into EvaluationToJson / EvaluationFromJson (nsga2.h: how an MPI worker
// rank returns an evaluation) and into the round-trip test (tests/tuning/tuning_test.cc).
struct Evaluation {
  std::vector<double> x;
  double cost = 0.0;       // objective (+ penalties in penalty mode); always finite
  double objective = 0.0;  // the objective's cost alone
  std::vector<std::pair<std::string, double>> parts;  // objective metrics
  // Every metric of the table over the objective's window (ObjectiveValue::metrics), table
  // order; NaN when the run failed.
  std::vector<std::pair<std::string, double>> metrics;
  std::vector<std::pair<std::string, double>> margins;  // chosen conditions and limits, normalised
  // Per margin, how far below 0 it may be and still hold: a limit's tol / bound (conditions: 0);
  // empty when every one is 0. Holds(k) is the one rule.
  std::vector<double> margin_tolerances;
  std::vector<double> constraints;  // hard constraints c_k <= 0 (empty in penalty mode)
  bool feasible = true;             // every chosen margin holds and the run finished
  bool failed = false;              // the run diverged or failed
  std::string failure;
  long rhs_evals = 0;
  // Robust objectives (robust.h): the scenario count S (0: a nominal objective, and the two
  // fields below are unused), the fraction of scenarios that passed, and how many failed
  // (diverged or did not reach T). A robust evaluation is `failed` when every scenario failed.
  int scenarios = 0;
  double yield = 0.0;
  int failed_scenarios = 0;
  // Of the drawn scenarios (the nominal one aside), how many did not pass: the k of the scenario
  // bound (scenario_bound.h) in provenance.robust.scenario_bound.
  int violated_draws = 0;
  // Of the S scenarios, how many ran in batches (robust "simulation": "batch"; robust.h); the
  // others ran one at a time. 0 with "single".
  int batched_scenarios = 0;
  // A nominal objective's evaluation whose simulation ran as a lane of a batched pass
  // (TuningProblem::EvaluateMany); false when it ran alone (Evaluate, or a refused batch).
  bool batched = false;

  // Margin k's tolerance (0 when none).
  double Tolerance(size_t k) const {
    return k < margin_tolerances.size() ? margin_tolerances[k] : 0.0;
  }
  // Whether margin k holds: > 0, or >= -tolerance when the margin has a tolerance.
  bool Holds(size_t k) const {
    const double t = Tolerance(k);
    return t > 0 ? margins[k].second >= -t : margins[k].second > 0.0;
  }
};

// Points per batched pass of TuningProblem::EvaluateMany (docs/performance.md, "Batched
// simulation", measures 8, 16 and 32 lanes: 8 is at or near the best).
inline constexpr int kPointBatchLanes = 8;

class TuningProblem {
 public:
  // Per-thread state reused across evaluations: the FDE solver (weights, history buffers) and
  // the closed loop, built on first use and given each evaluation's gains (ClosedLoop::SetGains),
  // so an expression plant is parsed once per workspace, not once per evaluation.
  struct Workspace {
    std::unique_ptr<fde::FdeSolver> solver;
    std::unique_ptr<model::ClosedLoop> loop;
    const TuningProblem* loop_owner = nullptr;  // the problem `loop` was built for
    // Robust objectives: one workspace per scenario (index = scenario), made on first use.
    std::vector<Workspace> scenarios;
    const TuningProblem* scenarios_owner = nullptr;
    // Robust objectives with "simulation": "batch": one batch simulator per pass of scenarios.
    std::vector<std::unique_ptr<model::BatchSimulator>> batches;
    // EvaluateMany: one closed loop per lane of a pass (index = lane) and the pass's simulator.
    std::vector<Workspace> lanes;
    std::unique_ptr<model::BatchSimulator> lane_batch;
  };

  // Throws std::invalid_argument naming the field when the pieces do not fit: the space's order
  // differs from the case's, penalty_weight <= 0, or the objective's window is not inside the
  // case's [0, T] (Objective::CheckHorizon: "objective.window.end_s: ..."), or a robust
  // objective's uncertainty cannot apply to the case ("objective.robust.uncertainty.x: ...").
  TuningProblem(io::CaseSpec spec, Space space, Objective objective, ConstraintOptions constraints,
                model::FilterKind filter = model::FilterKind::kNonlinear);

  int dimension() const { return space_.dimension(); }
  std::vector<double> LowerBounds() const { return space_.LowerBounds(); }
  std::vector<double> UpperBounds() const { return space_.UpperBounds(); }
  // Names of the hard constraints, in the order of Evaluation::constraints.
  const std::vector<std::string>& hard_constraint_names() const { return hard_names_; }
  int num_hard_constraints() const { return static_cast<int>(hard_names_.size()); }

  Evaluation Evaluate(const std::vector<double>& x, Workspace& workspace) const;
  // The same, and from the same run the least-squares residuals (ResidualCount entries, a
  // least-squares objective only; see Residuals). *residuals_ok is false when the run did not
  // reach T, and the residuals are then not filled.
  Evaluation Evaluate(const std::vector<double>& x, Workspace& workspace, double* residuals,
                      bool* residuals_ok) const;
  // Evaluates every point of `points`, result k points[k]'s. A nominal objective: the points'
  // simulations (different gains, the same case) run as the lanes of model::BatchSimulator
  // passes as model::PlanBatches plans them (kPointBatchLanes points to a pass, a pass of two or
  // more, when model::BatchRefusal allows: the built-in plant, method pece, history soe), the
  // others one at a time;
  // each result is then what Evaluate gives except for the batch's rounding (its vector exp, sin
  // and cos: the bound measured is in docs/performance.md), with `batched` set. The objective,
  // margins, constraints and failure handling are Evaluate's own code. A robust objective:
  // Evaluate point by point (its scenarios batch by its own "simulation"). Runs on the calling
  // thread (a robust objective's scenarios use TBB inside, as in Evaluate); a lane's result does
  // not depend on the other points of its pass (batch_simulation.h).
  std::vector<Evaluation> EvaluateMany(const std::vector<std::vector<double>>& points,
                                       Workspace& workspace) const;
  // The simulation behind an evaluation (for exports, residuals and the step check): always of
  // the nominal case, also for a robust objective.
  model::SimulationResult Simulate(const model::GainSet& gains, Workspace& workspace,
                                   bool record_trace = false) const;

  // Least squares (Ceres): residuals whose squares sum to the objective, then one penalty
  // residual sqrt(penalty_weight) min(0, margin_k) per chosen constraint (hard constraints are
  // penalties there). Requires objective().IsLeastSquares() and a nominal objective.
  int ResidualCount() const;
  // Returns false when the run fails (the backend rejects the step).
  bool Residuals(const std::vector<double>& x, Workspace& workspace, double* residuals) const;

  const io::CaseSpec& spec() const { return spec_; }
  const Space& space() const { return space_; }
  const Objective& objective() const { return objective_; }
  const ConstraintOptions& constraints() const { return constraints_; }
  model::FilterKind filter() const { return filter_; }
  // A robust objective's scenarios (scenario 0 the nominal case when include_nominal); empty for
  // a nominal objective.
  const std::vector<io::CaseSpec>& scenarios() const { return scenarios_; }

  // Every simulation of this problem polls `flag` (model::SimulationOptions::cancel) and throws
  // util::Cancelled once it is set; an optimiser run then ends with that exception. Null (the
  // default): never cancelled. Not owned; must outlive the runs.
  void set_cancel(const util::CancelFlag* flag) { cancel_ = flag; }

 private:
  std::vector<std::pair<std::string, double>> ConditionMargins(const model::GainSet& g) const;
  // The three parts of Evaluate, shared with EvaluateMany: the point and its condition margins;
  // a nominal run's objective, metrics, failure and limit margins; feasibility, cost and
  // constraints from the margins.
  Evaluation BeginEvaluation(const std::vector<double>& x, const model::GainSet& gains) const;
  void ScoreNominal(const model::SimulationResult& run, Evaluation& e) const;
  void FinishEvaluation(Evaluation& e) const;
  model::SimulationResult SimulateCase(const io::CaseSpec& spec, const model::GainSet& gains,
                                       Workspace& workspace, bool record_trace) const;
  // workspace.loop for `spec` with `gains` (built on first use, else given the gains).
  const model::ClosedLoop& PrepareLoop(const io::CaseSpec& spec, const model::GainSet& gains,
                                       Workspace& workspace) const;
  // Fills e.objective, parts, metrics, failed, failure, rhs_evals, scenarios, yield,
  // failed_scenarios and appends the limit margins to e.margins (robust_problem.cc).
  void EvaluateRobust(const model::GainSet& gains, Workspace& workspace, Evaluation& e) const;

  io::CaseSpec spec_;
  Space space_;
  Objective objective_;
  ConstraintOptions constraints_;
  model::FilterKind filter_;
  std::vector<std::string> hard_names_;
  std::vector<io::CaseSpec> scenarios_;
  const util::CancelFlag* cancel_ = nullptr;
};

// Evaluations in the order recorded, the best point, and counts. Thread-safe.
class Tracker {
 public:
  // Records one evaluation; returns its 1-based index.
  int Record(const Evaluation& e);
  // The best feasible evaluation (lowest cost); while none is feasible, the least violating one
  // (largest smallest margin). False when nothing was recorded.
  bool Best(Evaluation& out) const;
  bool AnyFeasible() const;
  int count() const;
  int failures() const;
  std::vector<Evaluation> History() const;

 private:
  mutable std::mutex mutex_;
  std::vector<Evaluation> history_;
  int best_ = -1;
  int failures_ = 0;
};

// The smallest margin of an evaluation (+inf without margins).
double SmallestMargin(const Evaluation& e);

}  // namespace fotune::tuning
