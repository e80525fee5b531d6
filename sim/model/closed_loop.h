// The closed loop of docs/model.md sections 1-5: plant, fuzzy state observer, disturbance observer,
// virtual controls, nonlinear (or linear) filter and adaptive laws, as one Caputo system
// D^a X = F(t, X) of dimension 3n + nR + 2(n-1) (28 for the paper's case).
//
// State layout (block offsets in Layout):
//   x     [n]     plant state (8)
//   xh    [n]     fuzzy state observer (11)
//   phi   [n]     disturbance-observer auxiliaries (28)
//   xi    [n R]   fuzzy weights, block i holds xi_i in R^R (26)
//   theta [n-1]   filter outputs (20)/(25)
//   Mh    [n-1]   bound estimates (21)
// Every signal is evaluated in docs/model.md 3's order: fuzzy basis psi_i, Dh_i = phi_i + a_i xh_i,
// S_1 = y - y_d, S_i = xh_i - theta_{i-1}, tau_1..tau_n with vt_i = theta_i - tau_i and
// D^a theta_i (the filter) known before tau_{i+1} is formed, u = tau_n.
//
// The fuzzy basis uses the log-sum-exp form of psi_i (the same value as docs/model.md's product
// ratio, without underflow for large |xh|). It is computed once per evaluation and shared by
// the observer, the weights and the controls.
//
// A ClosedLoop holds parameters only; the state is the vector X. Evaluation reuses internal
// scratch (no allocation per call), so one instance is used by one thread at a time: copy it for
// another thread.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <vector>

#include "sim/fde/solver.h"
#include "sim/model/gains.h"
#include "sim/model/plant.h"
#include "sim/model/reference.h"

namespace fotune::model {

namespace internal {
template <class V>
struct LoopCoefficients;
template <class V>
struct LoopScratch;
}  // namespace internal

enum class FilterKind {
  kNonlinear,  // D^a theta = -vt/zeta - S - Mh^2 vt / sqrt(Mh^2 vt^2 + omega^2)
  kLinear,     // D^a theta = -vt/zeta
};
// "nonlinear" | "linear"; throws std::invalid_argument listing the valid names.
FilterKind FilterKindFromName(const std::string& name);
const char* FilterKindName(FilterKind kind);

struct Layout {
  int n = 0, rules = 0;
  int x = 0, xh = 0, phi = 0, xi = 0, theta = 0, Mh = 0, dim = 0;
  explicit Layout(int order = 0, int rule_count = 0);
};

// Every named signal at one instant (the trace's columns).
struct Signals {
  double t = 0.0, y_d = 0.0, dy_d = 0.0, u = 0.0, ey = 0.0;
  double u_applied = 0.0;  // the plant's input clamp(u) (actuator.h); u without an actuator
  std::vector<double> S, tau, vt, dtheta, Dh, fh, d, xi_norm;
};

class ClosedLoop {
 public:
  // Throws std::invalid_argument when the gains do not fit the plant's order or alpha is not in
  // (0, 1].
  ClosedLoop(Plant plant, GainSet gains, Reference reference, double alpha, FilterKind filter);
  ClosedLoop(const ClosedLoop& other);
  ClosedLoop& operator=(const ClosedLoop&) = delete;
  ~ClosedLoop();

  // Replaces the gains (validated as by the constructor; same number of fuzzy rules), keeping
  // the plant as it is: an expression plant is not parsed again. This is how tuning reuses one
  // loop per thread for every evaluation. Throws std::invalid_argument like the constructor.
  void SetGains(GainSet gains);

  const Layout& layout() const { return layout_; }
  int dim() const { return layout_.dim; }
  int order() const { return layout_.n; }
  // The design order: the controller's states' order, of D^a y_d and of the filter.
  double alpha() const { return alpha_; }
  // The order of every state (dim entries) of a multi-order plant: plant().orders() for the
  // plant's states x, alpha() for every controller state; empty when the plant has no orders of
  // its own (every state at alpha()).
  std::vector<double> StateOrders() const;
  const GainSet& gains() const { return gains_; }
  const Plant& plant() const { return plant_; }
  const Reference& reference() const { return reference_; }
  FilterKind filter() const { return filter_; }

