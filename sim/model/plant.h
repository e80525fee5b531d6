// Strict-feedback plants (MODEL.md 1):
//   D^a x_i = x_{i+1} + f_i(x_1..x_i) + d_i(t),  i < n;   D^a x_n = u + f_n(x) + d_n(t);  y = x_1.
// A Plant holds f and d: either the built-in FO Chua-Hartley nonlinearity (n = 3) or user
// expressions parsed by muparser (variables x1..xn in f_i, restricted to x1..xi; t in d_i).
//
// Thread safety: Nonlinearities() and Disturbances() reuse the parsers' variable slots, so one
// Plant is used by one thread at a time. Copies are independent (expressions are re-parsed).
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace fotune::model {

// d_i(t) = amplitude sin(frequency t + phase) + offset, or an expression of t.
struct DisturbanceTerm {
  double amplitude = 0.0;
  double frequency_rad_s = 0.0;
  double phase_rad = 0.0;
  double offset = 0.0;
  std::string expression;  // when not empty, used instead of the sinusoid
};

class Plant {
 public:
  // f_1 = p0 (x1 - x1^3), f_2 = p1 x1 - p2 x2, f_3 = -p3 x2 with the paper's (46)
  // p = (10/7, 10, 1, 100/7) unless given.
  static Plant ChuaHartley(std::vector<DisturbanceTerm> disturbances,
                           std::vector<double> parameters = {});
  // f[i] is an expression of x1..x(i+1). Throws std::invalid_argument naming `path`.f[i] or
  // `path`.d[i] for a parse error or a variable outside the strict-feedback pattern.
  static Plant FromExpressions(std::vector<std::string> f,
                               std::vector<DisturbanceTerm> disturbances,
                               const std::string& path = "case.plant");

  Plant(const Plant& other);
  Plant& operator=(const Plant& other);
  Plant(Plant&&) noexcept;
  Plant& operator=(Plant&&) noexcept;
  ~Plant();

  int order() const { return order_; }
  bool is_builtin() const { return f_expressions_.empty(); }
  const std::vector<double>& parameters() const { return parameters_; }
  const std::vector<std::string>& f_expressions() const { return f_expressions_; }
  const std::vector<DisturbanceTerm>& disturbances() const { return disturbances_; }
  std::vector<DisturbanceTerm>& mutable_disturbances() { return disturbances_; }

  // f_i(x_1..x_i) for i = 1..n into f[0..n).
  void Nonlinearities(const double* x, double* f) const;
  // d_i(t) into d[0..n).
  void Disturbances(double t, double* d) const;

 private:
  struct Expressions;
  Plant() = default;
  void Compile(const std::string& path);

  int order_ = 0;
  std::vector<double> parameters_;
  std::vector<std::string> f_expressions_;
  std::vector<DisturbanceTerm> disturbances_;
  std::string path_ = "case.plant";
  std::unique_ptr<Expressions> compiled_;
};

}  // namespace fotune::model
