// The reference y_d(t) = A cos(w t + p) + offset, or an expression of t, and its fractional
// derivative (docs/model.md 4).
#pragma once

#include <memory>

#include "sim/model/expression_reference.h"

namespace fotune::model {

enum class ReferenceDerivative {
  kWeyl,    // steady-state form: D^a cos(w t + p) = w^a cos(w t + p + a pi/2) (Remark 7; default)
  kCaputo,  // from t = 0: differs from Weyl by a transient decaying like t^-a / Gamma(1-a)
};

struct Reference {
  double amplitude = 1.0;        // A
  double frequency_rad_s = 2.0;  // w > 0
  double phase_rad = 0.0;        // p
  double offset = 0.0;
  ReferenceDerivative derivative = ReferenceDerivative::kWeyl;
  // An expression reference (the fields above unused; derivative is kCaputo): y_d from the
  // expression, D^a y_d from its table on the solver grid (UseGrid).
  std::shared_ptr<const ExpressionReference> expression;

  // Makes the table of an expression reference for order alpha on t_n = n h, n = 0..N (once per
  // grid, shared); nothing for the cosine form. Throws as ExpressionReference::Table.
  void UseGrid(double alpha, double h, int N) const;

  // y_d(t). An expression reference: from its table on a grid point, else evaluated.
  double Value(double t) const;
  // D^alpha y_d(t), 0 < alpha <= 1. The Caputo form uses
  //   D^a cos(w t) = -w^2 t^(2-a) E_{2,3-a}(-w^2 t^2),  D^a sin(w t) = w t^(1-a) E_{2,2-a}(-w^2
  //   t^2).
  // At t <= 0 the Caputo form is its t -> 0+ limit: 0 for alpha < 1, -A w sin(p) at alpha = 1.
  // An expression reference: from the table of UseGrid at a grid point, linearly interpolated
  // between grid points; at t <= 0 the t -> 0+ limit (0 for alpha < 1, y_d'(0) at 1). Throws
  // std::logic_error for t > 0 without a table of this alpha.
  double FractionalDerivative(double t, double alpha) const;

 private:
  mutable std::shared_ptr<const ReferenceTable> table_;
  mutable double table_alpha_ = 0.0;
};

}  // namespace fotune::model
