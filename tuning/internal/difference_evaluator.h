// Internal to the Ceres backend (ceres_backend.cc): the evaluator behind its cost function.
// Not a public header: nothing outside tuning/ceres_backend.cc includes it.
#pragma once

#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "tuning/ceres_backend.h"

namespace fotune::tuning::internal {

// The residuals and difference Jacobian of a BoxLeastSquares: the stencil, the parallel probes,
// caches of the last centres and of the Jacobian columns at one point, the counters, the best
// point and the first exception. Evaluate never throws.
class DifferenceEvaluator {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

 public:
  DifferenceEvaluator(const BoxLeastSquares& problem, const CeresOptions& options)
      : p_(problem),
        d_(problem.dimension),
        m_(problem.num_residuals),
        step_(options.relative_step),
        threads_(CeresThreadCount(options, problem.dimension)),
        centres_(kCentreCache),
        probes_(static_cast<size_t>(2 * d_)),
        jac_r_(static_cast<size_t>(m_)),
        jac_valid_(static_cast<size_t>(d_), false),
        columns_(static_cast<size_t>(d_), std::vector<double>(static_cast<size_t>(m_))) {
    for (Centre& c : centres_) c.r.resize(static_cast<size_t>(m_));
    for (Probe& probe : probes_) probe.r.resize(static_cast<size_t>(m_));
    if (threads_ > 1) arena_ = std::make_unique<oneapi::tbb::task_arena>(threads_);
  }

  // Residuals (m) at x (d values) and the Jacobian columns j (m each) for which columns[j] is
  // not null (`columns` itself may be null).
  bool Evaluate(const double* x, double* residuals, double* const* columns) {
    if (error_) return false;
    try {
      const Centre* c = AtCentre(x);
      if (!c->ok) return false;
      std::copy(c->r.begin(), c->r.end(), residuals);
      if (columns == nullptr) return true;
      std::vector<bool> wanted(static_cast<size_t>(d_));
      for (int j = 0; j < d_; ++j) wanted[static_cast<size_t>(j)] = columns[j] != nullptr;
      if (std::find(wanted.begin(), wanted.end(), true) == wanted.end()) return true;
      if (!Columns(*c, wanted)) return false;
      for (int j = 0; j < d_; ++j) {
        if (wanted[static_cast<size_t>(j)]) {
          const std::vector<double>& col = columns_[static_cast<size_t>(j)];
          std::copy(col.begin(), col.end(), columns[j]);
        }
      }
      return true;
    } catch (...) {
      if (!error_) error_ = std::current_exception();
      return false;
    }
  }

  // g = 2 J^T r at x over every coordinate (the missing columns are computed).
  bool Gradient(const std::vector<double>& x, std::vector<double>& g) {
    std::vector<double*> columns(static_cast<size_t>(d_));
    std::vector<std::vector<double>> storage(static_cast<size_t>(d_),
                                             std::vector<double>(static_cast<size_t>(m_)));
    for (int j = 0; j < d_; ++j)
      columns[static_cast<size_t>(j)] = storage[static_cast<size_t>(j)].data();
    std::vector<double> r(static_cast<size_t>(m_));
    if (!Evaluate(x.data(), r.data(), columns.data())) return false;
    g.assign(static_cast<size_t>(d_), 0.0);
    for (int j = 0; j < d_; ++j)
      g[static_cast<size_t>(j)] = 2.0 * Dot(storage[static_cast<size_t>(j)], r);
    return true;
  }

  // The coordinates j of the last Jacobian point with a column, not in `fixed`, that lie on a
  // bound with the cost decreasing outwards (g_j > 0 at the lower bound, < 0 at the upper).
  std::vector<int> OutwardAtBounds(const std::vector<bool>& fixed) const {
    std::vector<int> out;
    for (int j = 0; j < d_; ++j) {
      const size_t k = static_cast<size_t>(j);
      if (fixed[k] || !jac_valid_[k]) continue;
      const double g = Dot(columns_[k], jac_r_);
      if ((jac_x_[k] == p_.lower[k] && g > 0.0) || (jac_x_[k] == p_.upper[k] && g < 0.0)) {
        out.push_back(j);
      }
    }
    return out;
  }

  std::exception_ptr error() const { return error_; }
  int simulations() const { return simulations_; }
  int failures() const { return failures_; }
  int jacobians() const { return jacobians_; }
  int threads() const { return threads_; }
  bool have_best() const { return have_best_; }
  const std::vector<double>& best_x() const { return best_x_; }
  double best_cost() const { return best_cost_; }
  // The cost of a centre evaluated at exactly x (NaN if none, or it failed).
  double CentreCost(const std::vector<double>& x) const {
    for (const auto& [cx, cost] : centre_costs_) {
      if (cx == x) return cost;
    }
    return kNaN;
  }

 private:
  static constexpr int kCentreCache = 4;

  struct Centre {
    std::vector<double> x;  // empty: unused
    std::vector<double> r;
    bool ok = false;
  };

  struct Probe {
    std::vector<double> x;
    std::vector<double> r;
    bool needed = false;
    bool ok = false;
    double cost = kNaN;
    int workspace = 0;
    std::exception_ptr error;
  };

  static double Dot(const std::vector<double>& a, const std::vector<double>& b) {
    double sum = 0.0;
    for (size_t i = 0; i < a.size(); ++i) sum += a[i] * b[i];
    return sum;
  }

  // One residual evaluation; false for a failure or a non-finite residual.
  bool Run(const std::vector<double>& x, const EvaluationContext& at, double* r, double& cost) {
    cost = kNaN;
    if (!p_.residuals(x, at, r)) return false;
    double sum = 0.0;
    for (int i = 0; i < m_; ++i) sum += r[i] * r[i];
    if (!std::isfinite(sum)) return false;
    cost = sum;
    return true;
  }

