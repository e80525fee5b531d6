#include "sim/fde/mittag_leffler.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace fotune::fde {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = std::numbers::pi;
constexpr double kEps = std::numeric_limits<double>::epsilon();
// log(eps): the round-off level that the contour parameters are balanced against.
const double kLogEps = std::log(kEps);
// Target of the contour discretisation, truncation and round-off errors (Garrappa's default).
const double kLogTolerance = std::log(1e-15);
// Above this many nodes in every region the tolerance is relaxed tenfold, at most to 1e-8. The
// error-balancing formulas are conservative for a strong origin singularity (beta > alpha +
// 2.5 here): they reject the 1e-15 target there, yet the relaxed contours still measure below
// 1e-13.
constexpr int kMaxNodes = 400;
// Largest beta accepted, and the most recurrence steps a large beta may need (each costs a
// long double Gamma, ~0.5 us): beta <= min(kMaxBeta, alpha + kContourMaxBetaShift +
// kMaxBetaSteps alpha), a bound below kMaxBeta only for alpha < 0.005.
constexpr double kMaxBeta = 100.0;
constexpr double kMaxBetaSteps = 2e4;
// The contour is applied to beta <= alpha + this (origin singularity strength <= 6).
constexpr double kContourMaxBetaShift = 4.0;
// For z < 0, at most this many leading asymptotic terms are taken out of the contour integral.
constexpr int kMaxAsymptoticSteps = 6;

// 1 / Gamma(x) for real x <= kMaxBeta: 0 at the poles x = 0, -1, -2, ...
long double ReciprocalGamma(long double x) {
  if (x <= 0.0L && x == std::floor(x)) return 0.0L;
  return 1.0L / std::tgamma(x);
}

// The power series. The ratio of consecutive terms, r_k = |z| Gamma(alpha k + beta) /
// Gamma(alpha k + alpha + beta), decreases with k (log Gamma is convex), so once r_k < 1 the
// tail after term k + 1 is at most |term_{k+1}| r_k / (1 - r_k). Real is double for |z| <= 1
// (Gamma beyond the double range then only multiplies negligible terms) and long double
// otherwise, where z^k and Gamma(alpha k + beta) may overflow double while their ratio does not.
template <typename Real>
double PowerSeries(double alpha, double beta, double z) {
  constexpr Real kGammaOverflow = std::is_same_v<Real, double> ? 171.0 : 1754.0;
  const auto reciprocal_gamma = [&](Real x) { return x < kGammaOverflow ? 1 / std::tgamma(x) : 0; };
  Real term = reciprocal_gamma(beta);
  Real sum = term;
  Real zk = 1;
  for (int k = 1; k < 100000; ++k) {
    zk *= z;
    const Real next = zk * reciprocal_gamma(static_cast<Real>(alpha) * k + beta);
    sum += next;
    if (next == 0) break;
    const Real ratio = std::abs(next / term);
    term = next;
    if (ratio < 1 && std::abs(next) * ratio <= Real{0.25} * kEps * (1 - ratio) * std::abs(sum)) {
      break;
    }
  }
  return static_cast<double>(sum);
}

// Parameters of the trapezoidal rule on the parabola s(u) = mu (1 + iu)^2, u = k h, |k| <= n.
struct Contour {
  double mu = 0.0;
  double h = 0.0;
  int n = std::numeric_limits<int>::max();  // max() marks an unusable region
};

