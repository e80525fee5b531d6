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

namespace fotune::tuning {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using VectorMember = std::vector<double> model::GainSet::*;
using ScalarMember = double model::GainSet::*;

// The gain-file parameters a space can free: every numeric gain (model::GainFields) and the
// diagonal of Q (observer_poles is handled separately).
struct ParameterInfo {
  const char* name;
  VectorMember vector;  // null for scalars and Q_diag
  ScalarMember scalar;  // null for vectors
  int size_offset;      // components: n + size_offset (vectors and Q_diag)
  bool positive;        // the parameter must be > 0
  bool q_diag;
};

const std::vector<ParameterInfo>& Parameters() {
  static const std::vector<ParameterInfo> parameters = [] {
    std::vector<ParameterInfo> out;
    for (const model::GainField& f : model::GainFields()) {
      out.push_back({f.name, f.vector, f.scalar, f.size == model::GainSize::kOrderMinusOne ? -1 : 0,
                     f.positive, false});
    }
    out.push_back({"Q_diag", nullptr, nullptr, 0, true, true});
    return out;
  }();
  return parameters;
}

std::string ValidNames() {
  std::string out;
  for (const ParameterInfo& p : Parameters()) out += std::string(p.name) + ", ";
  return out + "observer_poles";
}

// Sign requirement on a coordinate's natural values.
enum class Domain { kAny, kPositive, kNegative, kNonNegative };

// Reads "lower", "upper" and "scale" of one bound object and checks them against `domain`;
// `what` names the parameter in messages.
Coordinate ReadBounds(const io::JsonReader& in, Domain domain, const std::string& what) {
  Coordinate c;
  c.source = in.path();
  c.lower = in.Number("lower");
  c.upper = in.Number("upper");
  c.scale = in.Choice("scale", {"linear", "log"}, "linear") == "log" ? Scale::kLog : Scale::kLinear;
  if (!(c.lower < c.upper)) {
    throw std::invalid_argument(
        fmt::format("{}: must be < upper ({} >= {})", in.PathOf("lower"), c.lower, c.upper));
  }
  switch (domain) {
    case Domain::kPositive:
      if (!(c.lower > 0.0)) {
        throw std::invalid_argument(fmt::format("{}: {} must be > 0, so lower must be > 0 (got {})",
                                                in.PathOf("lower"), what, c.lower));
      }
      break;
    case Domain::kNegative:
      if (!(c.upper < 0.0)) {
        throw std::invalid_argument(fmt::format(
            "{}: {} must be < 0 (poles in the open left half-plane), so upper must be < 0 (got {})",
            in.PathOf("upper"), what, c.upper));
      }
      break;
    case Domain::kNonNegative:
      if (!(c.lower >= 0.0)) {
        throw std::invalid_argument(fmt::format(
            "{}: {} must be >= 0 (a pair is re +- i im), so lower must be >= 0 (got {})",
            in.PathOf("lower"), what, c.lower));
      }
      break;
    case Domain::kAny:
      break;
  }
  if (c.scale == Scale::kLog && domain != Domain::kNegative && !(c.lower > 0.0)) {
    throw std::invalid_argument(
        fmt::format("{}: scale \"log\" needs lower > 0 (got {})", in.PathOf("lower"), c.lower));
  }
  return c;
}

void Occupy(std::map<std::string, std::string>& occupied, const std::string& key,
            const std::string& path) {
  const auto [it, inserted] = occupied.emplace(key, path);
  if (!inserted) {
    throw std::invalid_argument(fmt::format("{}: {} is already free ({})", path, key, it->second));
  }
}

// c = c * f for polynomials with the highest power first.
std::vector<double> Multiply(const std::vector<double>& c, const std::vector<double>& f) {
  std::vector<double> out(c.size() + f.size() - 1, 0.0);
  for (size_t i = 0; i < c.size(); ++i) {
    for (size_t j = 0; j < f.size(); ++j) out[i + j] += c[i] * f[j];
  }
  return out;
}

bool IsDiagonal(const Eigen::MatrixXd& Q) {
  for (Eigen::Index i = 0; i < Q.rows(); ++i) {
    for (Eigen::Index j = 0; j < Q.cols(); ++j) {
      if (i != j && Q(i, j) != 0.0) return false;
    }
  }
  return true;
}

// Slots 0..count-1 sorted by descending midpoint of their coordinates (stable).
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

Space Space::FromJson(const nlohmann::json& json, const model::GainSet& base,
                      const std::string& path) {
  const int n = base.order();
  if (std::string problems = model::Validate(base, n); !problems.empty()) {
    while (!problems.empty() && problems.back() == '\n') problems.pop_back();
    throw std::invalid_argument(
        fmt::format("{}: the base gain set is invalid: {}", path, problems));
  }
  Space space;
  space.base_ = base;
  const io::JsonReader root(json, path);
  space.description_ = root.String("description", "");
  root.Ignore("parameters");
  root.Finish();  // a misspelt key is reported as such, before "parameters: is required"
  const nlohmann::json& params = root.Raw("parameters");
  if (!params.is_array() || params.empty()) {
    throw std::invalid_argument(fmt::format("{}: must be a non-empty array of parameter objects",
                                            root.PathOf("parameters")));
  }
  Occupancy occupied;
  for (size_t k = 0; k < params.size(); ++k) {
    space.ParseEntry(params[k], fmt::format("{}[{}]", root.PathOf("parameters"), k), occupied);
  }
  return space;
}

Space Space::Load(const std::string& file, const model::GainSet& base) {
  const nlohmann::json json = io::ReadJsonFile(file, "space file");
  try {
    return FromJson(json, base);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("space file '{}': {}", file, e.what()));
  }
}

