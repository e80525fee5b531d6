#include "sim/model/closed_loop.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "sim/model/loop_kernel.h"

namespace fotune::model {

FilterKind FilterKindFromName(const std::string& name) {
  if (name == "nonlinear") return FilterKind::kNonlinear;
  if (name == "linear") return FilterKind::kLinear;
  throw std::invalid_argument(
      fmt::format("filter: unknown kind '{}' (valid: nonlinear, linear)", name));
}

const char* FilterKindName(FilterKind kind) {
  return kind == FilterKind::kNonlinear ? "nonlinear" : "linear";
}

namespace internal {

// docs/model.md (24): tau_1's S_1 gain beyond c_1 is 1/(2 b11) + (b14 + b15 + b16 (1 + a1))/2.
void FillCoefficients(const GainSet& g, const Actuator& actuator, LoopCoefficients<double>& out) {
  const int n = g.order();
  out.centres.assign(g.fuzzy.centres.begin(), g.fuzzy.centres.end());
  out.inv_width = 1.0 / g.fuzzy.width;
  out.a.assign(g.a.begin(), g.a.end());
  out.c.assign(g.c.begin(), g.c.end());
  out.r.assign(g.r.begin(), g.r.end());
  out.zeta.assign(g.zeta.begin(), g.zeta.end());
  out.zeta1.assign(g.zeta1.begin(), g.zeta1.end());
  out.zetab1.assign(g.zetab1.begin(), g.zetab1.end());
  out.etab.assign(g.etab.begin(), g.etab.end());
  out.omega = g.omega;
  out.tau1_gain = 1.0 / (2.0 * g.b1[0]) + (g.b4[0] + g.b15 + g.b16 * (1.0 + g.a[0])) / 2.0;
  out.u_lo = actuator.lo;
  out.u_hi = actuator.hi;
  out.observer_applied = actuator.observer_input == ObserverInput::kApplied;
  out.tau_s_gain.resize(static_cast<size_t>(n));
  out.xi_gain.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    out.tau_s_gain[static_cast<size_t>(i)] = g.b4[i] / (2.0 * g.a[i] * g.a[i]);
    out.xi_gain[static_cast<size_t>(i)] = g.eta[i] / g.a[i];
  }
}

}  // namespace internal

// docs/model.md 2: x, xh, phi, xi, theta, Mh in this order, 3n + nR + 2(n-1) entries.
Layout::Layout(int order, int rule_count) : n(order), rules(rule_count) {
  x = 0;
  xh = n;
  phi = 2 * n;
  xi = 3 * n;
  theta = xi + n * rules;
  Mh = theta + (n - 1);
  dim = Mh + (n - 1);
}

ClosedLoop::ClosedLoop(Plant plant, GainSet gains, Reference reference, double alpha,
                       FilterKind filter)
    : plant_(std::move(plant)),
      gains_(std::move(gains)),
      reference_(reference),
      alpha_(alpha),
      filter_(filter),
      layout_(plant_.order(), static_cast<int>(gains_.fuzzy.centres.size())) {
  const int n = layout_.n;
  if (const util::Problems problems = Validate(gains_, n); !problems.empty()) {
    throw std::invalid_argument(problems.Lines());
  }
  if (!(alpha > 0.0 && alpha <= 1.0)) {
    throw std::invalid_argument(
        fmt::format("alpha: {} is outside the allowed range (0, 1]", alpha));
  }
  coefficients_ = std::make_unique<internal::LoopCoefficients<double>>();
  scratch_ = std::make_unique<internal::LoopScratch<double>>();
  SetDerivedGains();
  scratch_->Resize(n, layout_.rules);
  time_.d.resize(static_cast<size_t>(n));
}

ClosedLoop::~ClosedLoop() = default;

ClosedLoop::ClosedLoop(const ClosedLoop& other)
    : ClosedLoop(other.plant_, other.gains_, other.reference_, other.alpha_, other.filter_) {}

