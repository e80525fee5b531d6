// Ceres Solver backend: the tuning problem as bound-constrained nonlinear least squares.
//
// Formulation. Ceres minimises sum_i r_i(x)^2 (it reports half of that; every cost here is the
// plain sum) over the space's box, with TuningProblem::Residuals as r: the objective's residuals
// sqrt(dt_k) S_1(t_k), sqrt(w_u dt_k) u(t_k), ... over the window (trapezoidal weights, see
// Objective::Residuals), then one penalty residual sqrt(penalty_weight) min(0, margin_k) per chosen
// condition and objective limit. The objective must be least squares (Objective::IsLeastSquares).
//
// Constraints. Ceres has no general inequality constraints, so the chosen conditions and limits
// are penalty residuals in both constraint modes: in hard mode they still act as quadratic
// penalties inside Ceres (a minimiser of the penalised sum may violate them slightly). Feasibility
// is judged afterwards, honestly: every point is recorded as the Evaluation TuningProblem::Evaluate
// gives (hard mode: cost = objective, feasible = every margin > 0), the run's best point is chosen
// by the Tracker's rule (feasible first, then cost; else the largest smallest margin), and that
// point is evaluated once more with TuningProblem::Evaluate for the summary. The bounds of the
// space are Ceres parameter bounds (Problem::SetParameterLowerBound/UpperBound; they need the
// trust-region minimiser). A run that cannot be simulated (divergence) makes Residuals return
// false; the cost function then returns false, and Ceres rejects that trial step and shrinks the
// trust region. The start point and its Jacobian must be evaluable (Ceres ends with FAILURE
// otherwise, and glog prints "Terminating: Residual and Jacobian evaluation failed" to stderr
// whatever the logging options).
//
// Solver. Levenberg-Marquardt (trust region, the only minimiser with bounds), DENSE_QR: the
// Jacobian is dense (every gain moves every sample); for T = 20 s, h = 1e-3 and 15 coordinates it
// is 40000 x 15 (4.8 MB) and a QR costs about 2 m n^2 = 2e7 flops, nothing next to one simulation,
// and QR avoids squaring the condition number as the normal equations would. No manifold is
// needed (the coordinates are Euclidean) and nothing deprecated is used (no
// LocalParameterization), so the code builds with Ceres 2.1 and 2.2.
//
// Active bounds. Ceres handles bounds by projecting each Levenberg-Marquardt step onto the box;
// when the optimum lies on a bound this crawls (on a bounded Rosenbrock it stalls 1e-3 away after
// 100 iterations). So the run is a short sequence of Ceres solves with an active set: every
// coordinate is its own parameter block; when a free coordinate sits on a bound with the cost
// decreasing across it (checked by an IterationCallback after each accepted step, from the
// Jacobian already computed), the solve stops and restarts with that block constant (keeping
// the trust-region radius); when a solve converges, the full gradient at its point (the held
// columns cost one probe each) decides the next active set: a held coordinate is released when
// the cost no longer decreases across its bound. The run ends when a converged solve's active set
// is unchanged (a KKT point of the box), or on an iteration, simulation or phase limit
// (3 D + 3 solves). A restart costs no simulation: the residuals and the Jacobian columns at the
// restart point are cached. Ceres' projected line search (run with bounds) is limited to the step
// itself, function values only, which costs nothing either: the step is evaluated once, cached.
//
// Derivatives: central differences, not automatic differentiation. The simulator is double-only
// (a Jet type would have to flow through the FDE solver, its FFTW-based history convolution and
// the weights, which use tgamma, unsupported by Jet) and a run has thousands of steps, so
// forward-mode Jets of 15 partials would cost as much as 15 extra runs anyway, without the
// parallelism. Column j uses the stencil x +- h_j e_j, h_j = relative_step max(|x_j|, 1) in
// optimiser coordinates (log scales: a relative step in the natural value), clipped to the box:
// the stencil is min(x_j + h_j, upper_j) and max(x_j - h_j, lower_j), so no probe leaves the space
// (at a bound the difference is one-sided, first order); the divisor is the difference of the two
// points actually used. If one probe fails (returns false), that column falls back to the
// one-sided difference with the centre; if both fail, the evaluation fails. The residuals at a
// point evaluated without Jacobian (a trial step) are cached, so the Jacobian at an accepted step
// costs 2 D simulations, not 2 D + 1.
//
// Threads and determinism. The 2 D probes of a Jacobian are independent simulations and run in
// parallel with oneTBB in a task_arena of CeresOptions::threads threads (isolated, so nesting in
// an outer TBB loop is safe); Ceres itself runs with num_threads = 1. Every probe writes its
// residuals into its own preallocated buffer (by index), the columns are formed from those
// buffers, and evaluations are handed to the observer / Tracker serially afterwards in a fixed
// order (the centre, then column 0 plus, column 0 minus, column 1 plus, ...), so the Jacobian,
// the path and the history are bit for bit the same at any thread count — provided the residual
// function gives the same bits for the same x whichever workspace it uses (TuningProblem's
// Workspace only caches the FDE solver).
//
// Budget. Ceres cannot count simulations; an IterationCallback ends the run (termination "BUDGET")
// when another iteration (one trial point and a Jacobian: up to 2 D + 1 simulations) could exceed
// max_evaluations, or when the active-set check (up to 2 D) could. The first Jacobian is always
// computed, so a budget below 2 D + 1 is refused (CeresBudgetProblem): a run never simulates
// more than max_evaluations times.
//
// Exceptions. Nothing may cross Ceres: an exception from the residual function (or the observer)
// is caught where it happens (also inside parallel probes), the evaluation returns false, the
// callback aborts the solve at the end of that iteration, and the first exception (in the order
// above) is rethrown, unchanged, after ceres::Solve returns.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "tuning/problem.h"
#include "util/validation.h"

