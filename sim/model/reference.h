// The reference y_d(t) = A cos(w t + p) + offset and its fractional derivative (docs/model.md 4).
#pragma once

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

  double Value(double t) const;
  // D^alpha y_d(t), 0 < alpha <= 1. The Caputo form uses
  //   D^a cos(w t) = -w^2 t^(2-a) E_{2,3-a}(-w^2 t^2),  D^a sin(w t) = w t^(1-a) E_{2,2-a}(-w^2
  //   t^2).
  // At t <= 0 the Caputo form is its t -> 0+ limit: 0 for alpha < 1, -A w sin(p) at alpha = 1.
  double FractionalDerivative(double t, double alpha) const;
};

}  // namespace fotune::model
