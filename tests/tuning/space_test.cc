#include "tuning/space.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <nlohmann/json.hpp>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/model/gains.h"
#include "tuning/conditions.h"

namespace fotune::tuning {
namespace {

using Complex = std::complex<double>;
using nlohmann::json;

// The message of the std::invalid_argument thrown by FromJson, or "" if it does not throw.
std::string SpaceError(const json& j, const model::GainSet& base = model::PaperGains()) {
  try {
    Space::FromJson(j, base);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

std::vector<Complex> SortedEigenvalues(const std::vector<double>& r) {
  const Eigen::VectorXcd e = Eigen::EigenSolver<Eigen::MatrixXd>(ObserverMatrix(r)).eigenvalues();
  std::vector<Complex> out(e.data(), e.data() + e.size());
  std::sort(out.begin(), out.end(), [](const Complex& x, const Complex& y) {
    return x.real() != y.real() ? x.real() > y.real() : x.imag() > y.imag();
  });
  return out;
}

json CoreSpace() {
  return json::parse(R"({
    "description": "test",
    "parameters": [
      {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"},
      {"name": "observer_poles",
       "real": [{"lower": -40, "upper": -1, "scale": "log"}],
       "pairs": [{"re": {"lower": -40, "upper": -1, "scale": "log"},
                  "im": {"lower": 0, "upper": 20}}]},
      {"name": "zeta", "index": 1, "lower": 0.01, "upper": 0.5, "scale": "log"},
      {"name": "etab", "shared": true, "lower": 0.1, "upper": 10, "scale": "log"},
      {"name": "b02", "lower": 0.01, "upper": 1},
      {"name": "Q_diag", "index": 2, "lower": 0.1, "upper": 10, "scale": "log"}
    ]})");
}

TEST(ObserverGainsFromPoles, KnownPolynomials) {
  // (s + 1)(s + 2)(s + 3) = s^3 + 6 s^2 + 11 s + 6
  EXPECT_EQ(ObserverGainsFromPoles({-1, -2, -3}, {}), (std::vector<double>{6, 11, 6}));
  // (s + 3)(s^2 + 2 s + 5) = s^3 + 5 s^2 + 11 s + 15
  EXPECT_EQ(ObserverGainsFromPoles({-3}, {Complex(-1, 2)}), (std::vector<double>{5, 11, 15}));
  // The sign of im does not matter.
  EXPECT_EQ(ObserverGainsFromPoles({-3}, {Complex(-1, -2)}), (std::vector<double>{5, 11, 15}));
  EXPECT_THROW(ObserverGainsFromPoles({}, {}), std::invalid_argument);
  EXPECT_THROW(ObserverGainsFromPoles({std::nan("")}, {}), std::invalid_argument);
}

// Coefficients of prod (s - z) in complex arithmetic, highest power first (an independent route).
std::vector<Complex> ComplexProduct(const std::vector<Complex>& roots) {
  std::vector<Complex> c = {1.0};
  for (const Complex& z : roots) {
    std::vector<Complex> next(c.size() + 1, 0.0);
    for (size_t k = 0; k < c.size(); ++k) {
      next[k] += c[k];
      next[k + 1] -= z * c[k];
    }
    c = next;
  }
  return c;
}

TEST(ObserverGainsFromPoles, AgreesWithTheCharacteristicPolynomialOfA) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> re(-30.0, -0.5), im(0.1, 15.0);
  for (int trial = 0; trial < 50; ++trial) {
    const int pairs = trial % 3;
    const int real = 2 + trial % 4;
    std::vector<double> rp;
    std::vector<Complex> cp, roots;
    for (int k = 0; k < real; ++k) rp.push_back(re(rng)), roots.emplace_back(rp.back(), 0.0);
    for (int k = 0; k < pairs; ++k) {
      cp.emplace_back(re(rng), im(rng));
      roots.push_back(cp.back());
      roots.push_back(std::conj(cp.back()));
    }
    const std::vector<double> r = ObserverGainsFromPoles(rp, cp);
    const int n = static_cast<int>(roots.size());
    ASSERT_EQ(static_cast<int>(r.size()), n);
    EXPECT_TRUE(IsHurwitzPolynomial(r)) << "trial " << trial;
    // Same coefficients as the complex product.
    const std::vector<Complex> c = ComplexProduct(roots);
    for (int k = 0; k < n; ++k) {
      EXPECT_NEAR(r[static_cast<size_t>(k)], c[static_cast<size_t>(k) + 1].real(),
                  1e-12 * std::abs(c[static_cast<size_t>(k) + 1]))
          << "trial " << trial << " r_" << k + 1;
    }
    // Every pole is a root of det(z I - A(r)), relative to the size of its terms.
    const Eigen::MatrixXcd A = ObserverMatrix(r).cast<Complex>();
    for (const Complex& z : roots) {
      const Complex det = (z * Eigen::MatrixXcd::Identity(n, n) - A).determinant();
      double scale = std::pow(std::abs(z), n);
      for (int k = 0; k < n; ++k) {
        scale += std::abs(r[static_cast<size_t>(k)]) * std::pow(std::abs(z), n - 1 - k);
      }
      EXPECT_LT(std::abs(det), 1e-10 * scale) << "trial " << trial << " pole " << z;
    }
  }
  // Well separated poles of order 3 come back as the eigenvalues of A.
  const std::vector<double> r = ObserverGainsFromPoles({-4.0}, {Complex(-1.5, 3.0)});
  const std::vector<Complex> eig = SortedEigenvalues(r);
  EXPECT_NEAR(std::abs(eig[0] - Complex(-1.5, 3.0)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(eig[1] - Complex(-1.5, -3.0)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(eig[2] - Complex(-4.0, 0.0)), 0.0, 1e-12);
}

TEST(SplitObserverPoles, PaperGainsRoundTrip) {
  const std::vector<double> r = model::PaperGains().r;  // 5, 30, 60
  std::vector<double> real;
  std::vector<Complex> pairs;
  SplitObserverPoles(r, 1, real, pairs);
  ASSERT_EQ(real.size(), 1u);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_NEAR(real[0], -2.52624, 1e-5);
  EXPECT_NEAR(pairs[0].real(), -1.23688, 1e-5);
  EXPECT_NEAR(pairs[0].imag(), 4.7139, 1e-4);
  const std::vector<double> back = ObserverGainsFromPoles(real, pairs);
  for (size_t k = 0; k < r.size(); ++k) EXPECT_NEAR(back[k], r[k], 1e-12 * r[k]);
  // The paper's r has only one real root: three real poles cannot represent it.
  EXPECT_THROW(SplitObserverPoles(r, 3, real, pairs), std::invalid_argument);
  EXPECT_THROW(SplitObserverPoles(r, 2, real, pairs), std::invalid_argument);
}

TEST(SplitObserverPoles, TripleRealRoot) {
  std::vector<double> real;
  std::vector<Complex> pairs;
  SplitObserverPoles(ObserverGainsFromPoles({-2, -2, -2}, {}), 3, real, pairs);
  ASSERT_EQ(real.size(), 3u);
  for (double p : real) EXPECT_NEAR(p, -2.0, 1e-4);
  SplitObserverPoles(ObserverGainsFromPoles({-2, -2, -2}, {}), 1, real, pairs);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_NEAR(pairs[0].real(), -2.0, 1e-4);
  EXPECT_NEAR(pairs[0].imag(), 0.0, 1e-4);
}

TEST(Space, CoordinatesLabelsAndBounds) {
  const Space space = Space::FromJson(CoreSpace(), model::PaperGains());
  const std::vector<std::string> labels = {"c[0]",
                                           "c[1]",
                                           "c[2]",
                                           "observer_poles.real[0]",
                                           "observer_poles.pairs[0].re",
                                           "observer_poles.pairs[0].im",
                                           "zeta[1]",
                                           "etab[*]",
                                           "b02",
                                           "Q_diag[2]"};
  ASSERT_EQ(space.dimension(), static_cast<int>(labels.size()));
  for (size_t k = 0; k < labels.size(); ++k) EXPECT_EQ(space.coordinates()[k].label, labels[k]);
  EXPECT_EQ(space.coordinates()[4].source, "space.parameters[1].pairs[0].re");
  EXPECT_EQ(space.description(), "test");
  EXPECT_TRUE(space.uses_poles());

  const std::vector<double> lo = space.LowerBounds(), hi = space.UpperBounds();
  EXPECT_DOUBLE_EQ(lo[0], std::log(0.5));  // log scale: ln v
  EXPECT_DOUBLE_EQ(hi[0], std::log(20.0));
  EXPECT_DOUBLE_EQ(lo[3], -std::log(40.0));  // negative log range: -ln(-v), increasing
  EXPECT_DOUBLE_EQ(hi[3], 0.0);
  EXPECT_DOUBLE_EQ(lo[5], 0.0);  // linear
  EXPECT_DOUBLE_EQ(hi[5], 20.0);
  EXPECT_DOUBLE_EQ(lo[8], 0.01);
  for (size_t k = 0; k < lo.size(); ++k) EXPECT_LT(lo[k], hi[k]) << labels[k];

  // The centre of a log range is the geometric mean.
  const std::vector<double> natural = space.NaturalValues(space.Midpoint());
  EXPECT_NEAR(natural[0], std::sqrt(0.5 * 20.0), 1e-12);
  EXPECT_NEAR(natural[3], -std::sqrt(40.0), 1e-12);
  EXPECT_NEAR(natural[5], 10.0, 1e-12);

  // The lower corner maps to the lower bounds in natural units.
  const model::GainSet g = space.ToGains(lo);
  EXPECT_NEAR(g.c[0], 0.5, 1e-15);
  EXPECT_NEAR(g.zeta[1], 0.01, 1e-15);
  EXPECT_EQ(g.zeta[0], model::PaperGains().zeta[0]);   // not free
  for (double v : g.etab) EXPECT_NEAR(v, 0.1, 1e-15);  // shared: one coordinate, all components
  EXPECT_NEAR(g.Q(2, 2), 0.1, 1e-15);
  EXPECT_EQ(g.Q(0, 0), 1.0);
  // Poles at -40 (real) and -40 +- 0i: (s + 40)^3.
  const std::vector<double> r = ObserverGainsFromPoles({-40, -40, -40}, {});
  for (size_t k = 0; k < 3; ++k) EXPECT_NEAR(g.r[k], r[k], 1e-9 * r[k]);

  const std::vector<double> clamped = space.Clamp(std::vector<double>(lo.size(), 1e9));
  EXPECT_EQ(clamped, hi);
  EXPECT_THROW(space.ToGains({1.0}), std::invalid_argument);
}

TEST(Space, RoundTripXToGainsToX) {
  const Space space = Space::FromJson(CoreSpace(), model::PaperGains());
  const std::vector<double> lo = space.LowerBounds(), hi = space.UpperBounds();
  std::mt19937 rng(11);
  for (int trial = 0; trial < 100; ++trial) {
    std::vector<double> x(lo.size());
    for (size_t k = 0; k < x.size(); ++k) {
      x[k] = std::uniform_real_distribution<double>(lo[k], hi[k])(rng);
    }
    const model::GainSet g = space.ToGains(x);
    EXPECT_TRUE(model::Validate(g, 3).empty());
    EXPECT_TRUE(IsHurwitzPolynomial(g.r));
    const std::vector<double> back = space.FromGains(g);
    ASSERT_EQ(back.size(), x.size());
    for (size_t k = 0; k < x.size(); ++k) {
      // Pole coordinates pass through a root finder; a nearly double root (im ~ 0) is
      // ill-conditioned, so compare the pair's imaginary part in absolute terms.
      const double tol = k == 5 ? 2e-4 * (1.0 + std::abs(x[3]) + std::abs(x[4])) : 1e-7;
      EXPECT_NEAR(back[k], x[k], tol * (1.0 + std::abs(x[k])))
          << "trial " << trial << " " << space.coordinates()[k].label;
    }
  }
}

TEST(Space, RoundTripGainsToXToGains) {
  // The paper's r (one real pole, one pair) sits inside the core space.
  const model::GainSet base = model::PaperGains();
  const Space space = Space::FromJson(CoreSpace(), base);
  const std::vector<double> x = space.FromGains(base);
  EXPECT_EQ(space.Clamp(x), x);  // inside the bounds
  const model::GainSet g = space.ToGains(x);
  for (size_t k = 0; k < 3; ++k) EXPECT_NEAR(g.r[k], base.r[k], 1e-12 * base.r[k]);
  for (size_t k = 0; k < 3; ++k) EXPECT_NEAR(g.c[k], base.c[k], 1e-14);
  EXPECT_NEAR(g.b02, base.b02, 1e-15);
  EXPECT_EQ(g.a, base.a);
}

TEST(Space, RealPolesAreAssignedInDescendingOrder) {
  const json j = json::parse(R"({"parameters": [{"name": "observer_poles", "real": [
      {"lower": -40, "upper": -1}, {"lower": -40, "upper": -1}, {"lower": -40, "upper": -1}]}]})");
  const Space space = Space::FromJson(j, model::PaperGains());
  const std::vector<double> x = {-1.5, -7.0, -30.0};
  const std::vector<double> back = space.FromGains(space.ToGains(x));
  for (size_t k = 0; k < 3; ++k) EXPECT_NEAR(back[k], x[k], 1e-9);
  // The paper's r has complex poles: not representable with three real ones.
  EXPECT_THROW(space.FromGains(model::PaperGains()), std::invalid_argument);
}

TEST(Space, EveryComponentIsFreeOnce) {
  const json j = json::parse(R"({"parameters": [
      {"name": "a", "lower": 0.5, "upper": 5},
      {"name": "b01", "lower": 1, "upper": 50, "scale": "log"},
      {"name": "omega", "lower": 0.01, "upper": 1}]})");
  const Space space = Space::FromJson(j, model::PaperGains());
  ASSERT_EQ(space.dimension(), 5);
  EXPECT_EQ(space.coordinates()[2].label, "a[2]");
  EXPECT_FALSE(space.uses_poles());
  model::GainSet g = space.ToGains({1.0, 2.0, 3.0, std::log(7.0), 0.5});
  EXPECT_EQ(g.a, (std::vector<double>{1.0, 2.0, 3.0}));
  EXPECT_NEAR(g.b01, 7.0, 1e-14);
  EXPECT_EQ(g.omega, 0.5);
  EXPECT_EQ(g.r, model::PaperGains().r);
  const json text = space.PointToJson({1.0, 2.0, 3.0, std::log(7.0), 0.5});
  EXPECT_NEAR(text["b01"].get<double>(), 7.0, 1e-14);
  EXPECT_FALSE(space.Describe().empty());
}