namespace fotune::tuning {

struct CeresOptions {
  int max_iterations = 20;            // LM iterations (successful or not, all solves), >= 1
  int max_evaluations = 400;          // simulations, >= 1 (see "Budget" above)
  double relative_step = 1e-4;        // h_j = relative_step max(|x_j|, 1), in [1e-10, 0.1]
  int threads = 0;                    // threads for the Jacobian probes, >= 0; 0: every core
  double function_tolerance = 1e-8;   // Ceres: |delta cost| / cost
  double gradient_tolerance = 1e-10;  // Ceres: max norm of the projected gradient
  double parameter_tolerance = 1e-8;  // Ceres: |delta x| / (|x| + tolerance)

  // Every problem (util/validation.h: field, value and allowed range); empty when valid.
  util::Problems Validate() const;
};

// Empty when the budget can pay for the first Jacobian (2 D + 1 simulations, always computed),
// else the problem naming max_evaluations: a run never uses more than max_evaluations.
util::Problems CeresBudgetProblem(const CeresOptions& options, int dimension);

// The number of threads (and of workspaces) a run uses for a problem of `dimension` coordinates:
// CeresOptions::threads, or every core for 0 (tbb::info::default_concurrency), at most 2 D.
int CeresThreadCount(const CeresOptions& options, int dimension);

// Where a residual evaluation runs. `index` is its place in one Ceres evaluation: 0 the centre,
// 2 j + 1 and 2 j + 2 the plus and minus probes of column j. `workspace` is in
// [0, CeresThreadCount) and is never used by two calls at the same time.
struct EvaluationContext {
  int index = 0;
  int workspace = 0;
};

// Fills `residuals` (num_residuals entries) at x; returns false when x cannot be evaluated. Calls
// with different workspaces may run concurrently. May throw (see "Exceptions").
using ResidualFunction = std::function<bool(const std::vector<double>& x,
                                            const EvaluationContext& at, double* residuals)>;
// Called once per residual evaluation, serially on the thread that called the solver, in the
// deterministic order above; cost = sum of squared residuals (NaN when !ok).
using EvaluationObserver = std::function<void(const std::vector<double>& x,
                                              const EvaluationContext& at, bool ok, double cost)>;

// A generic bound-constrained least-squares problem: minimise sum_i r_i(x)^2 over the box.
struct BoxLeastSquares {
  int dimension = 0;            // >= 1
  int num_residuals = 0;        // >= 1
  std::vector<double> lower;    // dimension entries, may be -inf
  std::vector<double> upper;    // dimension entries, may be +inf; lower < upper
  ResidualFunction residuals;   // required
  EvaluationObserver observer;  // optional
};

struct CeresSummary {
  // Ceres's termination type (CONVERGENCE, NO_CONVERGENCE, FAILURE, USER_SUCCESS, USER_FAILURE),
  // or BUDGET when the simulation budget ended the run.
  std::string termination_type;
  std::string termination;  // "CONVERGENCE: Function tolerance reached. ..."
  int iterations = 0;       // successful + unsuccessful steps, all solves
  int phases = 1;           // Ceres solves (active-set changes + 1)
  int successful_iterations = 0;
  int unsuccessful_iterations = 0;
  int simulations = 0;           // residual evaluations
  int failed_simulations = 0;    // of those, returned false (or non-finite residuals)
  int jacobian_evaluations = 0;  // Jacobians that needed at least one probe
  int threads = 1;
  double wall_time_s = 0.0;
  double initial_cost = 0.0;      // sum r^2 at the (clamped) start; NaN if it failed
  double final_cost = 0.0;        // sum r^2 at x; NaN if never evaluated successfully
  std::vector<double> x0;         // the start, clamped into the box
  std::vector<double> x;          // Ceres's final point
  std::vector<int> active_lower;  // coordinates held on their lower bound at the end
  std::vector<int> active_upper;  // ... on their upper bound
  // The best point: SolveBoxLeastSquares: the lowest sum r^2 among all evaluations, probes
  // included (x, cost = objective = that sum; no parts or margins). RunCeres: the run's best by
  // the Tracker's rule, as TuningProblem::Evaluate gives it.
  Evaluation best;
  bool feasible = false;                              // best.feasible, and something was evaluated
  std::vector<std::pair<std::string, double>> point;  // best point: label -> natural value

