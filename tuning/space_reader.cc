#include <fmt/format.h>

#include <map>
#include <stdexcept>
#include <string>

#include "sim/io/json_reader.h"
#include "tuning/space.h"
#include "util/validation.h"

// Reading space files: Space::FromJson, Load and the parsing of each entry (space.cc holds
// the mapping between points and gain sets).
namespace fotune::tuning {

namespace {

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
bool IsDiagonal(const Eigen::MatrixXd& Q) {
  for (Eigen::Index i = 0; i < Q.rows(); ++i) {
    for (Eigen::Index j = 0; j < Q.cols(); ++j) {
      if (i != j && Q(i, j) != 0.0) return false;
    }
  }
  return true;
}

// Slots 0..count-1 sorted by descending midpoint of their coordinates (stable).
}  // namespace

Space Space::FromJson(const nlohmann::json& json, const model::GainSet& base,
                      const std::string& path) {
  const int n = base.order();
  util::ThrowIfProblems(model::Validate(base, n), path + ": the base gain set is invalid");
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

}  // namespace fotune::tuning