struct BadSpace {
  const char* json;
  const char* message;  // a substring of the error
};

void PrintTo(const BadSpace& b, std::ostream* os) { *os << b.message; }

class BadSpaceTest : public ::testing::TestWithParam<BadSpace> {};

TEST_P(BadSpaceTest, RejectedWithItsJsonPath) {
  const std::string error = SpaceError(json::parse(GetParam().json));
  EXPECT_NE(error.find(GetParam().message), std::string::npos)
      << "error: '" << error << "'\nexpected: '" << GetParam().message << "'";
}

INSTANTIATE_TEST_SUITE_P(
    Messages, BadSpaceTest,
    ::testing::Values(
        BadSpace{R"({"parameters": [{"name": "c", "lower": 1, "upper": 2, "sclae": "log"}]})",
                 "space.parameters[0].sclae: unknown key"},
        BadSpace{R"({"parametres": []})", "space.parametres: unknown key"},
        BadSpace{R"({"parameters": []})", "space.parameters: must be a non-empty array"},
        BadSpace{R"({"parameters": [{"name": "c", "lower": 1, "upper": 2},
                                     {"name": "a", "lower": 5, "upper": 2}]})",
                 "space.parameters[1].lower: must be < upper (5 >= 2)"},
        BadSpace{R"({"parameters": [{"name": "a", "lower": 2, "upper": 2}]})",
                 "space.parameters[0].lower: must be < upper"},
        BadSpace{R"({"parameters": [{"name": "cc", "lower": 1, "upper": 2}]})",
                 "space.parameters[0].name: unknown parameter 'cc'"},
        BadSpace{R"({"parameters": [{"name": "c", "index": 3, "lower": 1, "upper": 2}]})",
                 "space.parameters[0].index: 3 is outside the allowed range [0, 2]"},
        BadSpace{R"({"parameters": [{"name": "zeta", "index": 2, "lower": 1, "upper": 2}]})",
                 "space.parameters[0].index: 2 is outside the allowed range [0, 1]"},
        BadSpace{R"({"parameters": [{"name": "r", "lower": -1, "upper": 2, "scale": "log"}]})",
                 "space.parameters[0].lower: scale \"log\" needs lower > 0 (got -1)"},
        BadSpace{R"({"parameters": [{"name": "r", "lower": 0, "upper": 2, "scale": "log"}]})",
                 "space.parameters[0].lower: scale \"log\" needs lower > 0"},
        BadSpace{R"({"parameters": [{"name": "eta", "lower": 0, "upper": 2}]})",
                 "space.parameters[0].lower: eta must be > 0, so lower must be > 0"},
        BadSpace{R"({"parameters": [{"name": "c", "lower": 1, "upper": 2, "scale": "exp"}]})",
                 "space.parameters[0].scale: unknown value 'exp'"},
        BadSpace{R"({"parameters": [{"name": "c", "lower": "1", "upper": 2}]})",
                 "space.parameters[0].lower: must be a finite number"},
        BadSpace{R"({"parameters": [{"name": "c", "upper": 2}]})",
                 "space.parameters[0].lower: is required"},
        BadSpace{R"({"parameters": [{"name": "b02", "index": 0, "lower": 1, "upper": 2}]})",
                 "space.parameters[0].index: b02 is a scalar"},
        BadSpace{R"({"parameters": [{"name": "c", "index": 0, "shared": true, "lower": 1,
                                     "upper": 2}]})",
                 "space.parameters[0].shared: give either index or shared"},
        BadSpace{R"({"parameters": [{"name": "c", "lower": 1, "upper": 2},
                                     {"name": "c", "index": 1, "lower": 1, "upper": 3}]})",
                 "space.parameters[1]: c[1] is already free (space.parameters[0])"},
        BadSpace{R"({"parameters": [{"name": "r", "index": 0, "lower": 1, "upper": 2},
                                     {"name": "observer_poles", "real": [
                                       {"lower": -3, "upper": -1}, {"lower": -3, "upper": -1},
                                       {"lower": -3, "upper": -1}]}]})",
                 "space.parameters[1]: r[0] is already free (space.parameters[0])"},
        BadSpace{R"({"parameters": [{"name": "observer_poles",
                                     "real": [{"lower": -3, "upper": -1}],
                                     "pairs": [{"re": {"lower": -3, "upper": -1},
                                                "im": {"lower": 0, "upper": 1}},
                                               {"re": {"lower": -3, "upper": -1},
                                                "im": {"lower": 0, "upper": 1}}]}]})",
                 "space.parameters[0]: observer_poles has 1 real pole(s) and 2 pair(s), that is "
                 "5 poles; the order n = 3"},
        BadSpace{R"({"parameters": [{"name": "observer_poles",
                                     "real": [{"lower": -3, "upper": -1}]}]})",
                 "that is 1 poles; the order n = 3"},
        BadSpace{R"({"parameters": [{"name": "observer_poles",
                                     "real": [{"lower": -3, "upper": 1}, {"lower": -3, "upper": -1},
                                              {"lower": -3, "upper": -1}]}]})",
                 "space.parameters[0].real[0].upper: a real observer pole must be < 0"},
        BadSpace{R"({"parameters": [{"name": "observer_poles",
                                     "real": [{"lower": -3, "upper": -1}],
                                     "pairs": [{"re": {"lower": -3, "upper": -1},
                                                "im": {"lower": -1, "upper": 1}}]}]})",
                 "space.parameters[0].pairs[0].im.lower: the imaginary part of a pole pair must "
                 "be >= 0"},
        BadSpace{R"({"parameters": [{"name": "observer_poles",
                                     "real": [{"lower": -3, "upper": -1}],
                                     "pairs": [{"re": {"lower": -3, "upper": -1},
                                                "im": {"lower": 0, "upper": 1,
                                                       "scale": "log"}}]}]})",
                 "space.parameters[0].pairs[0].im.lower: scale \"log\" needs lower > 0"},
        BadSpace{R"({"parameters": [{"name": "observer_poles",
                                     "real": [{"lower": -3, "upper": -1}],
                                     "pairs": [{"re": {"lower": -3, "upper": -1}}]}]})",
                 "space.parameters[0].pairs[0].im: is required"},
        BadSpace{R"({"parameters": [{"name": "observer_poles", "poles": 3}]})",
                 "space.parameters[0].poles: unknown key"},
        BadSpace{R"({"parameters": [3]})", "space.parameters[0]: must be an object"}));

