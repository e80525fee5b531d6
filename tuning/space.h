// Parameter spaces: which gain-file parameters an optimiser may move, within which bounds and on
// which scale, and the mapping between the optimiser's vector x and a model::GainSet.
//
// A space is a JSON file; every parameter not named in it keeps the value of a base gain set
// (a gain file, see sim/io/gain_file.h). Shipped example: studies/spaces/paper_core.json.
//
//   {
//     "description": "free text (optional)",
//     "parameters": [
//       {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"},    every c_i, a coordinate each
//       {"name": "a", "index": 0, "lower": 0.5, "upper": 5},          only a_1 (index from 0)
//       {"name": "etab", "shared": true, "lower": 0.1, "upper": 10},  one coordinate, all etab_i
//       {"name": "b02", "lower": 0.01, "upper": 1, "scale": "log"},   a scalar
//       {"name": "Q_diag", "lower": 0.1, "upper": 10, "scale": "log"}, the diagonal of Q
//       {"name": "observer_poles",                                     r from poles, see below
//        "real":  [{"lower": -40, "upper": -1, "scale": "log"}],
//        "pairs": [{"re": {"lower": -40, "upper": -1, "scale": "log"},
//                   "im": {"lower": 0, "upper": 20}}]}
//     ]
//   }
//
// Names are the gain file's keys: vectors c, a, r, eta, etab, b1, b2, b3, b4, Q_diag (n entries)
// and zeta, zeta1, zetab1 (n - 1 entries); scalars b01, b02, b15, b16, omega; and observer_poles.
// Keys of an ordinary entry: "name", "lower" < "upper" (natural units, required), "scale"
// ("linear" default, or "log"), and either "index" (0-based component) or "shared" (default
// false: every component gets its own coordinate; true: one coordinate sets them all). Scalars
// take neither. Every parameter except r must be > 0, so its lower bound must be > 0; "log" needs
// lower > 0 in any case. Q_diag needs a diagonal base Q (an empty base Q counts as identity), so
// that every point of the space has a positive definite Q.
//
// observer_poles replaces r: the poles p_1..p_n of the observer error matrix A (docs/model.md
// section 6) are the roots of s^n + r_1 s^(n-1) + ... + r_n, so r is computed from them and A is
// Hurwitz at every point of the space. "real" lists real poles, "pairs" complex pairs re +- i im;
// each bound object has "lower", "upper" and "scale". count(real) + 2 count(pairs) must equal n.
// Real parts (real poles and pair.re) need upper < 0; for them "log" means the logarithm of the
// magnitude (the coordinate is -ln(-p), still increasing with p). pair.im needs lower >= 0
// (lower = 0 admits a double real pole) and, with "log", lower > 0. Poles and a free r exclude
// each other; a component may be free only once.
//
// Optimiser coordinates: x_k = v for "linear", ln v for "log" (-ln(-v) for negative pole real
// parts), so bounds are finite and a log range is searched evenly per decade. Coordinates come in
// the order of the file; an entry without index expands to components 0, 1, ... Labels name them
// the way the gain file does: "c[0]", "etab[*]" (shared), "b02", "Q_diag[1]",
// "observer_poles.real[0]", "observer_poles.pairs[0].re", "observer_poles.pairs[0].im".
//
// Errors are std::invalid_argument naming the JSON path, for example
// "space.parameters[2].lower: must be < upper (5 >= 2)" or
// "space.parameters[0].index: 3 is outside the allowed range [0, 2]".
#pragma once

#include <complex>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/model/gains.h"

namespace fotune::tuning {

enum class Scale { kLinear, kLog };

// One optimiser coordinate: a label, its bounds in natural units and its scale.
struct Coordinate {
  std::string label;   // "c[0]", "etab[*]", "b02", "observer_poles.pairs[0].im", ...
  std::string source;  // JSON path of the entry that defines it: "space.parameters[1].real[0]"
  double lower = 0.0;  // natural units, lower < upper
  double upper = 0.0;
  Scale scale = Scale::kLinear;