// The region phi_lo < mu < phi_hi between the origin (phi_lo = 0, singularity of strength p:
// F ~ s^(alpha - beta) there) and a simple pole (strength 1) at phi_hi. The region is narrowed
// to [phi_lo', phi_hi'] so that the error amplification f caused by the singularities stays
// bounded, the tolerance is lowered by f, and mu, h, n balance the discretisation error against
// the truncation error, with phi_hi' capped so that exp(mu) eps stays below the tolerance.
Contour BoundedRegion(double phi_hi, double p, double log_tol) {
  constexpr double kWiden = 1.01;
  const double f_max = std::exp(log_tol - kLogEps);
  const double b = std::min(std::sqrt(phi_hi), 2.0 * std::sqrt(log_tol - kLogEps));
  if (!(b > 0.0)) return {};
  double a_bar = 0.0;  // sqrt of the narrowed ends
  double b_bar = 0.0;
  double f_bar = 0.0;
  if (p < 1e-14) {
    // Only the pole amplifies the error: move the right end away from it.
    const double f_min = kWiden;
    if (f_min >= f_max) return {};
    f_bar = f_min + f_min / f_max * (f_max - f_min);
    const double fq = 1.0 / f_bar;
    b_bar = 2.0 * b / (2.0 + fq);
  } else {
    // Both ends amplify: move both, weighted by the truncation-error ratio w.
    double f_min = kWiden * b / std::pow(b, std::max(p, 1.0));
    if (f_min >= f_max) return {};
    f_min = std::max(f_min, 1.5);
    f_bar = f_min + f_min / f_max * (f_max - f_min);
    const double fp = std::pow(f_bar, -1.0 / p);
    const double fq = 1.0 / f_bar;
    const double w = -b * b / log_tol;
    const double den = 2.0 + w - (1.0 + w) * fp + fq;
    a_bar = fp * b / den;
    b_bar = (2.0 + w - (1.0 + w) * fp) * b / den;
  }
  if (!(b_bar > a_bar)) return {};
  log_tol -= std::log(f_bar);
  const double w = -b_bar * b_bar / log_tol;
  const double sq_mu = ((1.0 + w) * a_bar + b_bar) / (2.0 + w);
  Contour c;
  c.mu = sq_mu * sq_mu;
  c.h = -2.0 * kPi / log_tol * (b_bar - a_bar) / ((1.0 + w) * a_bar + b_bar);
  const double n = std::ceil(std::sqrt(1.0 - log_tol / c.mu) / c.h);
  if (!(n < kMaxNodes * 100.0)) return {};
  c.n = static_cast<int>(n);
  return c;
}

// The region mu > phi_lo right of every singularity; the rightmost one has strength p (the
// origin, p = max(0, 2 (beta - alpha - 1)), or a simple pole, p = 1). First the optimal
// parabola for an effective left end phi_bar > phi_lo (moved right until the amplification
// (distance)^-p lies in (1, 10)); if its mu makes the round-off exp(mu) eps exceed the
// tolerance, mu is fixed at that limit and h, n are recomputed for it.
Contour UnboundedRegion(double phi_lo, double p, double log_tol) {
  const double a = std::sqrt(phi_lo);
  double phi_bar = phi_lo > 0.0 ? 1.01 * phi_lo : 0.01;
  double a_bar = std::sqrt(phi_bar);
  const double f_target = 5.0;
  double n = 0.0;
  double big_a = 0.0;
  double sq_mu = 0.0;
  for (int iter = 0; iter < 100; ++iter) {
    const double r = log_tol / phi_bar;
    n = std::ceil(phi_bar / kPi * (1.0 - 1.5 * r + std::sqrt(1.0 - 2.0 * r)));
    big_a = kPi * n / phi_bar;
    sq_mu = a_bar * std::abs(4.0 - big_a) / std::abs(7.0 - std::sqrt(1.0 + 12.0 * big_a));
    if (p < 1e-14) break;
    const double f_bar = std::pow((a_bar - a) / sq_mu, -p);
    if (f_bar > 1.0 && f_bar < 10.0) break;
    a_bar = std::pow(f_target, -1.0 / p) * sq_mu + a;
    phi_bar = a_bar * a_bar;
  }
  Contour c;
  c.mu = sq_mu * sq_mu;
  c.h = (-3.0 * big_a - 2.0 + 2.0 * std::sqrt(1.0 + 12.0 * big_a)) / (4.0 - big_a) / n;
  const double threshold = log_tol - kLogEps;
  if (c.mu > threshold) {
    const double q = p < 1e-14 ? 0.0 : std::pow(f_target, -1.0 / p) * std::sqrt(c.mu);
    phi_bar = (q + a) * (q + a);
    if (!(phi_bar < threshold)) return {};
    // Truncate where mu (1 - u^2) = log_tol; space the nodes for the singularity at phi_bar.
    const double u_max = std::sqrt(kLogEps / (kLogEps - log_tol));
    const double u_sing = std::sqrt(-phi_bar / kLogEps);
    c.mu = threshold;
    n = std::ceil(u_max * log_tol / (2.0 * kPi * (u_sing * u_max - 1.0)));
    c.h = u_max / n;
  }
  if (!(n > 0.0 && n < kMaxNodes * 100.0) || !(c.h > 0.0)) return {};
  c.n = static_cast<int>(n);
  return c;
}

