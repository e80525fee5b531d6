#include "sim/model/plant.h"

#include <fmt/format.h>
#include <muParser.h>

#include <cmath>
#include <stdexcept>

namespace fotune::model {

struct Plant::Expressions {
  std::vector<double> x;  // variable slots x1..xn
  double t = 0.0;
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

Plant Plant::FromExpressions(std::vector<std::string> f, std::vector<DisturbanceTerm> disturbances,
                             const std::string& path) {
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
  e->f.resize(f_expressions_.size());
  for (size_t i = 0; i < f_expressions_.size(); ++i) {
    const std::string where = fmt::format("{}.f[{}]", path, i);
    mu::Parser& parser = e->f[i];
    try {
      for (int k = 0; k < n; ++k) parser.DefineVar(fmt::format("x{}", k + 1), &e->x[k]);
      parser.SetExpr(f_expressions_[i]);
      for (const auto& [name, ptr] : parser.GetUsedVar()) {
        int index = 0;
        if (name.size() > 1 && name[0] == 'x' &&
            name.find_first_not_of("0123456789", 1) == std::string::npos) {
          index = std::stoi(name.substr(1));
        }
        if (index < 1 || index > n) {
          throw std::invalid_argument(fmt::format(
              "{}: uses unknown variable '{}' (variables: x1..x{})", where, name, i + 1));
        }
        if (index > static_cast<int>(i) + 1) {
          throw std::invalid_argument(
              fmt::format("{}: uses {}, but f_{} may depend on x1..x{} only (strict feedback)",
                          where, name, i + 1, i + 1));
        }
      }
      parser.Eval();
    } catch (const mu::Parser::exception_type& ex) {
      throw std::invalid_argument(fmt::format("{}: cannot parse '{}': {} (variables: x1..x{})",
                                              where, f_expressions_[i], ex.GetMsg(), i + 1));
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
      e->d[i].SetExpr(term.expression);
      e->d[i].Eval();
    } catch (const mu::Parser::exception_type& ex) {
      throw std::invalid_argument(
          fmt::format("case.disturbances[{}]: cannot parse '{}': {} "
                      "(variable: t)",
                      i, term.expression, ex.GetMsg()));
    }
  }
  compiled_ = std::move(e);
}

Plant::Plant(const Plant& other)
    : order_(other.order_),
      parameters_(other.parameters_),
      f_expressions_(other.f_expressions_),
      disturbances_(other.disturbances_),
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

void Plant::Nonlinearities(const double* x, double* f) const {
  if (f_expressions_.empty()) {
    const auto& p = parameters_;
    f[0] = p[0] * (x[0] - x[0] * x[0] * x[0]);
    f[1] = p[1] * x[0] - p[2] * x[1];
    f[2] = -p[3] * x[1];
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
               ? compiled_->d[static_cast<size_t>(i)].Eval()
               : term.amplitude * std::sin(term.frequency_rad_s * t + term.phase_rad) + term.offset;
  }
}

}  // namespace fotune::model
