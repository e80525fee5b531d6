#include "sim/model/closed_loop.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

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

namespace {

// MODEL.md (24): the S_1 gain of tau_1 beyond c_1, 1/(2 b11) + (b14 + b15 + b16 (1 + a1))/2.
double Tau1Gain(const GainSet& g) {
  return 1.0 / (2.0 * g.b1[0]) + (g.b4[0] + g.b15 + g.b16 * (1.0 + g.a[0])) / 2.0;
}

}  // namespace

// MODEL.md 2: x, xh, phi, xi, theta, Mh in this order, 3n + nR + 2(n-1) entries.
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
  SetDerivedGains();
  psi_.resize(n, layout_.rules);
  logw_.resize(static_cast<size_t>(layout_.rules));
  for (auto* v : {&f_, &fh_, &Dh_, &S_, &tau_}) v->resize(static_cast<size_t>(n));
  time_.d.resize(static_cast<size_t>(n));
  for (auto* v : {&vt_, &dtheta_}) v->resize(static_cast<size_t>(n - 1));
}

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

void ClosedLoop::SetDerivedGains() {
  const GainSet& g = gains_;
  tau1_gain_ = Tau1Gain(g);
  tau_s_gain_.resize(static_cast<size_t>(layout_.n));
  xi_gain_.resize(static_cast<size_t>(layout_.n));
  for (int i = 0; i < layout_.n; ++i) {
    tau_s_gain_[static_cast<size_t>(i)] = g.b4[i] / (2.0 * g.a[i] * g.a[i]);
    xi_gain_[static_cast<size_t>(i)] = g.eta[i] / g.a[i];
  }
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
  const Layout& L = layout_;
  const int n = L.n, R = L.rules;
  const GainSet& g = gains_;
  const double* x = X + L.x;
  const double* xh = X + L.xh;
  const double* phi = X + L.phi;
  const double* xi = X + L.xi;
  const double* theta = X + L.theta;
  const double* Mh = X + L.Mh;

  // MODEL.md (9): psi_i(xh_1..xh_i), normalised products of Gaussian memberships, in log form.
  const double inv_width = 1.0 / g.fuzzy.width;
  for (int l = 0; l < R; ++l) logw_[l] = 0.0;
  for (int i = 0; i < n; ++i) {
    double top = -INFINITY;
    for (int l = 0; l < R; ++l) {
      const double z = xh[i] - g.fuzzy.centres[static_cast<size_t>(l)];
      logw_[l] -= z * z * inv_width;
      top = std::max(top, logw_[l]);
    }
    double sum = 0.0;
    for (int l = 0; l < R; ++l) {
      const double w = std::exp(logw_[l] - top);
      psi_(i, l) = w;
      sum += w;
    }
    double dot = 0.0;
    for (int l = 0; l < R; ++l) {
      psi_(i, l) /= sum;
      dot += xi[i * R + l] * psi_(i, l);
    }
    fh_[i] = dot / g.a[i];
    // MODEL.md (28): the disturbance estimate Dh_i = phi_i + a_i xh_i.
    Dh_[i] = phi[i] + g.a[i] * xh[i];
  }

  // MODEL.md (22): the error surfaces, then (24) the virtual controls with the filter.
  const double y = x[0];
  const double ey = y - xh[0];
  const TimeTerms& time_terms = TimeTermsAt(t);
  const double y_d = time_terms.y_d;
  const double dy_d = time_terms.dy_d;
  S_[0] = y - y_d;
  for (int i = 1; i < n; ++i) S_[i] = xh[i] - theta[i - 1];
  // MODEL.md (20)/(25): the filter rate D^a theta_i = -vt_i/zeta_i [- S_i - Mh_i^2 vt_i /
  // sqrt(Mh_i^2 vt_i^2 + omega^2) when nonlinear, MODEL.md 3.5].
  auto filter = [&](int i) {
    const double v = vt_[i];
    double rate = -v / g.zeta[i];
    if (filter_ == FilterKind::kNonlinear) {
      const double m2 = Mh[i] * Mh[i];
      rate -= S_[i] + m2 * v / std::sqrt(m2 * v * v + g.omega * g.omega);
    }
    return rate;
  };
  // MODEL.md (24): tau_1 = -c_1 S_1 - fh_1 - Dh_1 + D^a y_d - tau1_gain_ S_1.
  tau_[0] = -g.c[0] * S_[0] - fh_[0] - Dh_[0] + dy_d - tau1_gain_ * S_[0];
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      // MODEL.md (24): tau_i = -c_i S_i - r_i ey - S_{i-1} - fh_i - Dh_i - b_i4/(2 a_i^2) S_i
      // + D^a theta_{i-1}.
      tau_[i] = -g.c[i] * S_[i] - g.r[i] * ey - S_[i - 1] - fh_[i] - Dh_[i] -
                tau_s_gain_[i] * S_[i] + dtheta_[i - 1];
    }
    if (i < n - 1) {
      vt_[i] = theta[i] - tau_[i];  // MODEL.md (22)
      dtheta_[i] = filter(i);
    }
  }
  const double u = tau_[n - 1];  // MODEL.md (24): u = tau_n

  if (dX != nullptr) {
    // MODEL.md (8) and 3.6: the right-hand sides.
    plant_.Nonlinearities(x, f_.data());
    const double* d = time_terms.d.data();
    for (int i = 0; i < n; ++i) {
      const double next_x = i + 1 < n ? x[i + 1] : u;
      const double next_xh = i + 1 < n ? xh[i + 1] : u;
      dX[L.x + i] = next_x + f_[i] + d[i];                                     // (8)
      dX[L.xh + i] = next_xh + fh_[i] + Dh_[i] + g.r[i] * ey;                  // (11)
      dX[L.phi + i] = -g.a[i] * (next_xh + fh_[i] + phi[i] + g.a[i] * xh[i]);  // (28)
      const double gain = xi_gain_[i] * S_[i];
      for (int l = 0; l < R; ++l) {
        dX[L.xi + i * R + l] = gain * psi_(i, l) - g.etab[i] * xi[i * R + l];  // (26)
      }
    }
    for (int i = 0; i < n - 1; ++i) {
      dX[L.theta + i] = dtheta_[i];                                        // (20)/(25)
      dX[L.Mh + i] = g.zeta1[i] * std::abs(vt_[i]) - g.zetab1[i] * Mh[i];  // (21)
    }
  }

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
  out->ey = last_.ey;
  out->S = S_;
  out->tau = tau_;
  out->vt = vt_;
  out->dtheta = dtheta_;
  out->Dh = Dh_;
  out->fh = fh_;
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
  // MODEL.md 2 and (20): theta_i(0) = tau_i(0): tau_i depends on theta_1..theta_{i-1} only (through
  // S_i and the filter rate of block i-1, which vanishes once theta_{i-1} = tau_{i-1}), so fix them
  // in order.
  Signals s;
  for (int i = 0; i < n - 1; ++i) {
    Evaluate(0.0, X, s);
    X[layout_.theta + i] = s.tau[static_cast<size_t>(i)];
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
  return {S_[0], last_.u, last_.y_d};
}

fde::FdeSystem ClosedLoop::AsSystem() const {
  fde::FdeSystem s;
  s.dim = layout_.dim;
  s.rhs = [this](double t, const Eigen::VectorXd& X, Eigen::VectorXd& dX) { Rhs(t, X, dX); };
  return s;
}

// MODEL.md 1, Figure 1: the free plant, u = d = 0, the chain terms x_{i+1} kept.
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

}  // namespace fotune::model
