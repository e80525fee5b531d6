// A reference y_d(t) given as an expression (muparser, variable t), with its Caputo derivative
// D^a y_d tabulated on the solver grid once per (alpha, h, N) (sim/fde/caputo_quadrature.h) and
// shared by every copy of the loop (docs/model.md 4).
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

namespace fotune::model {

// y_d and D^a y_d at t_n = n h, n = 0..N.
struct ReferenceTable {
  double h = 0.0;
  std::vector<double> value, derivative;
};

class ExpressionReference {
 public:
  // Compiles `text` (variable t, muparser's functions and constants). Throws
  // std::invalid_argument "<path>: ..." naming an unknown variable or function.
  ExpressionReference(std::string text, std::string path);
  ~ExpressionReference();
  ExpressionReference(const ExpressionReference&) = delete;
  ExpressionReference& operator=(const ExpressionReference&) = delete;

  const std::string& text() const { return text_; }
  // y_d(t), evaluated directly (thread-safe).
  double Value(double t) const;
  // y_d'(t) by a sixth-order central difference (fourth-order one-sided where y_d is not finite
  // left of t).
  double Slope(double t) const;
  // The table on t_n = n h, n = 0..N for order alpha, computed on first use and kept. Throws
  // std::invalid_argument "<path>: ..." with the time when y_d or y_d' is not finite on [0, N h],
  // or when y_d jumps (a step between two grid points that its slope does not explain, more than
  // 2 h max|y_d'|): the Caputo derivative needs a continuous reference with a finite derivative.
  std::shared_ptr<const ReferenceTable> Table(double alpha, double h, int N) const;

 private:
  struct Compiled;
  std::string text_, path_;
  std::unique_ptr<Compiled> compiled_;
  mutable std::mutex mutex_;
  mutable std::map<std::tuple<double, double, int>, std::shared_ptr<const ReferenceTable>> tables_;
};

}  // namespace fotune::model