void ClosedLoop::SetGains(GainSet gains) {
  if (const util::Problems problems = Validate(gains, layout_.n); !problems.empty()) {
    throw std::invalid_argument(problems.Lines());
  }
  if (static_cast<int>(gains.fuzzy.centres.size()) != layout_.rules) {
    throw std::invalid_argument(fmt::format("fuzzy.centres: {} rules, the loop was built for {}",
                                            gains.fuzzy.centres.size(), layout_.rules));
  }
  gains_ = std::move(gains);
  SetDerivedGains();
  last_.valid = false;  // the cached signals were computed with the old gains
}

void ClosedLoop::UseGrid(double h, int N) const {
  reference_.UseGrid(alpha_, h, N);
  time_.valid = false;
  last_.valid = false;
}

std::vector<double> ClosedLoop::StateOrders() const {
  const std::vector<double>& plant_orders = plant_.orders();
  if (plant_orders.empty()) return {};
  std::vector<double> orders(static_cast<size_t>(layout_.dim), alpha_);
  std::copy(plant_orders.begin(), plant_orders.end(), orders.begin() + layout_.x);
  return orders;
}

void ClosedLoop::SetDerivedGains() {
  internal::FillCoefficients(gains_, plant_.actuator(), *coefficients_);
}

const ClosedLoop::TimeTerms& ClosedLoop::TimeTermsAt(double t) const {
  if (!time_.valid || time_.t != t) {
    time_.y_d = reference_.Value(t);
    time_.dy_d = reference_.FractionalDerivative(t, alpha_);
    plant_.Disturbances(t, time_.d.data());
    time_.t = t;
    time_.valid = true;
  }
  return time_;
}

void ClosedLoop::Compute(double t, const double* X, double* dX, Signals* out) const {
  const TimeTerms& time_terms = TimeTermsAt(t);
  const double y_d = time_terms.y_d;
  const double dy_d = time_terms.dy_d;
  const internal::LoopPoint<double> point = internal::ComputeLoop(
      layout_, filter_, *coefficients_, X, y_d, dy_d, time_terms.d.data(),
      [this](const double* x, double* f) { plant_.Nonlinearities(x, f); },
      [](double v) { return internal::LaneExp(v); }, dX, *scratch_);
  const double u = point.u;
  const double ey = point.ey;
  last_.u_applied = point.u_applied;
  const Layout& L = layout_;

  // Remember the point and its scalars: the scratch vectors now hold its signals.
  last_.valid = true;
  last_.t = t;
  last_.X.assign(X, X + L.dim);
  last_.y_d = y_d;
  last_.dy_d = dy_d;
  last_.u = u;
  last_.ey = ey;
  if (out != nullptr) FillSignals(t, X, out);
}

void ClosedLoop::FillSignals(double t, const double* X, Signals* out) const {
  const int n = layout_.n, R = layout_.rules;
  const double* xi = X + layout_.xi;
  out->t = t;
  out->y_d = last_.y_d;
  out->dy_d = last_.dy_d;
  out->u = last_.u;
  out->u_applied = last_.u_applied;
  out->ey = last_.ey;
  out->S.assign(scratch_->S.begin(), scratch_->S.end());
  out->tau.assign(scratch_->tau.begin(), scratch_->tau.end());
  out->vt.assign(scratch_->vt.begin(), scratch_->vt.end());
  out->dtheta.assign(scratch_->dtheta.begin(), scratch_->dtheta.end());
  out->Dh.assign(scratch_->Dh.begin(), scratch_->Dh.end());
  out->fh.assign(scratch_->fh.begin(), scratch_->fh.end());
  out->d = TimeTermsAt(t).d;
  out->xi_norm.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    double s = 0.0;
    for (int l = 0; l < R; ++l) s += xi[i * R + l] * xi[i * R + l];
    out->xi_norm[static_cast<size_t>(i)] = std::sqrt(s);
  }
}