// (1 / 2 pi i) * integral of exp(s) F(s) ds over the parabola, F(s) = s^(alpha-beta) /
// (s^alpha - z). For real z, F(conj s) = conj F(s), so the terms at -u are minus the conjugates
// of those at u and the sum reduces to imaginary parts over u >= 0. The truncation point n h
// assumes |F| bounded; for beta < 0 (F grows like |s|^-beta) terms past n may still count, so
// the sum goes on until they are negligible.
double ContourIntegral(double alpha, double alpha_minus_beta, double z, const Contour& c) {
  double sum = 0.0;
  for (int k = 0; k <= 4 * c.n; ++k) {
    const double u = k * c.h;
    const Complex s(c.mu * (1.0 - u * u), 2.0 * c.mu * u);
    const Complex ds(-2.0 * c.mu * u, 2.0 * c.mu);
    const Complex log_s = std::log(s);
    const Complex term =
        std::exp(s + alpha_minus_beta * log_s) / (std::exp(alpha * log_s) - z) * ds;
    sum += (k == 0 ? 1.0 : 2.0) * term.imag();
    if (k >= c.n && std::abs(term) <= 0.05 * kEps * std::abs(sum)) break;
  }
  return c.h * sum / (2.0 * kPi);
}

// E_{alpha,beta}(z) for any real beta (beta <= 0 included), z != 0; the exponents alpha - beta
// and 1 - beta are passed in, computed without cancellation error by the caller.
double OptimalParabolicContour(double alpha, double alpha_minus_beta, double one_minus_beta,
                               double z) {
  // The pole of F on the principal sheet that some parabola can leave to its right (the
  // conjugate pole for z < 0 is implied); poles on the negative real axis have phi = 0 and are
  // enclosed by every parabola. Kept in long double: for large |z| its imaginary part is the
  // phase of the residue exp(s).
  std::complex<long double> pole;
  double phi_pole = 0.0;
  bool has_pole = false;
  if (z > 0.0) {
    pole = std::pow(static_cast<long double>(z), 1.0L / alpha);
    phi_pole = static_cast<double>(pole.real());
    has_pole = true;
  } else if (alpha > 1.0) {
    const long double r = std::pow(-static_cast<long double>(z), 1.0L / alpha);
    const long double theta = std::numbers::pi_v<long double> / alpha;
    pole = std::polar(r, theta);
    const long double c = std::cos(0.5L * theta);
    phi_pole = static_cast<double>(r * c * c);  // (Re s + |s|) / 2 without cancellation
    has_pole = phi_pole > 1e-15;
  }
  const double p_origin = std::max(0.0, -2.0 * (alpha_minus_beta + 1.0));

  double log_tol = kLogTolerance;
  Contour best;
  bool bounded = false;
  for (;;) {
    best = Contour{};
    bounded = false;
    const double left = has_pole ? phi_pole : 0.0;
    if (left < log_tol - kLogEps) best = UnboundedRegion(left, has_pole ? 1.0 : p_origin, log_tol);
    if (has_pole) {
      const Contour c = BoundedRegion(phi_pole, p_origin, log_tol);
      if (c.n < best.n) {
        best = c;
        bounded = true;
      }
    }
    if (best.n <= kMaxNodes || log_tol > std::log(1e-8)) break;
    log_tol += std::log(10.0);
  }
  if (best.n == std::numeric_limits<int>::max()) {
    throw std::runtime_error(
        fmt::format("MittagLeffler: no contour found for alpha = {}, beta = {}, z = {}", alpha,
                    1.0 - one_minus_beta, z));
  }

  double value = ContourIntegral(alpha, alpha_minus_beta, z, best);
  if (bounded) {
    // The pole (and for z < 0 its conjugate) lies right of the parabola: add its residue
    // (1 / alpha) s^(1 - beta) exp(s).
    const std::complex<long double> residue =
        std::exp(pole + static_cast<long double>(one_minus_beta) * std::log(pole)) /
        static_cast<long double>(alpha);
    value += static_cast<double>(z > 0.0 ? residue.real() : 2.0L * residue.real());
  }
  return value;
}

}  // namespace

