#include "tuning/space.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "sim/io/json_reader.h"
#include "tuning/conditions.h"
#include "util/validation.h"

namespace fotune::tuning {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::vector<double> Multiply(const std::vector<double>& c, const std::vector<double>& f) {
  std::vector<double> out(c.size() + f.size() - 1, 0.0);
  for (size_t i = 0; i < c.size(); ++i) {
    for (size_t j = 0; j < f.size(); ++j) out[i + j] += c[i] * f[j];
  }
  return out;
}

std::vector<int> SlotOrder(const std::vector<const Coordinate*>& coords) {
  std::vector<int> order(coords.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
    const auto mid = [&](int k) { return 0.5 * (coords[k]->lower + coords[k]->upper); };
    return mid(x) > mid(y);
  });
  return order;
}

}  // namespace

double Coordinate::ToOptimizer(double value) const {
  if (scale == Scale::kLinear) return value;
  if (lower > 0.0) return value > 0.0 ? std::log(value) : kNaN;
  return value < 0.0 ? -std::log(-value) : kNaN;
}

double Coordinate::FromOptimizer(double x) const {
  if (scale == Scale::kLinear) return x;
  return lower > 0.0 ? std::exp(x) : -std::exp(-x);
}

std::vector<double> ObserverGainsFromPoles(const std::vector<double>& real_poles,
                                           const std::vector<std::complex<double>>& pairs) {
  if (real_poles.empty() && pairs.empty()) {
    throw std::invalid_argument("ObserverGainsFromPoles: no poles");
  }
  std::vector<double> poly = {1.0};
  for (double p : real_poles) {
    if (!std::isfinite(p)) throw std::invalid_argument("ObserverGainsFromPoles: pole not finite");
    poly = Multiply(poly, {1.0, -p});
  }
  for (const std::complex<double>& z : pairs) {
    if (!std::isfinite(z.real()) || !std::isfinite(z.imag())) {
      throw std::invalid_argument("ObserverGainsFromPoles: pole not finite");
    }
    poly = Multiply(poly, {1.0, -2.0 * z.real(), std::norm(z)});
  }
  return std::vector<double>(poly.begin() + 1, poly.end());
}

void SplitObserverPoles(const std::vector<double>& r, int real_count, std::vector<double>& real,
                        std::vector<std::complex<double>>& pairs) {
  const int n = static_cast<int>(r.size());
  if (real_count < 0 || real_count > n || (n - real_count) % 2 != 0) {
    throw std::invalid_argument(fmt::format(
        "SplitObserverPoles: {} real poles do not fit order {} (the rest must be pairs)",
        real_count, n));
  }
  const int pair_count = (n - real_count) / 2;
  const Eigen::VectorXcd eig =
      Eigen::EigenSolver<Eigen::MatrixXd>(ObserverMatrix(r), false).eigenvalues();
  const auto tol = [](const std::complex<double>& z) { return 1e-3 * (1.0 + std::abs(z)); };
  // Genuinely complex roots give pairs directly (Eigen returns exact conjugates); the rest are
  // real up to rounding, and a multiple real root may come out as a pair with a tiny imaginary
  // part or as nearly equal reals.
  struct NearReal {
    double re, im;
  };
  std::vector<NearReal> near_real;
  pairs.clear();
  for (Eigen::Index k = 0; k < eig.size(); ++k) {
    const std::complex<double> z = eig[k];
    if (std::abs(z.imag()) <= tol(z)) {
      near_real.push_back({z.real(), std::abs(z.imag())});
    } else if (z.imag() > 0.0) {
      pairs.push_back(z);
    }
  }
  if (static_cast<int>(pairs.size()) > pair_count) {
    const std::complex<double> z = pairs.back();
    throw std::invalid_argument(fmt::format(
        "the observer gains r have the complex pole {:.6g}{:+.6g}i where the space expects a "
        "real pole ({} real, {} pairs)",
        z.real(), z.imag(), real_count, pair_count));
  }
  std::sort(near_real.begin(), near_real.end(),
            [](const NearReal& x, const NearReal& y) { return x.re > y.re; });
  // Merge the closest neighbours into pairs until real_count reals are left.
  while (static_cast<int>(pairs.size()) < pair_count) {
    size_t best = 0;
    for (size_t k = 1; k + 1 < near_real.size(); ++k) {
      if (near_real[k].re - near_real[k + 1].re < near_real[best].re - near_real[best + 1].re) {
        best = k;
      }
    }
    const NearReal a = near_real[best], b = near_real[best + 1];
    const std::complex<double> mid(0.5 * (a.re + b.re), 0.5 * (a.im + b.im));
    if (a.re - b.re > tol(mid)) {
      throw std::invalid_argument(fmt::format(
          "the observer gains r have the distinct real poles {:.6g} and {:.6g} where the space "
          "expects a complex pair ({} real, {} pairs)",
          a.re, b.re, real_count, pair_count));
    }
    pairs.push_back(mid);
    near_real.erase(near_real.begin() + static_cast<std::ptrdiff_t>(best),
                    near_real.begin() + static_cast<std::ptrdiff_t>(best) + 2);
  }
  real.clear();
  for (const NearReal& p : near_real) real.push_back(p.re);
  std::sort(pairs.begin(), pairs.end(), [](const auto& x, const auto& y) {
    return x.real() != y.real() ? x.real() > y.real() : x.imag() > y.imag();
  });
}

