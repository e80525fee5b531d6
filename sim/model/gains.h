// The controller's parameters: every constant of docs/model.md section 5, plus omega and Q.
//
// A GainSet is plain data. Vectors indexed by block i = 1..n are stored 0-based
// (c[0] is c_1). Sizes: n for c, a, r, eta, etab, b1..b4; n-1 for zeta, zeta1,
// zetab1 (one filter per virtual control). Use Validate() before use.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

#include "util/validation.h"

namespace fotune::model {

// Gaussian memberships mu_l(z) = exp(-(z - centres[l])^2 / width) (docs/model.md section 3.1).
struct FuzzyOptions {
  std::vector<double> centres = {-2.0, -1.0, 0.0, 1.0, 2.0};  // R = 5 rules
  double width = 4.0;                                         // w > 0
};

struct GainSet {
  std::vector<double> c;       // c_i > 0: virtual-control gains (24)
  std::vector<double> a;       // a_i > 0: disturbance-observer gains, FLS scaling (9), (28)
  std::vector<double> r;       // r_i: observer gains (11); A(r) must be Hurwitz
  std::vector<double> zeta;    // zeta_i > 0, i < n: filter time constants (20)
  std::vector<double> zeta1;   // zeta_i1 > 0, i < n: bound-estimate gain (21)
  std::vector<double> zetab1;  // zetab_i1 > 0, i < n: bound-estimate leakage (21)
  std::vector<double> eta;     // eta_i > 0: weight adaptation rates (26)
  std::vector<double> etab;    // etab_i > 0: weight leakage (26)
  double b01 = 0.0;            // b_01 > 0 (18)
  double b02 = 0.0;            // b_02 > 0 (17)
  std::vector<double> b1;      // b_i1 > 0
  std::vector<double> b2;      // b_i2 > 0
  std::vector<double> b3;      // b_i3 > 0
  std::vector<double> b4;      // b_i4 > 0 (b_14 enters tau_1 and bb_1)
  double b15 = 0.0;            // b_15 > 0
  double b16 = 0.0;            // b_16 > 0
  double omega = 0.1;  // omega > 0: smoothing of the nonlinear filter (docs/model.md default)
  Eigen::MatrixXd Q;   // Q = Q^T > 0 of A^T P + P A = -Q; empty means identity
  FuzzyOptions fuzzy;

  int order() const { return static_cast<int>(c.size()); }
};

// The numeric parameters of a GainSet, one row each: the table that validation, the gain-file
// reader and writer (sim/io/gain_file.h) and the tuning space (tuning/space.h) read, so that
// adding a gain is one row here and one member above. Q and fuzzy are structured and handled
// by their readers.
enum class GainSize {
  kScalar,        // one number
  kOrder,         // n entries, i = 1..n
  kOrderMinusOne  // n - 1 entries, one per virtual control
};
struct GainField {
  const char* name;                      // the gain-file key, "c"
  std::vector<double> GainSet::*vector;  // the member, for vectors (else nullptr)
  double GainSet::*scalar;               // the member, for scalars (else nullptr)
  GainSize size;
  bool positive;  // > 0 required (else any finite value)
  bool optional;  // may be missing from a gain file (omega)
  int Size(int n) const {
    return size == GainSize::kScalar ? 1 : size == GainSize::kOrder ? n : n - 1;
  }
};
// Every numeric gain parameter, in the order of gain files and messages.
const std::vector<GainField>& GainFields();
// The row of `name`, or nullptr.
const GainField* FindGainField(const std::string& name);

// The paper's gains (docs/model.md section 5) for the Chua-Hartley case, n = 3.
GainSet PaperGains();

// Every problem with the gain set, each with its JSON path (for example {"gains.r[2]", "must be
// finite, got nan"}). Empty when the set is valid for order n.
util::Problems Validate(const GainSet& gains, int n);

}  // namespace fotune::model
