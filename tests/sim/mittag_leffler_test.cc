#include "sim/fde/mittag_leffler.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace fotune::fde {
namespace {

constexpr double kRelTol = 1e-12;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// For RecordProperty (shown with --gtest_output=xml).
std::string Sci(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2e", x);
  return buf;
}

// Relative error against a long double reference.
double RelErr(double got, long double ref) {
  return static_cast<double>(std::fabs((got - ref) / ref));
}

// The direct power series sum_k z^k / Gamma(alpha k + beta) in long double (64-bit mantissa).
// `magnitude` is sum_k |term_k|: the reference is trusted to ~1e-18 * magnitude.
struct Series {
  long double value = 0.0L;
  long double magnitude = 0.0L;
};
Series LongDoubleSeries(double alpha, double beta, double z) {
  Series s;
  long double zk = 1.0L;
  long double gamma = std::tgamma(static_cast<long double>(beta));
  for (int k = 0; k < 100000; ++k) {
    const long double term = zk / gamma;
    s.value += term;
    s.magnitude += std::fabs(term);
    const long double next_gamma = std::tgamma(static_cast<long double>(alpha) * (k + 1) + beta);
    // Stop once the terms decrease at least geometrically by 1/2 and are negligible.
    const long double ratio = std::fabs(z) * gamma / next_gamma;
    if (ratio < 0.5L && std::fabs(term) < 1e-22L * s.magnitude) break;
    zk *= z;
    gamma = next_gamma;
  }
  return s;
}

TEST(MittagLefflerTest, AlphaOneBetaOneIsExp) {
  double worst = 0.0;
  for (int i = 0; i <= 400; ++i) {
    const double z = -50.0 + 0.125 * i;  // [-50, 0]
    const double got = MittagLeffler(1.0, 1.0, z);
    const double err = RelErr(got, std::exp(static_cast<long double>(z)));
    worst = std::max(worst, err);
    EXPECT_LE(err, kRelTol) << "z = " << z << ": got " << got;
  }
  RecordProperty("worst_rel_err", Sci(worst));
}

TEST(MittagLefflerTest, AlphaHalfIsScaledErfc) {
  // E_{1/2,1}(-x) = exp(x^2) erfc(x). x = m/16 makes x^2 exact in double; the long double
  // product stays in range up to x = 20 (exp(400) ~ 5e173, erfc(20) ~ 5e-176) and carries the
  // 64-bit accuracy of expl and erfcl. Check it against the asymptotic series of erfcx first.
  {
    const long double x = 20.0L;
    const long double ref = std::exp(x * x) * std::erfc(x);
    long double asym = 0.0L;
    long double term = 1.0L / (x * std::sqrt(3.14159265358979323846264338327950288L));
    for (int n = 0; n < 12; ++n) {
      asym += term;
      term *= -(2.0L * n + 1.0L) / (2.0L * x * x);
    }
    ASSERT_LE(RelErr(static_cast<double>(ref), asym), 1e-15);
  }
  double worst = 0.0;
  for (int m = 0; m <= 320; ++m) {
    const double x = m / 16.0;  // [0, 20]
    const long double xl = x;
    const long double ref = std::exp(xl * xl) * std::erfc(xl);
    const double got = MittagLeffler(0.5, 1.0, -x);
    const double err = RelErr(got, ref);
    worst = std::max(worst, err);
    EXPECT_LE(err, kRelTol) << "x = " << x << ": got " << got << ", want " << ref;
  }
  RecordProperty("worst_rel_err", Sci(worst));
}

TEST(MittagLefflerTest, AlphaTwoIsCosAndCosh) {
  // E_{2,1}(-x^2) = cos x, E_{2,1}(x^2) = cosh x; x = m/64 makes x^2 exact. Near the zeros of
  // cos the error is absolute: |err| <= max(1e-12 |cos x|, 1e-14).
  double worst_abs = 0.0;
  double worst_cosh = 0.0;
  for (int m = 0; m <= 1280; ++m) {
    const double x = m / 64.0;  // [0, 20]
    const long double ref = std::cos(static_cast<long double>(x));
    const double got = MittagLeffler(2.0, 1.0, -x * x);
    const double err = static_cast<double>(std::fabs(got - ref));
    worst_abs = std::max(worst_abs, err);
    EXPECT_LE(err, std::max(kRelTol * static_cast<double>(std::fabs(ref)), 1e-14))
        << "x = " << x << ": got " << got << ", want " << ref;
    const long double ref_h = std::cosh(static_cast<long double>(x));
    const double got_h = MittagLeffler(2.0, 1.0, x * x);
    worst_cosh = std::max(worst_cosh, RelErr(got_h, ref_h));
    EXPECT_LE(RelErr(got_h, ref_h), kRelTol) << "x = " << x << ": got " << got_h;
  }
  RecordProperty("worst_abs_err_cos", Sci(worst_abs));
  RecordProperty("worst_rel_err_cosh", Sci(worst_cosh));
}

TEST(MittagLefflerTest, AlphaOneBetaTwoIsExpm1OverZ) {
  std::vector<double> zs = {-1e-300, -1e-12,  -1e-8, -1e-4, -0.01, -0.3, -0.4999,
                            -0.5,    -0.5001, 1e-10, 0.25,  0.5,   0.75, 1.0};
  for (int i = 1; i <= 200; ++i) zs.push_back(-0.25 * i);  // down to -50
  double worst = 0.0;
  for (const double z : zs) {
    const long double zl = z;
    const long double ref = std::expm1(zl) / zl;
    const double got = MittagLeffler(1.0, 2.0, z);
    const double err = RelErr(got, ref);
    worst = std::max(worst, err);
    EXPECT_LE(err, kRelTol) << "z = " << z << ": got " << got << ", want " << ref;
  }
  RecordProperty("worst_rel_err", Sci(worst));
}

TEST(MittagLefflerTest, RecurrenceInBeta) {
  // E_{a,b}(z) = 1/Gamma(b) + z E_{a,a+b}(z). In floating point the two sides can only agree
  // to the size of the terms, so the tolerance is relative to |1/Gamma(b)| + |z E_{a,a+b}(z)|.
  // b = 6 takes the large-beta path (beta > alpha + 4) on the right.
  double worst = 0.0;
  for (const double a : {0.3, 0.5, 0.8, 0.98, 1.0}) {
    for (const double b : {0.2, 0.5, 1.0, 1.7, 2.5, 6.0}) {
      for (int i = 0; i <= 100; ++i) {
        const double z = -100.0 * std::pow(i / 100.0, 2.0);  // [-100, 0], dense near 0
        const double lhs = MittagLeffler(a, b, z);
        const double shifted = z * MittagLeffler(a, a + b, z);
        const double rgamma = 1.0 / std::tgamma(b);
        const double scale = std::fabs(rgamma) + std::fabs(shifted);
        const double err = std::fabs(lhs - (rgamma + shifted)) / scale;
        worst = std::max(worst, err);
        EXPECT_LE(err, kRelTol) << "a = " << a << ", b = " << b << ", z = " << z;
      }
    }
  }
  RecordProperty("worst_rel_err", Sci(worst));
}

TEST(MittagLefflerTest, AgreesWithLongDoubleSeries) {
  // |z| <= 2 for alpha >= 0.5; |z| <= 1 below, where the series for z = -2 cancels beyond
  // long double (E_{1/4}(2) ~ 4 exp(16)). Relative tolerance 1e-12, with an absolute floor of
  // 1e-14 near zeros of the function (alpha > 1 or beta < alpha).
  double worst_rel = 0.0;
  double worst_abs = 0.0;
  for (const double alpha : {0.1, 0.25, 0.5, 0.75, 0.9, 1.0, 1.25, 1.5, 1.75, 2.0}) {
    const double z_max = alpha >= 0.5 ? 2.0 : 1.0;
    for (const double beta : {0.1, 0.5, 1.0, 1.5, 2.5, 5.0}) {
      for (int i = -16; i <= 16; ++i) {
        const double z = z_max * i / 16.0;
        const Series ref = LongDoubleSeries(alpha, beta, z);
        const double got = MittagLeffler(alpha, beta, z);
        const double err = static_cast<double>(std::fabs(got - ref.value));
        const double tol = std::max(kRelTol * static_cast<double>(std::fabs(ref.value)), 1e-14);
        // The reference's own error, ~10 long double ulps of the largest terms, must stay far
        // below the tolerance.
        ASSERT_LE(1e-18L * ref.magnitude, 0.01L * tol)
            << "reference not trustworthy at alpha = " << alpha << ", beta = " << beta
            << ", z = " << z;
        if (tol > 1e-14) {
          worst_rel = std::max(worst_rel, err / static_cast<double>(std::fabs(ref.value)));
        } else {
          worst_abs = std::max(worst_abs, err);
        }
        EXPECT_LE(err, tol) << "alpha = " << alpha << ", beta = " << beta << ", z = " << z
                            << ": got " << got << ", want " << ref.value;
      }
    }
  }
  RecordProperty("worst_rel_err", Sci(worst_rel));
  RecordProperty("worst_abs_err_near_zeros", Sci(worst_abs));
}

TEST(MittagLefflerTest, ValuesAtZero) {
  for (const double alpha : {0.01, 0.5, 1.0, 1.5, 2.0}) {
    EXPECT_EQ(MittagLeffler(alpha, 1.0, 0.0), 1.0) << "alpha = " << alpha;
    for (const double beta : {0.1, 0.5, 1.5, 2.0, 3.7, 10.0}) {
      const long double ref = 1.0L / std::tgamma(static_cast<long double>(beta));
      EXPECT_LE(RelErr(MittagLeffler(alpha, beta, 0.0), ref), 1e-15)
          << "alpha = " << alpha << ", beta = " << beta;
    }
  }
}

TEST(MittagLefflerTest, CompletelyMonotoneOnNegativeAxis) {
  // For 0 < alpha <= 1 and beta >= alpha, x -> E_{alpha,beta}(-x) is completely monotone:
  // positive, decreasing and convex. Checked on a geometric grid of x in [1e-3, 500] plus 0.
  std::vector<double> xs = {0.0};
  for (int i = 0; i <= 120; ++i) xs.push_back(1e-3 * std::pow(5e5, i / 120.0));
  for (const double alpha : {0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 1.0}) {
    for (const double beta : {1.0, alpha, 1.0 + alpha}) {
      std::vector<double> e;
      for (const double x : xs) e.push_back(MittagLeffler(alpha, beta, -x));
      for (size_t i = 0; i < xs.size(); ++i) {
        EXPECT_GT(e[i], 0.0) << "alpha = " << alpha << ", beta = " << beta << ", x = " << xs[i];
        if (i == 0) continue;
        EXPECT_LT(e[i], e[i - 1]) << "alpha = " << alpha << ", beta = " << beta
                                  << ", x = " << xs[i];
        if (i + 1 < xs.size()) {
          // Convexity on the non-uniform grid: the slope increases.
          const double left = (e[i] - e[i - 1]) / (xs[i] - xs[i - 1]);
          const double right = (e[i + 1] - e[i]) / (xs[i + 1] - xs[i]);
          EXPECT_LT(left, right) << "alpha = " << alpha << ", beta = " << beta << ", x = " << xs[i];
        }
      }
    }
  }
}

TEST(MittagLefflerTest, AsymptoticExpansionForLargeNegativeZ) {
  // For 0 < a < 1 and z -> -inf, E_{a,b}(z) = -sum_{k=1}^{K} z^-k / Gamma(b - a k) +
  // O(|z|^-(K+1)), with no exponential part. K = 12 at z = -1e4 leaves < 1e-35 relative.
  // b = a (leading term zero) and b = 1 + a are included. (The implementation itself takes the
  // first 6 terms analytically at this z; the rest comes from its contour.)
  const long double z = -1e4L;
  double worst = 0.0;
  for (const double a : {0.1, 0.3, 0.5, 0.7, 0.9, 0.99}) {
    for (const double b : {0.5, 1.0, a, 1.0 + a, 2.0, 3.0}) {
      long double ref = 0.0L;
      long double zk = 1.0L;
      for (int k = 1; k <= 12; ++k) {
        zk /= z;
        const long double arg = static_cast<long double>(b) - static_cast<long double>(a) * k;
        if (arg <= 0.0L && arg == std::floor(arg)) continue;  // 1/Gamma vanishes
        ref -= zk / std::tgamma(arg);
      }
      const double got = MittagLeffler(a, b, static_cast<double>(z));
      const double err = RelErr(got, ref);
      worst = std::max(worst, err);
      EXPECT_LE(err, 1e-10) << "a = " << a << ", b = " << b << ": got " << got << ", want " << ref;
    }
  }
  RecordProperty("worst_rel_err", Sci(worst));
}

TEST(MittagLefflerTest, MatchesHighPrecisionValues) {
  // 20-digit values from an arbitrary-precision (mpmath, 50+ digits) evaluation at the same
  // double arguments: the power series in enough digits to absorb its cancellation (agreeing
  // with 1F1 for alpha = 1 and with the asymptotic series where both apply), and for the three
  // |z|^(1/alpha) > 5000 cases the asymptotic series (plus residues) to its smallest term.
  // Each case exercises one path or refinement of the implementation.
  struct Case {
    double alpha, beta, z;
    long double value;
  };
  const Case cases[] = {
      {1.0, 1e-06, -25.0,
       -4.40091132773138365330e-8L},  // alpha = 1, beta ~ 0: value far below 1/|z|
      {1.0001, 1e-06, -25.0, 4.74498450003841837265e-6L},
      {1.3, 0.3, -30.0, 8.38544818665975304935e-4L},  // contour at beta - K alpha < 0: F grows
      {1.001, 0.01, -15.0, -6.89204625363708927305e-4L},
      {1.1, 0.1, -10000.0, 2.16310108661126556568e-9L},  // beta - alpha = -1: pole of 1/Gamma
      {1.1, 0.1, -70.0, 4.88039369984190618198e-5L},
      {0.9, 0.9, -10000.0, 9.46337080776225958534e-10L},      // beta = alpha: leading term 0
      {1.999, 1.0, -1000000.0, -1.24614162208469806835e-1L},  // residue phase ~ 1e3
      {2.0, 2.0, -1000000.0, 8.26879540532002560256e-4L},     // sin(1000) / 1000
      {0.05, 7.5, -1.0, 2.80195741791306716926e-4L},          // large beta, series
      {0.5, 10.0, -50.0, 1.58274458922895117429e-7L},         // large beta, recurrence
      {0.01, 100.0, -1.2, 4.99294526057135571929e-157L},      // long recurrence
      {0.001, 0.001, -2.0, 1.11089757042344274735e-4L},       // tiny alpha
      {0.3, 2.5, -7.0, 1.11290500142451774086e-1L},
      {0.8, 0.5, 100.0, 4.81818885496102800940e+138L},  // z > 0: residue ~ exp(z^(1/alpha))
      {1.5, 2.5, 30.0, 3.46587765436805080522e+2L},
      {0.7, 1.7, 0.75, 2.08688822411220068167e+0L},
  };
  double worst = 0.0;
  for (const Case& c : cases) {
    const double got = MittagLeffler(c.alpha, c.beta, c.z);
    const double err = RelErr(got, c.value);
    worst = std::max(worst, err);
    EXPECT_LE(err, kRelTol) << "alpha = " << c.alpha << ", beta = " << c.beta << ", z = " << c.z
                            << ": got " << got << ", want " << c.value;
  }
  RecordProperty("worst_rel_err", Sci(worst));
}

// Expects std::invalid_argument whose message contains `needle`.
void ExpectInvalid(double alpha, double beta, double z, const std::string& needle) {
  try {
    MittagLeffler(alpha, beta, z);
    ADD_FAILURE() << "no exception for alpha = " << alpha << ", beta = " << beta << ", z = " << z;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
        << "message \"" << e.what() << "\" lacks \"" << needle << "\"";
  }
}

TEST(MittagLefflerTest, InvalidArgumentsThrow) {
  ExpectInvalid(0.0, 1.0, -1.0, "alpha = 0 is outside (0, 2]");
  ExpectInvalid(-0.5, 1.0, -1.0, "alpha = -0.5 is outside (0, 2]");
  ExpectInvalid(2.5, 1.0, -1.0, "MittagLeffler: alpha = 2.5 is outside (0, 2]");
  ExpectInvalid(kNaN, 1.0, -1.0, "alpha = nan is outside (0, 2]");
  ExpectInvalid(0.5, 0.0, -1.0, "beta = 0 is outside (0, 100]");
  ExpectInvalid(0.5, -1.0, -1.0, "beta = -1 is outside (0, 100]");
  ExpectInvalid(0.5, kNaN, -1.0, "beta = nan is outside (0, 100]");
  ExpectInvalid(0.5, 101.0, -1.0, "beta = 101 is outside (0, 100]");
  ExpectInvalid(1e-4, 20.0, -1.0, "beta = 20 is outside (0, 6.0001], the range for alpha = 0.0001");
  ExpectInvalid(0.5, 1.0, kNaN, "z = nan is not a finite real");
  ExpectInvalid(0.5, 1.0, -std::numeric_limits<double>::infinity(), "z = -inf is not a finite");
}

}  // namespace
}  // namespace fotune::fde