  // One line: termination, iterations, simulations, time, best cost, feasibility.
  std::string BriefReport() const;
  // Termination and why, iterations and phases, simulations (failed), Jacobians, threads, time,
  // costs at the start, at Ceres's final point and at the best point, the active bounds, the best
  // point's objective parts, its margins (pass/FAIL) and its coordinates. Ends with a newline.
  std::string FullReport() const;
};

// The residuals at x and the difference Jacobian (row-major, num_residuals x dimension) exactly as
// the Ceres cost function computes them (same stencil, threads and observer calls). Returns false
// when x or its stencil cannot be evaluated; rethrows an exception of the residual function.
// Throws std::invalid_argument for invalid options or problem, or x outside the box.
bool DifferenceJacobian(const BoxLeastSquares& problem, const std::vector<double>& x,
                        const CeresOptions& options, std::vector<double>& residuals,
                        std::vector<double>& jacobian);

// Runs Levenberg-Marquardt on `problem` from x0 (clamped into the box). Throws
// std::invalid_argument for invalid options or problem (sizes, bounds, a non-finite x0); rethrows
// the first exception of the residual function or the observer after Solve. `point` labels the
// coordinates "x[0]", "x[1]", ... and `best.feasible` is true once anything was evaluated.
CeresSummary SolveBoxLeastSquares(const BoxLeastSquares& problem, std::vector<double> x0,
                                  const CeresOptions& options);

// The Evaluation of TuningProblem::Evaluate and the residuals of TuningProblem::Residuals at x from
// one simulation (Evaluate and Residuals would simulate twice): TuningProblem::Evaluate with a
// residual buffer. `residuals_ok` receives what Residuals would return; `residuals` needs
// problem.ResidualCount() entries. Requires a least-squares objective.
Evaluation EvaluateWithResiduals(const TuningProblem& problem, const std::vector<double>& x,
                                 TuningProblem::Workspace& workspace, double* residuals,
                                 bool& residuals_ok);

// Runs the Ceres backend on a tuning problem from x0 (optimiser coordinates, clamped into the
// space). Every simulation is recorded in `tracker` (serially, in the deterministic order above);
// the summary's best is this run's best (not earlier entries of the tracker), re-evaluated with
// problem.Evaluate. Throws std::invalid_argument for invalid options or a non-least-squares
// objective; rethrows exceptions of the problem.
CeresSummary RunCeres(const TuningProblem& problem, std::vector<double> x0,
                      const CeresOptions& options, Tracker& tracker);

}  // namespace fotune::tuning
