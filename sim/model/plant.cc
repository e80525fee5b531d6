#include "sim/model/plant.h"

#include <fmt/format.h>
#include <muParser.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>
#include <stdexcept>

#include "sim/model/expression_names.h"

namespace fotune::model {

struct Plant::Expressions {
  std::vector<double> x;  // variable slots x1..xn
  double t = 0.0;
  std::vector<double> parameters;  // slots of the named parameters
  std::vector<mu::Parser> f;
  std::vector<mu::Parser> d;  // empty parser where the disturbance is a sinusoid
  std::vector<bool> d_is_expression;
};

Plant Plant::ChuaHartley(std::vector<DisturbanceTerm> disturbances,
                         std::vector<double> parameters) {
  Plant p;
  p.order_ = 3;
  p.parameters_ = parameters.empty() ? std::vector<double>{10.0 / 7.0, 10.0, 1.0, 100.0 / 7.0}
                                     : std::move(parameters);
  if (p.parameters_.size() != 4) {
    throw std::invalid_argument("case.plant.parameters: must have 4 entries (p0..p3)");
  }
  if (disturbances.size() != 3) {
    throw std::invalid_argument(
        fmt::format("case.disturbances: has {} entries, must have 3 (n = 3)", disturbances.size()));
  }
  p.disturbances_ = std::move(disturbances);
  p.Compile("case");
  return p;
}

namespace {

bool IsStateName(const std::string& name) {
  return name.size() > 1 && name[0] == 'x' &&
         name.find_first_not_of("0123456789", 1) == std::string::npos;
}

void CheckParameterName(const std::string& name, const std::string& where) {
  const bool identifier = !name.empty() &&
                          (std::isalpha(static_cast<unsigned char>(name[0])) || name[0] == '_') &&
                          name.find_first_not_of(
                              "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                              "0123456789_") == std::string::npos;
  if (!identifier) {
    throw std::invalid_argument(
        fmt::format("{}: '{}' is not a name ([A-Za-z_][A-Za-z0-9_]*)", where, name));
  }
  const mu::Parser builtins;
  if (name == "t" || IsStateName(name) || builtins.GetFunDef().count(name) > 0 ||
      builtins.GetConst().count(name) > 0) {
    throw std::invalid_argument(fmt::format(
        "{}: '{}' is taken (t, x1..xn, muparser's functions and constants)", where, name));
  }
}

}  // namespace

Plant Plant::FromExpressions(std::vector<std::string> f, std::vector<DisturbanceTerm> disturbances,
                             std::vector<PlantParameter> parameters, const std::string& path) {
  Plant p;
  p.order_ = static_cast<int>(f.size());
  if (p.order_ < 2) {
    throw std::invalid_argument(
        fmt::format("{}.f: has {} entries, the order n must be >= 2", path, f.size()));
  }
  if (disturbances.size() != f.size()) {
    throw std::invalid_argument(fmt::format("case.disturbances: has {} entries, must have {} (n)",
                                            disturbances.size(), f.size()));
  }
  for (size_t k = 0; k < parameters.size(); ++k) {
    const std::string where = fmt::format("{}.parameters.{}", path, parameters[k].name);
    CheckParameterName(parameters[k].name, where);
    for (size_t j = 0; j < k; ++j) {
      if (parameters[j].name == parameters[k].name)
        throw std::invalid_argument(where + ": is declared twice");
    }
    if (!std::isfinite(parameters[k].value))
      throw std::invalid_argument(where + ": must be a finite number");
    p.parameter_names_.push_back(parameters[k].name);
    p.parameters_.push_back(parameters[k].value);
  }
  p.f_expressions_ = std::move(f);
  p.disturbances_ = std::move(disturbances);
  p.path_ = path;
  p.Compile(path);
  return p;
}

void Plant::Compile(const std::string& path) {
  auto e = std::make_unique<Expressions>();
  const int n = order_;
  e->x.assign(static_cast<size_t>(n), 0.0);
  e->parameters = parameters_;
  std::set<std::string> used;  // parameter names some expression uses
  auto define_parameters = [&](mu::Parser& parser) {
    for (size_t k = 0; k < parameter_names_.size(); ++k)
      parser.DefineVar(parameter_names_[k], &e->parameters[k]);
  };
  auto is_parameter = [&](const std::string& name) {
    for (const auto& p : parameter_names_) {
      if (p == name) return true;
    }
    return false;
  };
  e->f.resize(f_expressions_.size());
  for (size_t i = 0; i < f_expressions_.size(); ++i) {
    const std::string where = fmt::format("{}.f[{}]", path, i);
    mu::Parser& parser = e->f[i];
    try {
      for (int k = 0; k < n; ++k) parser.DefineVar(fmt::format("x{}", k + 1), &e->x[k]);
      define_parameters(parser);
      CheckFunctionNames(parser, f_expressions_[i], where);
      parser.SetExpr(f_expressions_[i]);
      for (const auto& [name, ptr] : parser.GetUsedVar()) {
        if (is_parameter(name)) {
          used.insert(name);
          continue;
        }
        const int index = IsStateName(name) ? std::stoi(name.substr(1)) : 0;
        if (index < 1 || index > n) {
          throw std::invalid_argument(
              fmt::format("{}: uses unknown variable '{}' (variables: x1..x{} and the parameters)",
                          where, name, i + 1));
        }
        if (index > static_cast<int>(i) + 1) {
          throw std::invalid_argument(
              fmt::format("{}: uses {}, but f_{} may depend on x1..x{} only (strict feedback)",
                          where, name, i + 1, i + 1));
        }
      }
      parser.Eval();
    } catch (const mu::Parser::exception_type& ex) {
      throw std::invalid_argument(
          fmt::format("{}: cannot parse '{}': {} (variables: x1..x{} and the parameters)", where,
                      f_expressions_[i], ex.GetMsg(), i + 1));
    }
  }
  e->d.resize(disturbances_.size());
  e->d_is_expression.assign(disturbances_.size(), false);
  for (size_t i = 0; i < disturbances_.size(); ++i) {
    const DisturbanceTerm& term = disturbances_[i];
    if (term.expression.empty()) continue;
    e->d_is_expression[i] = true;
    try {
      e->d[i].DefineVar("t", &e->t);
      define_parameters(e->d[i]);
      CheckFunctionNames(e->d[i], term.expression, fmt::format("case.disturbances[{}]", i));
      e->d[i].SetExpr(term.expression);
      for (const auto& [name, ptr] : e->d[i].GetUsedVar()) {
        if (is_parameter(name)) used.insert(name);
      }
      e->d[i].Eval();
    } catch (const mu::Parser::exception_type& ex) {
      throw std::invalid_argument(
          fmt::format("case.disturbances[{}]: cannot parse '{}': {} "
                      "(variables: t and the plant's parameters)",
                      i, term.expression, ex.GetMsg()));
    }
  }
  for (const auto& name : parameter_names_) {
    if (used.count(name) == 0) {
      throw std::invalid_argument(fmt::format(
          "{}.parameters.{}: is not used by any f or disturbance expression", path, name));
    }
  }
  compiled_ = std::move(e);
}

Plant::Plant(const Plant& other)
    : order_(other.order_),
      parameters_(other.parameters_),
      parameter_names_(other.parameter_names_),
      f_expressions_(other.f_expressions_),
      disturbances_(other.disturbances_),
      actuator_(other.actuator_),
      orders_(other.orders_),
      path_(other.path_) {
  if (other.compiled_) Compile(path_);
}

Plant& Plant::operator=(const Plant& other) {
  if (this != &other) {
    Plant copy(other);
    *this = std::move(copy);
  }
  return *this;
}

Plant::Plant(Plant&&) noexcept = default;
Plant& Plant::operator=(Plant&&) noexcept = default;
Plant::~Plant() = default;

void Plant::SetParameters(const std::vector<double>& values) {
  if (values.size() != parameters_.size()) {
    throw std::invalid_argument(fmt::format("{}.parameters: {} values given, the plant has {}",
                                            path_, values.size(), parameters_.size()));
  }
  parameters_ = values;
  // In place: the parsers hold the slots' addresses.
  if (compiled_) std::copy(values.begin(), values.end(), compiled_->parameters.begin());
}

void Plant::SetOrders(std::vector<double> orders, const std::string& path) {
  if (!orders.empty() && orders.size() != static_cast<size_t>(order_)) {
    throw std::invalid_argument(fmt::format("{}: has {} entries, the plant's order is n = {}", path,
                                            orders.size(), order_));
  }
  for (size_t i = 0; i < orders.size(); ++i) {
    if (!(orders[i] > 0.0 && orders[i] <= 1.0)) {
      throw std::invalid_argument(
          fmt::format("{}[{}]: {} is outside the allowed range (0, 1]", path, i, orders[i]));
    }
  }
  orders_ = std::move(orders);
}

void Plant::Nonlinearities(const double* x, double* f) const {
  if (f_expressions_.empty()) {
    // docs/model.md (46): Chua-Hartley, p = (10/7, 10, 1, 100/7) unless the case overrides it.
    const auto& p = parameters_;
    f[0] = p[0] * (x[0] - x[0] * x[0] * x[0]);  // (46)
    f[1] = p[1] * x[0] - p[2] * x[1];           // (46)
    f[2] = -p[3] * x[1];                        // (46)
    return;
  }
  for (int k = 0; k < order_; ++k) compiled_->x[static_cast<size_t>(k)] = x[k];
  for (int i = 0; i < order_; ++i) f[i] = compiled_->f[static_cast<size_t>(i)].Eval();
}

void Plant::Disturbances(double t, double* d) const {
  compiled_->t = t;
  for (int i = 0; i < order_; ++i) {
    const DisturbanceTerm& term = disturbances_[static_cast<size_t>(i)];
    d[i] = compiled_->d_is_expression[static_cast<size_t>(i)]
               ? term.amplitude * compiled_->d[static_cast<size_t>(i)].Eval()
               : term.amplitude * std::sin(term.frequency_rad_s * t + term.phase_rad) + term.offset;
  }
}

}  // namespace fotune::model