  // X(0): x0 for the plant, zeros elsewhere, theta_i(0) = tau_i(0) in order i = 1..n-1 (20).
  Eigen::VectorXd InitialState(const Eigen::VectorXd& x0) const;

  void Rhs(double t, const Eigen::VectorXd& X, Eigen::VectorXd& dX) const;
  // The signals at (t, X); `signals` vectors are resized on first use only.
  void Evaluate(double t, const Eigen::VectorXd& X, Signals& signals) const;

  // S_1, u, y_d and the applied u at (t, X): the values Evaluate gives, without filling every
  // signal (what a run's per-step series needs). Reuses the last rhs evaluation like Evaluate.
  struct StepSignals {
    double s1 = 0.0, u = 0.0, y_d = 0.0, u_applied = 0.0;
  };
  StepSignals EvaluateStep(double t, const Eigen::VectorXd& X) const;

  // The closed loop as an FDE system (holds a pointer to this object).
  fde::FdeSystem AsSystem() const;
  // Prepares the time terms for the grid t_n = n h, n = 0..N (an expression reference's table of
  // D^a y_d, Reference::UseGrid): model::Simulate calls it before every run.
  void UseGrid(double h, int N) const;

 private:
  void Compute(double t, const double* X, double* dX, Signals* out) const;
  // `out` from the scratch of the last Compute, which must have been at (t, X).
  void FillSignals(double t, const double* X, Signals* out) const;
  // Whether the last Compute was at (t, X), bit for bit.
  bool IsLastPoint(double t, const Eigen::VectorXd& X) const;

  Plant plant_;
  GainSet gains_;
  Reference reference_;
  double alpha_;
  FilterKind filter_;
  Layout layout_;
  // The gains as the right-hand side reads them (loop_kernel.h), with the quotients it multiplies
  // by (1/(2 b11) + (b14 + b15 + b16 (1 + a1))/2; per block b_i4 / (2 a_i^2) and eta_i / a_i)
  // computed once per gain set, and the scratch of one evaluation.
  std::unique_ptr<internal::LoopCoefficients<double>> coefficients_;
  std::unique_ptr<internal::LoopScratch<double>> scratch_;
  void SetDerivedGains();
  // The time terms at the last t asked for: y_d, D^a y_d and d(t). The solvers evaluate every
  // step's time at least twice (pece: the predicted and the corrected state, then the observer),
  // so they are computed once per step.
  struct TimeTerms {
    bool valid = false;
    double t = 0.0, y_d = 0.0, dy_d = 0.0;
    std::vector<double> d;
  };
  const TimeTerms& TimeTermsAt(double t) const;
  mutable TimeTerms time_;
  // The point of the last Compute and its scalar signals (Evaluate reuses them).
  struct LastPoint {
    bool valid = false;
    double t = 0.0, y_d = 0.0, dy_d = 0.0, u = 0.0, ey = 0.0, u_applied = 0.0;
    std::vector<double> X;
  };
  mutable LastPoint last_;
};

// The plant alone with u = d = 0 (the paper's Figure 1): D^a x_i = x_{i+1} + f_i, D^a x_n = f_n.
fde::FdeSystem FreePlantSystem(const Plant& plant);
// `options` with the orders of `loop`'s states (component_alpha = loop.StateOrders()). Throws
// std::invalid_argument when options.alpha is not loop.alpha(), or when options.component_alpha
// is set and differs from the loop's.
fde::FdeOptions LoopSolverOptions(const ClosedLoop& loop, const fde::FdeOptions& options);
// `options` for the free plant: component_alpha = plant.orders(), as for LoopSolverOptions.
fde::FdeOptions FreePlantSolverOptions(const Plant& plant, const fde::FdeOptions& options);

}  // namespace fotune::model