void Space::ParseEntry(const nlohmann::json& entry, const std::string& path, Occupancy& occupied) {
  const io::JsonReader in(entry, path);
  const std::string name = in.String("name");
  if (name == "observer_poles") {
    ParsePoles(entry, path, occupied);
    return;
  }
  const ParameterInfo* info = nullptr;
  for (const ParameterInfo& p : Parameters()) {
    if (name == p.name) info = &p;
  }
  if (info == nullptr) {
    throw std::invalid_argument(fmt::format("{}: unknown parameter '{}' (valid: {})",
                                            in.PathOf("name"), name, ValidNames()));
  }
  const int n = order();
  const bool scalar = info->scalar != nullptr;
  const int size = scalar ? 1 : n + info->size_offset;
  int index = -1;
  bool shared = false;
  if (scalar) {
    for (const char* key : {"index", "shared"}) {
      if (in.Has(key)) {
        throw std::invalid_argument(
            fmt::format("{}: {} is a scalar and takes no {}", in.PathOf(key), name, key));
      }
    }
  } else {
    if (in.Has("index") && in.Has("shared")) {
      throw std::invalid_argument(
          fmt::format("{}: give either index or shared, not both", in.PathOf("shared")));
    }
    if (in.Has("index")) index = in.Integer("index", 0, 0, size - 1);
    shared = in.Boolean("shared", false);
  }
  const Coordinate bounds = ReadBounds(in, info->positive ? Domain::kPositive : Domain::kAny, name);
  in.Finish();
  if (info->q_diag && base_.Q.size() != 0 && !IsDiagonal(base_.Q)) {
    throw std::invalid_argument(fmt::format(
        "{}: Q_diag is free, but the base gain set's Q is not diagonal (its diagonal alone cannot "
        "keep Q positive definite)",
        path));
  }

  Target target;
  target.kind = scalar ? Kind::kScalar : (info->q_diag ? Kind::kQDiag : Kind::kVector);
  target.vector = info->vector;
  target.scalar = info->scalar;
  const auto add = [&](int component, std::string label) {
    Coordinate c = bounds;
    c.label = std::move(label);
    target.index = component;
    coordinates_.push_back(std::move(c));
    targets_.push_back(target);
  };
  if (scalar) {
    Occupy(occupied, name, path);
    add(0, name);
  } else if (index >= 0) {
    Occupy(occupied, fmt::format("{}[{}]", name, index), path);
    add(index, fmt::format("{}[{}]", name, index));
  } else {
    for (int i = 0; i < size; ++i) Occupy(occupied, fmt::format("{}[{}]", name, i), path);
    if (shared) {
      add(-1, name + "[*]");
    } else {
      for (int i = 0; i < size; ++i) add(i, fmt::format("{}[{}]", name, i));
    }
  }
}