double MittagLeffler(double alpha, double beta, double z) {
  if (!(alpha > 0.0 && alpha <= 2.0)) {
    throw std::invalid_argument(fmt::format("MittagLeffler: alpha = {} is outside (0, 2]", alpha));
  }
  const double max_beta = std::min(kMaxBeta, alpha + kContourMaxBetaShift + kMaxBetaSteps * alpha);
  if (!(beta > 0.0 && beta <= max_beta)) {
    throw std::invalid_argument(
        max_beta == kMaxBeta
            ? fmt::format("MittagLeffler: beta = {} is outside (0, {}]", beta, kMaxBeta)
            : fmt::format("MittagLeffler: beta = {} is outside (0, {}], the range for alpha = {}",
                          beta, max_beta, alpha));
  }
  if (!std::isfinite(z)) {
    throw std::invalid_argument(fmt::format("MittagLeffler: z = {} is not a finite real", z));
  }
  if (z == 0.0) return static_cast<double>(ReciprocalGamma(beta));
  if (alpha == 1.0 && beta == 1.0) return std::exp(z);
  // Ratio of the first two series terms; the later ratios are smaller. Up to 0.9 the series
  // is cheap and cancels little; up to 0.99 it is still accurate (in long double, and for z > 0
  // without any cancellation), taken where the contour would need the recurrence or, for
  // z > 0, cancels in proportion to 1/Gamma(beta) (beta near 0).
  const double ratio = std::abs(z) * std::exp(std::lgamma(beta) - std::lgamma(beta + alpha));
  const bool large_beta = beta > alpha + kContourMaxBetaShift;
  if (std::abs(z) <= 0.5 || ratio <= (large_beta || z > 0.0 ? 0.99 : 0.9)) {
    return std::abs(z) <= 1.0 ? PowerSeries<double>(alpha, beta, z)
                              : PowerSeries<long double>(alpha, beta, z);
  }

  if (z > 0.0) {
    // E ~ (1 / alpha) r^(1 - beta) exp(r), r = z^(1/alpha): past the double range, say so.
    const double log_r = std::log(z) / alpha;
    if (std::exp(log_r) + (1.0 - beta) * log_r - std::log(alpha) > 710.0) {
      return std::numeric_limits<double>::infinity();
    }
  }

  // E_{a,b}(z) = 1/Gamma(b) + z E_{a,b+a}(z), applied K times:
  //   E_{a,b}(z) = -sum_{k=1}^{K} z^-k / Gamma(b - a k) + z^-K E_{a,b-aK}(z).
  // For z < 0 this takes the K leading terms of the asymptotic expansion out of the contour
  // integral, whose round-off (~eps/|z| in absolute terms) would otherwise swamp values far
  // below 1/|z| (beta near alpha, alpha near 1 with beta near 0, ...); K grows while the terms
  // still decrease fast, (1 + a (k + 1))^a <= |z| / 2. For beta > alpha + 4, K is at least
  // what brings the contour's origin singularity s^(a-b) down to the strength its parameters
  // handle. Raising b is stable here: the series was not taken, so |z| > 0.9 Gamma(b + a) /
  // Gamma(b) for every b on the way and each step divides the error by about that ratio.
  int steps = 0;
  if (large_beta) {
    steps = static_cast<int>(std::ceil((beta - alpha - kContourMaxBetaShift) / alpha));
  }
  if (z < 0.0) {
    int k = 1;
    while (k < kMaxAsymptoticSteps && std::pow(1.0 + alpha * (k + 1), alpha) <= -z / 2.0) ++k;
    steps = std::max(steps, k);
  }
  // The shifted parameters beta - k alpha are formed in long double: rounding them to double
  // would move the poles of 1/Gamma, near which the result is sensitive to beta.
  const long double a = alpha;
  const long double b = beta;
  const long double b0 = b - steps * a;
  long double value = OptimalParabolicContour(alpha, static_cast<double>(a - b0),
                                              static_cast<double>(1.0L - b0), z);
  for (int k = steps; k >= 1; --k) value = (value - ReciprocalGamma(b - k * a)) / z;
  return static_cast<double>(value);
}

}  // namespace fotune::fde