  // Natural value -> optimiser coordinate (ln v, or -ln(-v) on a negative log range) and back.
  // ToOptimizer gives NaN for a value outside the scale's sign domain (v <= 0 on a positive log
  // range).
  double ToOptimizer(double value) const;
  double FromOptimizer(double x) const;
};

// Coefficients r_1..r_n of prod (s - p) over `real_poles` and over re +- i im for each entry
// of `pairs` (given as re + i im; the sign of im does not matter): the observer gains whose
// matrix A (ObserverMatrix) has exactly these eigenvalues. Computed in real arithmetic by
// multiplying the factors (s - p) and (s^2 - 2 re s + re^2 + im^2). Throws std::invalid_argument
// if there are no poles or one is not finite.
std::vector<double> ObserverGainsFromPoles(const std::vector<double>& real_poles,
                                           const std::vector<std::complex<double>>& pairs);

// The roots of s^n + r_1 s^(n-1) + ... + r_n (eigenvalues of ObserverMatrix(r)), split into
// `real_count` real poles (descending) and (n - real_count) / 2 conjugate pairs as re + i im with
// im >= 0 (descending by real part). A root with |imaginary part| <= 1e-3 (1 + |root|) counts as
// real up to rounding; when there are more of those than real_count, the closest neighbours are
// merged into pairs (im ~ 0: a double real pole), so rounding of a multiple root does not change
// the split. Throws std::invalid_argument if the counts do not fit n, if there are more complex
// pairs than the split allows, or if two distinct real roots would have to form a pair.
void SplitObserverPoles(const std::vector<double>& r, int real_count, std::vector<double>& real,
                        std::vector<std::complex<double>>& pairs);

// A parameter space over a base gain set; cheap to copy, immutable after construction.
class Space {
 public:
  // Parses a space (the format above) for the order n = base.order(). `path` prefixes every
  // error message. The base must pass model::Validate. Throws std::invalid_argument.
  static Space FromJson(const nlohmann::json& json, const model::GainSet& base,
                        const std::string& path = "space");
  // Reads `file` and parses it; errors read "space file 'F': space.parameters[0].name: ...".
  static Space Load(const std::string& file, const model::GainSet& base);

  int dimension() const { return static_cast<int>(coordinates_.size()); }
  int order() const { return base_.order(); }
  const std::vector<Coordinate>& coordinates() const { return coordinates_; }
  const model::GainSet& base() const { return base_; }
  const std::string& description() const { return description_; }
  // Whether r comes from observer poles (then every point of the space has A Hurwitz).
  bool uses_poles() const { return real_poles_ + pole_pairs_ > 0; }

  // Bounds and the centre of the box, in optimiser coordinates.
  std::vector<double> LowerBounds() const;
  std::vector<double> UpperBounds() const;
  std::vector<double> Midpoint() const;
  // x with every coordinate clamped into its bounds; a NaN coordinate becomes the midpoint.
  std::vector<double> Clamp(std::vector<double> x) const;
  // The coordinates that Clamp(x) moves, in natural units (none when x lies in the box): what
  // a front end reports when it starts from a point outside the space (no silent clamping).
  struct ClampedCoordinate {
    std::string label;   // Coordinate::label
    double given = 0.0;  // the natural value of x (NaN for a NaN coordinate)
    double used = 0.0;   // the natural value of Clamp(x)
  };
  std::vector<ClampedCoordinate> ClampedCoordinates(const std::vector<double>& x) const;

  // The base gain set with every free parameter set from x (optimiser coordinates; x is not
  // clamped). Throws std::invalid_argument if x has the wrong size or a non-finite entry.
  model::GainSet ToGains(const std::vector<double>& x) const;

  // The optimiser coordinates of a gain set of the same order (not clamped: the result may lie
  // outside the bounds). A shared coordinate takes the value of component 0. Observer poles are
  // the roots of the gain set's r (SplitObserverPoles), assigned greedily in descending order to
  // the coordinates sorted by descending bound midpoint (ties keep file order); so
  // FromGains(ToGains(x)) == x up to rounding when x lists its real poles (and pairs, by real
  // part) in that order, and ToGains(FromGains(g)) reproduces g on the free parameters whenever
  // g is representable. Throws std::invalid_argument if the order differs, the poles do not
  // match the space's real/pair structure, or a value is outside its log scale's sign domain.
  std::vector<double> FromGains(const model::GainSet& gains) const;

  // Natural values of x, one per coordinate.
  std::vector<double> NaturalValues(const std::vector<double>& x) const;
  // {"c[0]": 2.0, ...}: the natural value of every coordinate; with observer poles also "r".
  nlohmann::json PointToJson(const std::vector<double>& x) const;
  // A table of the coordinates: label, bounds, scale, one per line; ends with a newline.
  std::string Describe() const;

 private:
  enum class Kind { kVector, kScalar, kQDiag, kPoleReal, kPairRe, kPairIm };
  // Where a coordinate goes in the gain set.
  struct Target {
    Kind kind = Kind::kScalar;
    std::vector<double> model::GainSet::*vector = nullptr;
    double model::GainSet::*scalar = nullptr;
    int index = 0;  // component, or -1 for all (shared); pole or pair slot for poles
  };

  // Component key ("c[0]", "r[2]") -> JSON path of the entry that frees it, while parsing.
  using Occupancy = std::map<std::string, std::string>;

  Space() = default;
  void ParseEntry(const nlohmann::json& entry, const std::string& path, Occupancy& occupied);
  void ParsePoles(const nlohmann::json& entry, const std::string& path, Occupancy& occupied);

  model::GainSet base_;
  std::string description_;
  std::vector<Coordinate> coordinates_;
  std::vector<Target> targets_;
  int real_poles_ = 0;
  int pole_pairs_ = 0;
};

}  // namespace fotune::tuning