void Space::ParsePoles(const nlohmann::json& entry, const std::string& path, Occupancy& occupied) {
  const io::JsonReader in(entry, path);
  in.String("name");
  const int n = order();
  std::vector<Coordinate> real, re, im;
  if (in.Has("real")) {
    const nlohmann::json& list = in.Raw("real");
    if (!list.is_array()) {
      throw std::invalid_argument(
          fmt::format("{}: must be an array of bound objects", in.PathOf("real")));
    }
    for (size_t k = 0; k < list.size(); ++k) {
      const io::JsonReader b(list[k], fmt::format("{}[{}]", in.PathOf("real"), k));
      real.push_back(ReadBounds(b, Domain::kNegative, "a real observer pole"));
      b.Finish();
    }
  }
  if (in.Has("pairs")) {
    const nlohmann::json& list = in.Raw("pairs");
    if (!list.is_array()) {
      throw std::invalid_argument(fmt::format(
          "{}: must be an array of {{\"re\": ..., \"im\": ...}} objects", in.PathOf("pairs")));
    }
    for (size_t k = 0; k < list.size(); ++k) {
      const io::JsonReader pair(list[k], fmt::format("{}[{}]", in.PathOf("pairs"), k));
      const io::JsonReader b_re(pair.Raw("re"), pair.PathOf("re"));
      re.push_back(ReadBounds(b_re, Domain::kNegative, "the real part of a pole pair"));
      b_re.Finish();
      const io::JsonReader b_im(pair.Raw("im"), pair.PathOf("im"));
      im.push_back(ReadBounds(b_im, Domain::kNonNegative, "the imaginary part of a pole pair"));
      b_im.Finish();
      pair.Finish();
    }
  }
  in.Finish();
  const int count = static_cast<int>(real.size() + 2 * re.size());
  if (count != n) {
    throw std::invalid_argument(fmt::format(
        "{}: observer_poles has {} real pole(s) and {} pair(s), that is {} poles; the order n = {} "
        "needs count(real) + 2 count(pairs) = {}",
        path, real.size(), re.size(), count, n, n));
  }
  for (int i = 0; i < n; ++i) Occupy(occupied, fmt::format("r[{}]", i), path);
  real_poles_ = static_cast<int>(real.size());
  pole_pairs_ = static_cast<int>(re.size());
  const std::string base = "observer_poles";
  for (size_t k = 0; k < real.size(); ++k) {
    real[k].label = fmt::format("{}.real[{}]", base, k);
    coordinates_.push_back(real[k]);
    targets_.push_back({Kind::kPoleReal, nullptr, nullptr, static_cast<int>(k)});
  }
  for (size_t k = 0; k < re.size(); ++k) {
    re[k].label = fmt::format("{}.pairs[{}].re", base, k);
    im[k].label = fmt::format("{}.pairs[{}].im", base, k);
    coordinates_.push_back(re[k]);
    targets_.push_back({Kind::kPairRe, nullptr, nullptr, static_cast<int>(k)});
    coordinates_.push_back(im[k]);
    targets_.push_back({Kind::kPairIm, nullptr, nullptr, static_cast<int>(k)});
  }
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
  if (std::string problems = model::Validate(gains, n); !problems.empty()) {
    while (!problems.empty() && problems.back() == '\n') problems.pop_back();
    throw std::invalid_argument("Space::FromGains: " + problems);
  }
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