Eigen::VectorXd ClosedLoop::InitialState(const Eigen::VectorXd& x0) const {
  const int n = layout_.n;
  if (x0.size() != n) {
    throw std::invalid_argument(fmt::format("x0: has {} entries, must have {}", x0.size(), n));
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(x0[i])) {
      throw std::invalid_argument(fmt::format("x0[{}]: must be finite, got {}", i, x0[i]));
    }
  }
  Eigen::VectorXd X = Eigen::VectorXd::Zero(layout_.dim);
  X.segment(layout_.x, n) = x0;
  // docs/model.md 2 and (20): theta_i(0) = tau_i(0): tau_i depends on theta_1..theta_{i-1} only
  // (through S_i and the filter rate of block i-1, which vanishes once theta_{i-1} = tau_{i-1}), so
  // fix them in order.
  Signals s;
  for (int i = 0; i < n - 1; ++i) {
    Evaluate(0.0, X, s);
    X[layout_.theta + i] = s.tau[static_cast<size_t>(i)];  // (20)
  }
  return X;
}

void ClosedLoop::Rhs(double t, const Eigen::VectorXd& X, Eigen::VectorXd& dX) const {
  Compute(t, X.data(), dX.data(), nullptr);
}

bool ClosedLoop::IsLastPoint(double t, const Eigen::VectorXd& X) const {
  return last_.valid && last_.t == t && static_cast<Eigen::Index>(last_.X.size()) == X.size() &&
         std::memcmp(last_.X.data(), X.data(), sizeof(double) * last_.X.size()) == 0;
}

void ClosedLoop::Evaluate(double t, const Eigen::VectorXd& X, Signals& signals) const {
  // The solvers' last rhs call of a step is at the accepted state, which the observer then asks
  // about: reuse that evaluation when (t, X) is bit for bit the same point.
  if (IsLastPoint(t, X)) {
    FillSignals(t, X.data(), &signals);
    return;
  }
  Compute(t, X.data(), nullptr, &signals);
}

ClosedLoop::StepSignals ClosedLoop::EvaluateStep(double t, const Eigen::VectorXd& X) const {
  if (!IsLastPoint(t, X)) Compute(t, X.data(), nullptr, nullptr);
  return {scratch_->S[0], last_.u, last_.y_d, last_.u_applied};
}

fde::FdeSystem ClosedLoop::AsSystem() const {
  fde::FdeSystem s;
  s.dim = layout_.dim;
  s.rhs = [this](double t, const Eigen::VectorXd& X, Eigen::VectorXd& dX) { Rhs(t, X, dX); };
  return s;
}

// docs/model.md 1, Figure 1: the free plant, u = d = 0, the chain terms x_{i+1} kept.
fde::FdeSystem FreePlantSystem(const Plant& plant) {
  fde::FdeSystem s;
  s.dim = plant.order();
  auto f = std::make_shared<std::vector<double>>(static_cast<size_t>(plant.order()));
  auto p = std::make_shared<Plant>(plant);
  s.rhs = [f, p](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
    const int n = p->order();
    p->Nonlinearities(x.data(), f->data());
    for (int i = 0; i < n; ++i) dx[i] = (i + 1 < n ? x[i + 1] : 0.0) + (*f)[static_cast<size_t>(i)];
  };
  return s;
}

namespace {

fde::FdeOptions WithOrders(const fde::FdeOptions& options, std::vector<double> orders) {
  if (!options.component_alpha.empty() && options.component_alpha != orders) {
    throw std::invalid_argument(
        "solver component_alpha differs from the orders of the model's states");
  }
  fde::FdeOptions out = options;
  out.component_alpha = std::move(orders);
  return out;
}

}  // namespace

fde::FdeOptions LoopSolverOptions(const ClosedLoop& loop, const fde::FdeOptions& options) {
  if (options.alpha != loop.alpha()) {
    throw std::invalid_argument(fmt::format("solver alpha {} differs from the model's alpha {}",
                                            options.alpha, loop.alpha()));
  }
  return WithOrders(options, loop.StateOrders());
}

fde::FdeOptions FreePlantSolverOptions(const Plant& plant, const fde::FdeOptions& options) {
  return WithOrders(options, plant.orders());
}

}  // namespace fotune::model