std::vector<double> Space::LowerBounds() const {
  std::vector<double> out;
  for (const Coordinate& c : coordinates_) out.push_back(c.ToOptimizer(c.lower));
  return out;
}

std::vector<double> Space::UpperBounds() const {
  std::vector<double> out;
  for (const Coordinate& c : coordinates_) out.push_back(c.ToOptimizer(c.upper));
  return out;
}

std::vector<double> Space::Midpoint() const {
  const std::vector<double> lo = LowerBounds(), hi = UpperBounds();
  std::vector<double> out(lo.size());
  for (size_t k = 0; k < lo.size(); ++k) out[k] = 0.5 * (lo[k] + hi[k]);
  return out;
}

std::vector<double> Space::Clamp(std::vector<double> x) const {
  if (x.size() != coordinates_.size()) {
    throw std::invalid_argument(
        fmt::format("Space::Clamp: x has {} entries, the space {}", x.size(), dimension()));
  }
  const std::vector<double> lo = LowerBounds(), hi = UpperBounds();
  for (size_t k = 0; k < x.size(); ++k) {
    x[k] = std::isnan(x[k]) ? 0.5 * (lo[k] + hi[k]) : std::clamp(x[k], lo[k], hi[k]);
  }
  return x;
}

std::vector<Space::ClampedCoordinate> Space::ClampedCoordinates(
    const std::vector<double>& x) const {
  const std::vector<double> clamped = Clamp(x);
  std::vector<ClampedCoordinate> out;
  for (size_t k = 0; k < x.size(); ++k) {
    if (clamped[k] == x[k]) continue;
    const Coordinate& c = coordinates_[k];
    out.push_back({c.label, c.FromOptimizer(x[k]), c.FromOptimizer(clamped[k])});
  }
  return out;
}

model::GainSet Space::ToGains(const std::vector<double>& x) const {
  if (x.size() != coordinates_.size()) {
    throw std::invalid_argument(
        fmt::format("Space::ToGains: x has {} entries, the space {}", x.size(), dimension()));
  }
  model::GainSet g = base_;
  const int n = order();
  std::vector<double> real(static_cast<size_t>(real_poles_));
  std::vector<std::complex<double>> pairs(static_cast<size_t>(pole_pairs_));
  for (size_t k = 0; k < x.size(); ++k) {
    if (!std::isfinite(x[k])) {
      throw std::invalid_argument(
          fmt::format("Space::ToGains: x[{}] ({}) is not finite", k, coordinates_[k].label));
    }
    const double v = coordinates_[k].FromOptimizer(x[k]);
    const Target& t = targets_[k];
    const size_t i = static_cast<size_t>(std::max(t.index, 0));
    switch (t.kind) {
      case Kind::kVector: {
        std::vector<double>& vec = g.*(t.vector);
        if (t.index < 0) {
          std::fill(vec.begin(), vec.end(), v);
        } else {
          vec[i] = v;
        }
        break;
      }
      case Kind::kScalar:
        g.*(t.scalar) = v;
        break;
      case Kind::kQDiag:
        if (g.Q.size() == 0) g.Q = Eigen::MatrixXd::Identity(n, n);
        if (t.index < 0) {
          g.Q.diagonal().setConstant(v);
        } else {
          g.Q(t.index, t.index) = v;
        }
        break;
      case Kind::kPoleReal:
        real[i] = v;
        break;
      case Kind::kPairRe:
        pairs[i].real(v);
        break;
      case Kind::kPairIm:
        pairs[i].imag(v);
        break;
    }
  }
  if (uses_poles()) g.r = ObserverGainsFromPoles(real, pairs);
  return g;
}

