// Fixed-step solvers for Caputo fractional differential equations
//
//   D^a X(t) = F(t, X(t)),   X(0) = X0 in R^dim,   0 < a <= 1,   t in [0, T],
//
// or, with FdeOptions::component_alpha, one order a_i per component (multi_order.h),
// written as the Volterra equation X(t) = X0 + (1/Gamma(a)) int_0^t (t-s)^(a-1) F(s, X(s)) ds and
// discretised by product integration (weights in weights.h) on t_n = n h, n = 0..N, N = round(T/h).
//
// Methods, chosen by FdeOptions::method (their names, the table and the steps are in steppers.h):
//  - "pi1-explicit": product rectangle rule. Order 1. At a = 1: explicit Euler.
//  - "pece":         rectangle predictor, product-trapezoidal corrector applied corrector_passes
//                    times, then a final evaluation (P(EC)^m E; Diethelm-Ford-Freed ABM, Garrappa's
//                    PI12). Order min(2, 1 + m a). At a = 1, m = 1: Heun's method.
//  - "pi2-implicit": product trapezoidal rule, solved at each step by Newton's method with the
//                    given Jacobian or forward differences (simplified Newton: the factorised
//                    iteration matrix is reused until convergence slows). Order 2, A-stable for
//                    a = 1 (the trapezoidal rule); for stiff systems. A step whose simplified
//                    iteration fails is retried by damped Newton with a fresh Jacobian at every
//                    iterate, and when that stalls, by full Newton steps without line search
//                    (a watchdog) each followed by the damped iteration; a step that fails all
//                    of these ends the run with status kSolverFailed.
// Orders are those of smooth solutions; when X behaves like t^a at 0 the global max-norm error is
// O(h^a) near 0 while the error at a fixed t > 0 keeps the order above (Diethelm, Ford, Freed
// 2004; Garrappa 2018).
//
// The memory term uses the history algorithm FdeOptions::history (names in history.h):
// "soe" (default; sum of exponentials, O(N), far weights within 3e-12 relative), "fast" (nested
// FFT blocks, O(N log^2 N), exact up to FFT rounding) or "direct" (the O(N^2) reference sum).
//
// Usage:
//   FdeOptions options;  options.alpha = 0.9; options.final_time_s = 10; options.step_s = 1e-3;
//   FdeSolver solver(options, dim);           // throws std::invalid_argument on bad options
//   SolveSummary s = solver.Solve(system, x0, [](int n, double t, const Eigen::VectorXd& x) {...});
//   if (!s.ok()) std::cerr << s.BriefReport();
// A solver keeps its workspace (weights, FFT plans, history buffers) and can be reused for many
// runs of the same size: this is what tuning does. One solver per thread.
#pragma once

#include <Eigen/Dense>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sim/fde/history.h"
#include "sim/fde/steppers.h"
#include "util/validation.h"

namespace fotune::fde {

struct FdeOptions {
  double alpha = 1.0;  // fractional order a, in (0, 1]
  // Multi-order systems D^{a_i} X_i = F_i(t, X) (multi_order.h): one order per component, each
  // in (0, 1], as many as the solver's dim; empty: `alpha` for every component. When set,
  // `alpha` is not used by the solver (it must still be valid).
  std::vector<double> component_alpha;
  double final_time_s = 1.0;      // T > 0
  double step_s = 1e-3;           // h > 0; N = round(T / h) steps (T is then N h)
  Method method = Method::kPece;  // see above; names (MethodName) only at the IO boundary
  HistoryAlgorithm history = HistoryAlgorithm::kSumOfExponentials;  // "soe" (history.h)
  int corrector_passes = 1;                                         // pece only, >= 1
  double newton_tolerance = 1e-12;   // pi2-implicit: stop when |dX|_inf <= tol (1 + |X|_inf)
  int newton_max_iterations = 20;    // pi2-implicit, >= 1
  int newton_retry_iterations = 50;  // pi2-implicit, >= 0: a step whose iteration fails (does
                                     // not converge in newton_max_iterations, or turns
                                     // non-finite) is retried from the previous state by damped
                                     // Newton (a fresh Jacobian at every iterate, the step halved
                                     // until |G|_2 decreases) for up to this many iterations
                                     // before the run ends kSolverFailed; 0: no retry
  int newton_watchdog_steps = 8;     // pi2-implicit, >= 0: when both damped retries stall (the
                                     // line search finds no decrease: a kink such as |vt| or a
                                     // steep switch such as the nonlinear filter's between the
                                     // iterate and the root), up to this many full Newton steps
                                     // are taken without a line search, each followed by the
                                     // damped iteration again (a watchdog, Chamberlain et al.
                                     // 1982); 0: none. Steps that need no watchdog are unchanged
  bool reuse_jacobian = true;        // pi2-implicit: keep I - h^a a_0 J across iterations and
                                     // steps; made anew when an iteration contracts < 4x
  double divergence_bound = 1e8;     // a state with |X_i| > bound (or non-finite) ends the run

