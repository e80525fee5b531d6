#include "sim/fde/weights.h"

#include <cmath>

namespace fotune::fde {

std::vector<double> RectangleWeights(double alpha, int count) {
  std::vector<double> b(static_cast<size_t>(count));
  const double scale = 1.0 / std::tgamma(alpha + 1.0);
  for (int k = 0; k < count; ++k) {
    const double raw = k == 0 ? 1.0 : std::pow(k, alpha) * std::expm1(alpha * std::log1p(1.0 / k));
    b[static_cast<size_t>(k)] = raw * scale;
  }
  return b;
}

namespace {

// (1+x)^p + (1-x)^p - 2 = 2 sum_{m>=1} C(p, 2m) x^(2m), for 0 < x <= 1/2.
double SymmetricSecondDifference(double p, double x) {
  double binom = 1.0;  // C(p, j)
  double xj = 1.0;
  double sum = 0.0;
  for (int j = 1; j < 400; ++j) {
    binom *= (p - (j - 1)) / j;
    xj *= x;
    if (j % 2 == 1) continue;
    const double term = binom * xj;
    sum += term;
    if (std::abs(term) <= 1e-18 * std::abs(sum)) break;
  }
  return 2.0 * sum;
}

// (1-x)^p - 1 + p x = sum_{m>=2} C(p, m) (-x)^m, for 0 < x <= 1/2 (terms all >= 0 for 1 < p <= 2).
double StartRemainder(double p, double x) {
  double binom = p;  // C(p, 1)
  double xj = -x;
  double sum = 0.0;
  for (int j = 2; j < 400; ++j) {
    binom *= (p - (j - 1)) / j;
    xj *= -x;
    const double term = binom * xj;
    sum += term;
    if (std::abs(term) <= 1e-18 * std::abs(sum)) break;
  }
  return sum;
}

}  // namespace

std::vector<double> TrapezoidalWeights(double alpha, int count) {
  std::vector<double> a(static_cast<size_t>(count));
  const double p = alpha + 1.0;
  const double scale = 1.0 / std::tgamma(alpha + 2.0);
  for (int k = 0; k < count; ++k) {
    double raw;
    if (k == 0) {
      raw = 1.0;
    } else if (k == 1) {
      raw = 2.0 * std::expm1(alpha * std::log(2.0));  // 2^p - 2
    } else {
      raw = std::pow(k, p) * SymmetricSecondDifference(p, 1.0 / k);
    }
    a[static_cast<size_t>(k)] = raw * scale;
  }
  return a;
}

std::vector<double> TrapezoidalStartWeights(double alpha, int count) {
  std::vector<double> at(static_cast<size_t>(count));
  const double p = alpha + 1.0;
  const double scale = 1.0 / std::tgamma(alpha + 2.0);
  for (int n = 0; n < count; ++n) {
    double raw;
    if (n == 0) {
      raw = 0.0;
    } else if (n == 1) {
      raw = alpha;  // (0)^p - 1^a (1 - a - 1)
    } else {
      raw = std::pow(n, p) * StartRemainder(p, 1.0 / n);
    }
    at[static_cast<size_t>(n)] = raw * scale;
  }
  return at;
}

}  // namespace fotune::fde
