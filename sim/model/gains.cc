#include "sim/model/gains.h"

#include <fmt/format.h>

#include <cmath>

#include "util/validation.h"

namespace fotune::model {

const std::vector<GainField>& GainFields() {
  using S = GainSize;
  static const std::vector<GainField> fields = {
      {"c", &GainSet::c, nullptr, S::kOrder, true, false},
      {"a", &GainSet::a, nullptr, S::kOrder, true, false},
      {"r", &GainSet::r, nullptr, S::kOrder, false, false},
      {"zeta", &GainSet::zeta, nullptr, S::kOrderMinusOne, true, false},
      {"zeta1", &GainSet::zeta1, nullptr, S::kOrderMinusOne, true, false},
      {"zetab1", &GainSet::zetab1, nullptr, S::kOrderMinusOne, true, false},
      {"eta", &GainSet::eta, nullptr, S::kOrder, true, false},
      {"etab", &GainSet::etab, nullptr, S::kOrder, true, false},
      {"b01", nullptr, &GainSet::b01, S::kScalar, true, false},
      {"b02", nullptr, &GainSet::b02, S::kScalar, true, false},
      {"b1", &GainSet::b1, nullptr, S::kOrder, true, false},
      {"b2", &GainSet::b2, nullptr, S::kOrder, true, false},
      {"b3", &GainSet::b3, nullptr, S::kOrder, true, false},
      {"b4", &GainSet::b4, nullptr, S::kOrder, true, false},
      {"b15", nullptr, &GainSet::b15, S::kScalar, true, false},
      {"b16", nullptr, &GainSet::b16, S::kScalar, true, false},
      {"omega", nullptr, &GainSet::omega, S::kScalar, true, true},
  };
  return fields;
}

const GainField* FindGainField(const std::string& name) {
  for (const GainField& f : GainFields()) {
    if (name == f.name) return &f;
  }
  return nullptr;
}

// docs/model.md 5: the paper's parameters; omega = 0.1 and Q = I are docs/model.md's defaults.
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
                 util::Problems& out) {
  if (v.size() != size) {
    out.Add(fmt::format("gains.{}", name),
            fmt::format("has {} entries, must have {}", v.size(), size));
    return;
  }
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      out.Add(fmt::format("gains.{}[{}]", name, i), fmt::format("must be finite, got {}", v[i]));
    } else if (positive && !(v[i] > 0.0)) {
      out.Add(fmt::format("gains.{}[{}]", name, i), fmt::format("must be > 0, got {}", v[i]));
    }
  }
}

void CheckScalar(double v, const char* name, util::Problems& out) {
  if (!std::isfinite(v) || !(v > 0.0)) {
    out.Add(fmt::format("gains.{}", name), fmt::format("must be finite and > 0, got {}", v));
  }
}

}  // namespace

util::Problems Validate(const GainSet& g, int n) {
  util::Problems out;
  if (n < 2) {
    out.Add("gains", fmt::format("plant order n = {} must be >= 2", n));
    return out;
  }
  for (const GainField& f : GainFields()) {
    if (f.vector != nullptr) {
      CheckVector(g.*(f.vector), f.name, static_cast<size_t>(f.Size(n)), f.positive, out);
    } else {
      CheckScalar(g.*(f.scalar), f.name, out);
    }
  }
  if (g.Q.size() != 0) {
    if (g.Q.rows() != n || g.Q.cols() != n) {
      out.Add("gains.Q", fmt::format("is {}x{}, must be {}x{}", g.Q.rows(), g.Q.cols(), n, n));
    } else if (!g.Q.allFinite()) {
      out.Add("gains.Q", "must be finite");
    } else if ((g.Q - g.Q.transpose()).cwiseAbs().maxCoeff() > 1e-12 * (1.0 + g.Q.norm())) {
      out.Add("gains.Q", "must be symmetric");
    } else if (Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(g.Q).eigenvalues().minCoeff() <= 0) {
      out.Add("gains.Q", "must be positive definite");
    }
  }
  if (g.fuzzy.centres.empty()) out.Add("gains.fuzzy.centres", "must have at least one rule");
  for (size_t l = 0; l < g.fuzzy.centres.size(); ++l) {
    if (!std::isfinite(g.fuzzy.centres[l])) {
      out.Add(fmt::format("gains.fuzzy.centres[{}]", l), "must be finite");
    }
  }
  if (!std::isfinite(g.fuzzy.width) || !(g.fuzzy.width > 0.0)) {
    out.Add("gains.fuzzy.width", fmt::format("must be finite and > 0, got {}", g.fuzzy.width));
  }
  return out;
}

}  // namespace fotune::model