  void Observe(const std::vector<double>& x, const EvaluationContext& at, bool ok, double cost) {
    ++simulations_;
    if (!ok) ++failures_;
    if (ok && (!have_best_ || cost < best_cost_)) {
      have_best_ = true;
      best_cost_ = cost;
      best_x_ = x;
    }
    if (p_.observer) p_.observer(x, at, ok, cost);
  }

  // The cached centre at x, or a new evaluation there (replacing the oldest entry).
  const Centre* AtCentre(const double* x) {
    for (const Centre& c : centres_) {
      if (!c.x.empty() && std::equal(c.x.begin(), c.x.end(), x)) return &c;
    }
    Centre& c = centres_[static_cast<size_t>(next_centre_)];
    next_centre_ = (next_centre_ + 1) % kCentreCache;
    c.x.clear();
    std::vector<double> point(x, x + d_);
    double cost = kNaN;
    const EvaluationContext at{0, 0};
    const bool ok = Run(point, at, c.r.data(), cost);
    c.x = point;
    c.ok = ok;
    centre_costs_.emplace_back(point, cost);
    Observe(c.x, at, ok, cost);
    return &c;
  }

  void RunProbe(int index, int workspace) {
    Probe& probe = probes_[static_cast<size_t>(index - 1)];
    probe.workspace = workspace;
    try {
      probe.ok = Run(probe.x, {index, workspace}, probe.r.data(), probe.cost);
    } catch (...) {
      probe.ok = false;
      probe.error = std::current_exception();
    }
  }

  // Fills columns_[j] at the centre c for every wanted j not cached yet.
  bool Columns(const Centre& c, const std::vector<bool>& wanted) {
    if (c.x != jac_x_) {
      jac_x_ = c.x;
      jac_r_ = c.r;
      std::fill(jac_valid_.begin(), jac_valid_.end(), false);
    }
    std::vector<int> needed;
    for (int j = 0; j < d_; ++j) {
      const size_t k = static_cast<size_t>(j);
      const double xj = c.x[k];
      const double h = step_ * std::max(std::abs(xj), 1.0);
      const double points[2] = {std::min(xj + h, p_.upper[k]), std::max(xj - h, p_.lower[k])};
      for (int side = 0; side < 2; ++side) {
        Probe& probe = probes_[static_cast<size_t>(2 * j + side)];
        probe.needed = wanted[k] && !jac_valid_[k] && points[side] != xj;
        probe.ok = false;
        probe.cost = kNaN;
        probe.error = nullptr;
        if (!probe.needed) continue;
        probe.x = c.x;
        probe.x[k] = points[side];
        needed.push_back(2 * j + side + 1);
      }
    }
    const int count = static_cast<int>(needed.size());
    if (count > 0) ++jacobians_;
    if (arena_ == nullptr || count < 2) {
      for (int k = 0; k < count; ++k) RunProbe(needed[static_cast<size_t>(k)], 0);
    } else {
      arena_->execute([&] {
        oneapi::tbb::this_task_arena::isolate([&] {
          oneapi::tbb::parallel_for(0, count, [&](int k) {
            const int slot = oneapi::tbb::this_task_arena::current_thread_index();
            RunProbe(needed[static_cast<size_t>(k)], std::clamp(slot, 0, threads_ - 1));
          });
        });
      });
    }
    // Serially, in index order: hand over the evaluations, then the first exception.
    for (int index : needed) {
      const Probe& probe = probes_[static_cast<size_t>(index - 1)];
      if (probe.error) {
        if (!error_) error_ = probe.error;
        continue;
      }
      Observe(probe.x, {index, probe.workspace}, probe.ok, probe.cost);
    }
    if (error_) return false;

    for (int j = 0; j < d_; ++j) {
      const size_t k = static_cast<size_t>(j);
      if (!wanted[k] || jac_valid_[k]) continue;
      const Probe& plus = probes_[2 * k];
      const Probe& minus = probes_[2 * k + 1];
      const bool use_plus = plus.needed && plus.ok, use_minus = minus.needed && minus.ok;
      if (!use_plus && !use_minus) return false;
      const double* rp = use_plus ? plus.r.data() : c.r.data();
      const double* rm = use_minus ? minus.r.data() : c.r.data();
      const double xp = use_plus ? plus.x[k] : c.x[k];
      const double xm = use_minus ? minus.x[k] : c.x[k];
      const double inverse = 1.0 / (xp - xm);
      std::vector<double>& col = columns_[k];
      for (int i = 0; i < m_; ++i) col[static_cast<size_t>(i)] = (rp[i] - rm[i]) * inverse;
      jac_valid_[k] = true;
    }
    return true;
  }

  const BoxLeastSquares& p_;
  const int d_;
  const int m_;
  const double step_;
  const int threads_;
  std::unique_ptr<oneapi::tbb::task_arena> arena_;
  std::vector<Centre> centres_;  // the last kCentreCache centres (trial points and Jacobians)
  int next_centre_ = 0;
  std::vector<Probe> probes_;
  // The Jacobian columns computed at jac_x_ (residuals jac_r_ there).
  std::vector<double> jac_x_;  // empty until the first Jacobian
  std::vector<double> jac_r_;
  std::vector<bool> jac_valid_;
  std::vector<std::vector<double>> columns_;
  std::vector<std::pair<std::vector<double>, double>> centre_costs_;  // every centre, its cost
  std::exception_ptr error_;
  int simulations_ = 0;
  int failures_ = 0;
  int jacobians_ = 0;
  bool have_best_ = false;
  std::vector<double> best_x_;
  double best_cost_ = kNaN;
};

}  // namespace fotune::tuning::internal
