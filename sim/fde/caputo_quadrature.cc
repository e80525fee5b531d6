#include "sim/fde/caputo_quadrature.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>

namespace fotune::fde {

GaussRule GaussJacobi01(int n, double beta) {
  if (n < 1 || !(beta > -1.0)) {
    throw std::invalid_argument(
        fmt::format("GaussJacobi01: n = {} must be >= 1 and beta = {} > -1", n, beta));
  }
  // Jacobi polynomials P^(0, beta) on [-1, 1], weight (1 + x)^beta; u = (1 + x) / 2.
  const double ab = beta;  // alpha + beta with alpha = 0
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < n; ++k) {
    const double s = 2.0 * k + ab;
    J(k, k) = (k == 0) ? (beta - 0.0) / (ab + 2.0) : (beta * beta) / (s * (s + 2.0));
    if (k + 1 < n) {
      const double m = k + 1.0, q = 2.0 * m + ab;
      const double b =
          std::sqrt(4.0 * m * m * (m + beta) * (m + ab) / (q * q * (q + 1.0) * (q - 1.0)));
      J(k, k + 1) = J(k + 1, k) = b;
    }
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(J);
  // mu0 = int_{-1}^{1} (1 + x)^beta dx = 2^(beta + 1) / (beta + 1); on [0, 1] divided by
  // 2^(beta + 1): 1 / (beta + 1).
  const double mu0 = 1.0 / (beta + 1.0);
  GaussRule rule;
  for (int j = 0; j < n; ++j) {
    rule.nodes.push_back((1.0 + eig.eigenvalues()[j]) / 2.0);
    const double v = eig.eigenvectors()(0, j);
    rule.weights.push_back(mu0 * v * v);
  }
  return rule;
}

std::vector<double> CaputoDerivativeOnGrid(const std::function<double(double)>& dy, double alpha,
                                           double h, int num_steps, double panel) {
  if (!(alpha > 0.0 && alpha <= 1.0) || !(h > 0.0) || !std::isfinite(h) || num_steps < 1 ||
      !(panel > 0.0)) {
    throw std::invalid_argument(fmt::format(
        "CaputoDerivativeOnGrid: alpha = {} must be in (0, 1], h = {} and panel = {} > 0, "
        "num_steps = {} >= 1",
        alpha, h, panel, num_steps));
  }
  std::vector<double> out(static_cast<size_t>(num_steps) + 1);
  if (alpha == 1.0) {
    for (int n = 0; n <= num_steps; ++n) out[static_cast<size_t>(n)] = dy(n * h);
    return out;
  }
  const GaussRule legendre = GaussJacobi01(20, 0.0), jacobi = GaussJacobi01(24, -alpha);
  const double T = num_steps * h;
  const int panels = static_cast<int>(std::floor(T / panel)) + 1;
  // y' at every Gauss-Legendre node of the fixed panels [k panel, (k+1) panel].
  std::vector<double> s_far, dy_far;
  for (int k = 0; k < panels; ++k) {
    for (size_t j = 0; j < legendre.nodes.size(); ++j) {
      const double s = (k + legendre.nodes[j]) * panel;
      s_far.push_back(s);
      dy_far.push_back(s <= T ? dy(s) : 0.0);
    }
  }
  const size_t per_panel = legendre.nodes.size();
  const double gamma = std::tgamma(1.0 - alpha);
  out[0] = 0.0;
  for (int n = 1; n <= num_steps; ++n) {
    const double t = n * h;
    int m = static_cast<int>(std::floor(t / panel));
    if (m >= 1 && t - m * panel < panel / 2) --m;
    const double start = m * panel, L = t - start;
    double far = 0.0;
    for (size_t i = 0; i < static_cast<size_t>(m) * per_panel; ++i) {
      far += legendre.weights[i % per_panel] * std::pow(t - s_far[i], -alpha) * dy_far[i];
    }
    far *= panel;
    double near = 0.0;
    for (size_t j = 0; j < jacobi.nodes.size(); ++j) {
      near += jacobi.weights[j] * dy(t - L * jacobi.nodes[j]);
    }
    near *= std::pow(L, 1.0 - alpha);
    out[static_cast<size_t>(n)] = (far + near) / gamma;
  }
  return out;
}

}  // namespace fotune::fde
