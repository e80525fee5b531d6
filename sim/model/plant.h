// Strict-feedback plants (docs/model.md 1):
//   D^a x_i = x_{i+1} + f_i(x_1..x_i) + d_i(t),  i < n;   D^a x_n = u + f_n(x) + d_n(t);  y = x_1,
// with one order a for every state, or one order a_i per state (orders()).
// A Plant holds f and d: either the built-in FO Chua-Hartley nonlinearity (n = 3) or user
// expressions parsed by muparser (variables x1..xn in f_i, restricted to x1..xi; t in d_i; and
// the plant's named parameters in both, e.g. "-k*x1" with parameter k).
//
// Thread safety: Nonlinearities() and Disturbances() reuse the parsers' variable slots, so one
// Plant is used by one thread at a time. Copies are independent (expressions are re-parsed).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "sim/model/actuator.h"

namespace fotune::model {

// d_i(t) = amplitude sin(frequency t + phase) + offset, or amplitude * expression(t).
struct DisturbanceTerm {
  double amplitude = 1.0;
  double frequency_rad_s = 0.0;
  double phase_rad = 0.0;
  double offset = 0.0;
  std::string expression;  // when not empty: d_i = amplitude * expression (frequency, phase and
                           // offset unused)

  bool is_expression() const { return !expression.empty(); }
};

// A named plant parameter of an expression plant: a muparser variable of f and d.
struct PlantParameter {
  std::string name;  // [A-Za-z_][A-Za-z0-9_]*, not t, x<digits>, a muparser function or constant
  double value = 0.0;
};

class Plant {
 public:
  // f_1 = p0 (x1 - x1^3), f_2 = p1 x1 - p2 x2, f_3 = -p3 x2 with the paper's (46)
  // p = (10/7, 10, 1, 100/7) unless given.
  static Plant ChuaHartley(std::vector<DisturbanceTerm> disturbances,
                           std::vector<double> parameters = {});
  // f[i] is an expression of x1..x(i+1) and of the parameters. Throws std::invalid_argument
  // naming `path`.f[i], case.disturbances[i] or `path`.parameters.NAME for a parse error, a
  // variable outside the strict-feedback pattern, a bad parameter name or a parameter that no
  // expression uses.
  static Plant FromExpressions(std::vector<std::string> f,
                               std::vector<DisturbanceTerm> disturbances,
                               std::vector<PlantParameter> parameters = {},
                               const std::string& path = "case.plant");

  Plant(const Plant& other);
  Plant& operator=(const Plant& other);
  Plant(Plant&&) noexcept;
  Plant& operator=(Plant&&) noexcept;
  ~Plant();

  int order() const { return order_; }
  bool is_builtin() const { return f_expressions_.empty(); }
  // The built-in plant's p0..p3, or the expression plant's parameter values (in the order of
  // parameter_names(); empty when it declares none).
  const std::vector<double>& parameters() const { return parameters_; }
  // The expression plant's parameter names (empty for the built-in plant).
  const std::vector<std::string>& parameter_names() const { return parameter_names_; }
  // Replaces the parameter values (same count as parameters(); throws std::invalid_argument
  // otherwise). The expressions are not re-parsed.
  void SetParameters(const std::vector<double>& values);
  const std::vector<std::string>& f_expressions() const { return f_expressions_; }
  const std::vector<DisturbanceTerm>& disturbances() const { return disturbances_; }
  std::vector<DisturbanceTerm>& mutable_disturbances() { return disturbances_; }
  // The actuator in front of the plant's input (actuator.h; default: none, u_a = u).
  const Actuator& actuator() const { return actuator_; }
  void set_actuator(const Actuator& actuator) { actuator_ = actuator; }

  // The orders of the states x_1..x_n of a multi-order plant, D^{a_i} x_i = ... (empty: every
  // state has the loop's order alpha, the usual case).
  const std::vector<double>& orders() const { return orders_; }
  // Sets them: n entries in (0, 1], or none. Throws std::invalid_argument naming `path`[i].
  void SetOrders(std::vector<double> orders, const std::string& path = "case.alpha");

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
  std::vector<std::string> parameter_names_;
  std::vector<std::string> f_expressions_;
  std::vector<DisturbanceTerm> disturbances_;
  Actuator actuator_;
  std::vector<double> orders_;
  std::string path_ = "case.plant";
  std::unique_ptr<Expressions> compiled_;
};

}  // namespace fotune::model