std::vector<double> Space::FromGains(const model::GainSet& gains) const {
  const int n = order();
  if (gains.order() != n) {
    throw std::invalid_argument(fmt::format(
        "Space::FromGains: the gain set has order {}, the space order {}", gains.order(), n));
  }
  util::ThrowIfProblems(model::Validate(gains, n), "Space::FromGains");
  std::vector<double> real;
  std::vector<std::complex<double>> pairs;
  std::vector<int> real_slot, pair_slot;  // pole slot -> index into real / pairs
  if (uses_poles()) {
    SplitObserverPoles(gains.r, real_poles_, real, pairs);
    std::vector<const Coordinate*> real_coords(real.size()), pair_coords(pairs.size());
    for (size_t k = 0; k < coordinates_.size(); ++k) {
      const size_t i = static_cast<size_t>(targets_[k].index);
      if (targets_[k].kind == Kind::kPoleReal) real_coords[i] = &coordinates_[k];
      if (targets_[k].kind == Kind::kPairRe) pair_coords[i] = &coordinates_[k];
    }
    // The j-th largest pole goes to the slot with the j-th largest bound midpoint.
    const std::vector<int> real_order = SlotOrder(real_coords);
    const std::vector<int> pair_order = SlotOrder(pair_coords);
    real_slot.resize(real.size());
    pair_slot.resize(pairs.size());
    for (size_t j = 0; j < real.size(); ++j)
      real_slot[static_cast<size_t>(real_order[j])] = static_cast<int>(j);
    for (size_t j = 0; j < pairs.size(); ++j)
      pair_slot[static_cast<size_t>(pair_order[j])] = static_cast<int>(j);
  }
  std::vector<double> x(coordinates_.size());
  for (size_t k = 0; k < coordinates_.size(); ++k) {
    const Target& t = targets_[k];
    const size_t i = static_cast<size_t>(std::max(t.index, 0));
    double v = 0.0;
    switch (t.kind) {
      case Kind::kVector:
        v = (gains.*(t.vector))[i];
        break;
      case Kind::kScalar:
        v = gains.*(t.scalar);
        break;
      case Kind::kQDiag:
        v = gains.Q.size() == 0
                ? 1.0
                : gains.Q(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i));
        break;
      case Kind::kPoleReal:
        v = real[static_cast<size_t>(real_slot[i])];
        break;
      case Kind::kPairRe:
        v = pairs[static_cast<size_t>(pair_slot[i])].real();
        break;
      case Kind::kPairIm:
        v = pairs[static_cast<size_t>(pair_slot[i])].imag();
        break;
    }
    x[k] = coordinates_[k].ToOptimizer(v);
    if (std::isnan(x[k])) {
      throw std::invalid_argument(fmt::format(
          "Space::FromGains: {} = {} cannot be represented on its log scale (bounds [{}, {}])",
          coordinates_[k].label, v, coordinates_[k].lower, coordinates_[k].upper));
    }
  }
  return x;
}

std::vector<double> Space::NaturalValues(const std::vector<double>& x) const {
  if (x.size() != coordinates_.size()) {
    throw std::invalid_argument(
        fmt::format("Space::NaturalValues: x has {} entries, the space {}", x.size(), dimension()));
  }
  std::vector<double> out(x.size());
  for (size_t k = 0; k < x.size(); ++k) out[k] = coordinates_[k].FromOptimizer(x[k]);
  return out;
}

nlohmann::json Space::PointToJson(const std::vector<double>& x) const {
  const std::vector<double> v = NaturalValues(x);
  nlohmann::json out = nlohmann::json::object();
  for (size_t k = 0; k < v.size(); ++k) out[coordinates_[k].label] = v[k];
  if (uses_poles()) out["r"] = ToGains(x).r;
  return out;
}

std::string Space::Describe() const {
  std::string out =
      fmt::format("parameter space: {} coordinates over a base of order n = {}{}\n", dimension(),
                  order(), description_.empty() ? "" : " (" + description_ + ")");
  for (const Coordinate& c : coordinates_) {
    out += fmt::format("  {:<28} [{:.6g}, {:.6g}] {}\n", c.label, c.lower, c.upper,
                       c.scale == Scale::kLog ? "log" : "linear");
  }
  return out;
}

}  // namespace fotune::tuning