TEST(Space, QDiagNeedsADiagonalBaseQ) {
  model::GainSet base = model::PaperGains();
  base.Q(0, 1) = base.Q(1, 0) = 0.1;
  const json j = json::parse(R"({"parameters": [{"name": "Q_diag", "lower": 1, "upper": 2}]})");
  EXPECT_NE(SpaceError(j, base).find("space.parameters[0]: Q_diag is free, but the base gain "
                                     "set's Q is not diagonal"),
            std::string::npos);
  EXPECT_EQ(SpaceError(j), "");
}

TEST(Space, LoadNamesTheFile) {
  try {
    Space::Load("/nonexistent/space.json", model::PaperGains());
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("space file '/nonexistent/space.json'"), std::string::npos)
        << e.what();
  }
}

TEST(Space, ShippedPaperCoreSpaceLoads) {
  const char* dir = std::getenv("FOTUNE_SOURCE_DIR");
  ASSERT_NE(dir, nullptr) << "FOTUNE_SOURCE_DIR is not set";
  const Space space =
      Space::Load(std::string(dir) + "/studies/spaces/paper_core.json", model::PaperGains());
  EXPECT_TRUE(space.uses_poles());
  std::vector<std::string> labels;
  for (const Coordinate& c : space.coordinates()) labels.push_back(c.label);
  for (const char* want : {"c[0]", "observer_poles.real[0]", "zeta[0]", "zeta1[1]", "zetab1[0]",
                           "eta[2]", "etab[0]"}) {
    EXPECT_NE(std::find(labels.begin(), labels.end(), want), labels.end()) << want;
  }
  // The paper's own gains lie inside it.
  const std::vector<double> x = space.FromGains(model::PaperGains());
  EXPECT_EQ(space.Clamp(x), x);
}

}  // namespace
}  // namespace fotune::tuning

namespace fotune::tuning {
namespace {

// Every numeric gain of the field table can be freed, with one coordinate per component, and a
// point maps back to the gain it names.
TEST(Space, EveryGainFieldIsAParameter) {
  const model::GainSet base = model::PaperGains();
  for (const model::GainField& f : model::GainFields()) {
    SCOPED_TRACE(f.name);
    const double lower = f.positive ? 0.5 : -3.0;
    const Space space = Space::FromJson(
        nlohmann::json{{"parameters", {{{"name", f.name}, {"lower", lower}, {"upper", 4.0}}}}},
        base);
    ASSERT_EQ(space.dimension(), f.Size(base.order()));
    std::vector<double> x(static_cast<size_t>(space.dimension()), 1.25);
    const model::GainSet g = space.ToGains(x);
    if (f.vector != nullptr) {
      EXPECT_EQ(g.*(f.vector), std::vector<double>(x.size(), 1.25));
    } else {
      EXPECT_EQ(g.*(f.scalar), 1.25);
    }
  }
}

}  // namespace
}  // namespace fotune::tuning
