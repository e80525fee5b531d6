#include "sim/model/gains.h"

#include <fmt/format.h>

#include <cmath>

namespace fotune::model {

GainSet PaperGains() {
  GainSet g;
  g.c = {2.0, 2.0, 2.0};
  g.a = {1.0, 2.0, 2.0};
  g.r = {5.0, 30.0, 60.0};
  g.zeta = {1.0 / 15.0, 1.0 / 15.0};
  g.zeta1 = {1.0, 1.0};
  g.zetab1 = {1.0, 1.0};
  g.eta = {0.001, 0.001, 0.001};
  g.etab = {1.0, 1.0, 1.0};
  g.b01 = 20.0;
  g.b02 = 0.25;
  g.b1 = {20.0, 20.0, 20.0};
  g.b2 = {1.0 / 6.0, 1.0 / 6.0, 1.0 / 6.0};
  g.b3 = {1.0 / 20.0, 1.0 / 20.0, 1.0 / 20.0};
  g.b4 = {10.0, 1.0, 1.0};
  g.b15 = 3.0;
  g.b16 = 2.0;
  g.omega = 0.1;
  g.Q = Eigen::MatrixXd::Identity(3, 3);
  return g;
}

namespace {

void CheckVector(const std::vector<double>& v, const char* name, size_t size, bool positive,
                 std::string& out) {
  if (v.size() != size) {
    out += fmt::format("gains.{}: has {} entries, must have {}\n", name, v.size(), size);
    return;
  }
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      out += fmt::format("gains.{}[{}]: must be finite, got {}\n", name, i, v[i]);
    } else if (positive && !(v[i] > 0.0)) {
      out += fmt::format("gains.{}[{}]: must be > 0, got {}\n", name, i, v[i]);
    }
  }
}

void CheckScalar(double v, const char* name, std::string& out) {
  if (!std::isfinite(v) || !(v > 0.0)) {
    out += fmt::format("gains.{}: must be finite and > 0, got {}\n", name, v);
  }
}

}  // namespace

std::string Validate(const GainSet& g, int n) {
  std::string out;
  if (n < 2) return fmt::format("gains: plant order n = {} must be >= 2\n", n);
  const size_t nn = static_cast<size_t>(n);
  CheckVector(g.c, "c", nn, true, out);
  CheckVector(g.a, "a", nn, true, out);
  CheckVector(g.r, "r", nn, false, out);
  CheckVector(g.zeta, "zeta", nn - 1, true, out);
  CheckVector(g.zeta1, "zeta1", nn - 1, true, out);
  CheckVector(g.zetab1, "zetab1", nn - 1, true, out);
  CheckVector(g.eta, "eta", nn, true, out);
  CheckVector(g.etab, "etab", nn, true, out);
  CheckScalar(g.b01, "b01", out);
  CheckScalar(g.b02, "b02", out);
  CheckVector(g.b1, "b1", nn, true, out);
  CheckVector(g.b2, "b2", nn, true, out);
  CheckVector(g.b3, "b3", nn, true, out);
  CheckVector(g.b4, "b4", nn, true, out);
  CheckScalar(g.b15, "b15", out);
  CheckScalar(g.b16, "b16", out);
  CheckScalar(g.omega, "omega", out);
  if (g.Q.size() != 0) {
    if (g.Q.rows() != n || g.Q.cols() != n) {
      out += fmt::format("gains.Q: is {}x{}, must be {}x{}\n", g.Q.rows(), g.Q.cols(), n, n);
    } else if (!g.Q.allFinite()) {
      out += "gains.Q: must be finite\n";
    } else if ((g.Q - g.Q.transpose()).cwiseAbs().maxCoeff() > 1e-12 * (1.0 + g.Q.norm())) {
      out += "gains.Q: must be symmetric\n";
    } else if (Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(g.Q).eigenvalues().minCoeff() <= 0) {
      out += "gains.Q: must be positive definite\n";
    }
  }
  if (g.fuzzy.centres.empty()) out += "gains.fuzzy.centres: must have at least one rule\n";
  for (size_t l = 0; l < g.fuzzy.centres.size(); ++l) {
    if (!std::isfinite(g.fuzzy.centres[l])) {
      out += fmt::format("gains.fuzzy.centres[{}]: must be finite\n", l);
    }
  }
  if (!std::isfinite(g.fuzzy.width) || !(g.fuzzy.width > 0.0)) {
    out += fmt::format("gains.fuzzy.width: must be finite and > 0, got {}\n", g.fuzzy.width);
  }
  return out;
}

}  // namespace fotune::model