  // Every problem (util/validation.h: field, value and allowed range); empty when valid.
  util::Problems Validate() const;
  int NumSteps() const;
  // The order of each of dim components: component_alpha, or dim copies of alpha.
  std::vector<double> ComponentAlphas(int dim) const;
  // Field by field: a solver made with other options must not be reused for these.
  bool operator==(const FdeOptions&) const = default;
};

// The system D^a X = F(t, X). `rhs` must not allocate in its hot path; dx arrives sized dim.
// `jacobian` (optional, pi2-implicit only) writes dF/dX (dim x dim).
struct FdeSystem {
  int dim = 0;
  std::function<void(double t, const Eigen::VectorXd& x, Eigen::VectorXd& dx)> rhs;
  std::function<void(double t, const Eigen::VectorXd& x, Eigen::MatrixXd& jac)> jacobian;
};

// Called with the accepted state at every grid point n = 0..N (n = 0: X0).
using StepObserver = std::function<void(int n, double t, const Eigen::VectorXd& x)>;

enum class SolveStatus { kOk, kDiverged, kSolverFailed };
const char* SolveStatusName(SolveStatus status);

struct SolveSummary {
  SolveStatus status = SolveStatus::kOk;
  double last_time_s = 0.0;   // time of the last accepted grid point
  double failure_time_s = 0;  // time of the step that diverged or failed (else 0)
  int steps = 0;              // accepted steps
  long rhs_evaluations = 0;
  long jacobian_evaluations = 0;
  long newton_retries = 0;         // pi2-implicit steps solved only by the damped retry
  long newton_watchdog_steps = 0;  // of those, the steps solved only after a watchdog step
  double wall_time_s = 0.0;
  std::string message;  // why the run stopped, when it did not finish

  bool ok() const { return status == SolveStatus::kOk; }
  std::string BriefReport() const;  // one line
  std::string FullReport() const;
};

// The largest run a solver accepts: (N + 1) dim values (8 bytes each) in one history buffer.
// A larger run is refused before it starts (it would take gigabytes and hours).
inline constexpr double kMaxHistoryValues = 2e8;

class FdeSolver {
 public:
  // Throws std::invalid_argument when options.Validate() is not empty, dim < 1, a non-empty
  // options.component_alpha has other than dim entries, or the run is larger than
  // kMaxHistoryValues.
  FdeSolver(const FdeOptions& options, int dim);
  ~FdeSolver();

  // Integrates from X0 over [0, T]. Throws std::invalid_argument when x0 has the wrong size or a
  // non-finite entry, or system.dim differs. Divergence and Newton failure are returned as status.
  SolveSummary Solve(const FdeSystem& system, const Eigen::VectorXd& x0,
                     const StepObserver& observer = {});

  const FdeOptions& options() const { return options_; }
  int dim() const { return dim_; }
  Method method() const { return method_; }

 private:
  FdeOptions options_;
  Method method_;
  int dim_;
  int num_steps_;
  std::unique_ptr<History> history_;  // the kernels the method reads (MakeMethodParts)
  std::unique_ptr<Stepper> stepper_;
};

}  // namespace fotune::fde
