#include "sim/io/case_file.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <filesystem>
#include <memory>
#include <stdexcept>

#include "sim/io/json_reader.h"

namespace fotune::io {

namespace {

model::DisturbanceTerm ReadDisturbance(const nlohmann::json& v, const std::string& path) {
  model::DisturbanceTerm d;
  if (v.is_string()) {
    d.expression = v.get<std::string>();
    if (d.expression.empty()) throw std::invalid_argument(fmt::format("{}: is empty", path));
    return d;
  }
  const JsonReader in(v, path);
  if (in.Has("expression")) {
    d.expression = in.String("expression");
    if (d.expression.empty()) {
      throw std::invalid_argument(fmt::format("{}: is empty", in.PathOf("expression")));
    }
    d.amplitude = in.Number("amplitude", 1.0);
    in.Finish();
    return d;
  }
  d.amplitude = in.Number("amplitude");
  d.frequency_rad_s = in.Number("frequency_rad_s");
  d.phase_rad = in.Number("phase_rad", 0.0);
  d.offset = in.Number("offset", 0.0);
  in.Finish();
  return d;
}

}  // namespace

namespace {

std::string Literal(double v) { return fmt::format("({:.17g})", v); }

// The reference: the cosine form, or exactly one of "expression", "step", "ramp" and "sines"
// (each an expression of t; docs/files.md).
model::Reference ReadReference(const JsonReader& ref) {
  model::Reference reference;
  const std::vector<std::string> forms = {"expression", "step", "ramp", "sines"};
  std::vector<std::string> given;
  for (const std::string& f : forms) {
    if (ref.Has(f)) given.push_back(f);
  }
  const bool cosine = ref.Has("amplitude") || ref.Has("frequency_rad_s") || ref.Has("phase_rad");
  if (given.size() > 1 || (!given.empty() && cosine)) {
    throw std::invalid_argument(fmt::format(
        "{}: give one form: the cosine (amplitude, frequency_rad_s, phase_rad), or one of "
        "expression, step, ramp, sines; got {}",
        ref.path(), fmt::join(given, ", ")));
  }
  if (given.empty()) {
    reference.amplitude = ref.Number("amplitude", 1.0);
    reference.frequency_rad_s = ref.Number("frequency_rad_s", 2.0);
    reference.phase_rad = ref.Number("phase_rad", 0.0);
    reference.offset = ref.Number("offset", 0.0);
    reference.derivative = ref.Choice("derivative", {"weyl", "caputo"}, "weyl") == "weyl"
                               ? model::ReferenceDerivative::kWeyl
                               : model::ReferenceDerivative::kCaputo;
    ref.Finish();
    return reference;
  }
  const std::string& form = given.front();
  std::string text;
  if (form == "expression") {
    text = ref.String("expression");
  } else if (form == "step") {  // a smoothed step: A (1 - exp(-t / tau))
    const JsonReader step(ref.Raw("step"), ref.PathOf("step"));
    const double a = step.Number("amplitude", 1.0);
    const double tau = step.Number("time_constant_s");
    if (!(tau > 0.0)) {
      throw std::invalid_argument(fmt::format("{}: {} must be > 0 (a step must be smoothed)",
                                              step.PathOf("time_constant_s"), tau));
    }
    step.Finish();
    text = fmt::format("{}*(1 - exp(-t/{}))", Literal(a), Literal(tau));
  } else if (form == "ramp") {
    const JsonReader ramp(ref.Raw("ramp"), ref.PathOf("ramp"));
    text = fmt::format("{}*t", Literal(ramp.Number("slope")));
    ramp.Finish();
  } else {
    const nlohmann::json& list = ref.Raw("sines");
    if (!list.is_array() || list.empty() || list.size() > 64) {
      throw std::invalid_argument(fmt::format(
          "{}: must be a list of 1 to 64 objects {{amplitude, frequency_rad_s, phase_rad}}",
          ref.PathOf("sines")));
    }
    for (size_t k = 0; k < list.size(); ++k) {
      const JsonReader term(list[k], fmt::format("{}[{}]", ref.PathOf("sines"), k));
      text += fmt::format("{}{}*sin({}*t + {})", k ? " + " : "", Literal(term.Number("amplitude")),
                          Literal(term.Number("frequency_rad_s")),
                          Literal(term.Number("phase_rad", 0.0)));
      term.Finish();
    }
  }
  if (ref.Has("offset")) {
    if (form == "expression") {
      throw std::invalid_argument(
          fmt::format("{}: an expression reference has no offset (write it into the expression)",
                      ref.PathOf("offset")));
    }
    text = Literal(ref.Number("offset")) + " + " + text;
  }
  // The Weyl form exists for the cosine only: every other reference is differentiated from 0.
  ref.Choice("derivative", {"caputo"}, "caputo");
  ref.Finish();
  reference.derivative = model::ReferenceDerivative::kCaputo;
  reference.expression = std::make_shared<const model::ExpressionReference>(
      text, form == "expression" ? ref.PathOf("expression") : ref.PathOf(form));
  return reference;
}

// "alpha": one order in (0, 1], or one per plant state (n entries, each in (0, 1]) into
// `orders`; returns the design order (the number, or orders[0]: y = x_1's order).
double ReadAlpha(const JsonReader& in, int n, std::vector<double>& orders) {
  const auto check = [](double a, const std::string& path) {
    if (!(a > 0.0 && a <= 1.0)) {
      throw std::invalid_argument(
          fmt::format("{}: {} is outside the allowed range (0, 1]", path, a));
    }
  };
  if (!in.Raw("alpha").is_array()) {
    const double alpha = in.Number("alpha");
    check(alpha, in.PathOf("alpha"));
    return alpha;
  }
  if (in.Raw("alpha").size() != static_cast<size_t>(n)) {
    throw std::invalid_argument(fmt::format(
        "{}: has {} entries, must be a number or have one order per plant state (n = {})",
        in.PathOf("alpha"), in.Raw("alpha").size(), n));
  }
  orders = in.Numbers("alpha", n);
  for (size_t i = 0; i < orders.size(); ++i) {
    check(orders[i], fmt::format("{}[{}]", in.PathOf("alpha"), i));
  }
  return orders.front();
}

// "actuator": {"saturation": [lo, hi], "observer_input": "commanded" | "applied"}.
model::Actuator ReadActuator(const JsonReader& in) {
  model::Actuator actuator;
  const std::vector<double> bounds = in.Numbers("saturation", 2);
  if (!(bounds[0] < bounds[1])) {
    throw std::invalid_argument(fmt::format("{}: [{}, {}] must have lo < hi",
                                            in.PathOf("saturation"), bounds[0], bounds[1]));
  }
  actuator.lo = bounds[0];
  actuator.hi = bounds[1];
  actuator.observer_input = model::ObserverInputFromName(
      in.Choice("observer_input", {"commanded", "applied"}, "commanded"));
  in.Finish();
  return actuator;
}

// The solver options: alpha, "horizon_s", "step_s" and the optional "solver" object, validated
// with each problem named by its case-file path.
fde::FdeOptions ReadSolver(const JsonReader& in, double alpha) {
  fde::FdeOptions solver;
  solver.alpha = alpha;
  solver.final_time_s = in.Number("horizon_s");
  solver.step_s = in.Number("step_s");
  solver.divergence_bound = 1e6;
  if (in.Has("solver")) {
    const JsonReader s(in.Raw("solver"), in.PathOf("solver"));
    solver.method = fde::MethodFromName(s.Choice("method", fde::MethodNames(), "pece"));
    solver.history =
        fde::HistoryAlgorithmFromName(s.Choice("history", fde::HistoryAlgorithmNames(), "soe"));
    solver.corrector_passes = s.Integer("corrector_passes", 1, 1, 100);
    solver.divergence_bound = s.Number("divergence_bound", 1e6);
    s.Finish();
  }
  if (const util::Problems problems = solver.Validate(); !problems.empty()) {
    // The options' fields by their names in the case file.
    util::Problems named;
    for (const util::Problem& p : problems.list()) {
      const std::string path = p.path == "T"       ? "case.horizon_s"
                               : p.path == "h"     ? "case.step_s"
                               : p.path == "alpha" ? "case.alpha"
                                                   : "case.solver." + p.path;
      named.Add(path, p.message);
    }
    throw std::invalid_argument(named.Lines());
  }
  return solver;
}

}  // namespace

CaseSpec CaseSpecFromJson(const nlohmann::json& json, const std::string& name,
                          const std::string& path) {
  const JsonReader in(json, path);
  const std::string description = in.String("description", "");
  const std::string case_name = in.String("name", name);
  const std::vector<double> x0 = in.Numbers("x0");
  const int n = static_cast<int>(x0.size());
  if (n < 2) {
    throw std::invalid_argument(
        fmt::format("{}: has {} entries, the order n must be >= 2", in.PathOf("x0"), n));
  }
  std::vector<double> state_alpha;  // a multi-order plant's orders (empty: one order)
  const double alpha = ReadAlpha(in, n, state_alpha);

  const nlohmann::json& dj = in.Raw("disturbances");
  if (!dj.is_array() || dj.size() != static_cast<size_t>(n)) {
    throw std::invalid_argument(fmt::format("{}: must be an array of {} entries (n = {})",
                                            in.PathOf("disturbances"), n, n));
  }
  std::vector<model::DisturbanceTerm> disturbances;
  for (size_t i = 0; i < dj.size(); ++i) {
    disturbances.push_back(
        ReadDisturbance(dj[i], fmt::format("{}[{}]", in.PathOf("disturbances"), i)));
  }

  const JsonReader plant(in.Raw("plant"), in.PathOf("plant"));
  const std::string kind = plant.Choice("kind", {"chua-hartley", "expression"}, "chua-hartley");
  auto build_plant = [&]() {
    if (kind == "chua-hartley") {
      if (n != 3) {
        throw std::invalid_argument(fmt::format(
            "{}: has {} entries, the chua-hartley plant has n = 3", in.PathOf("x0"), n));
      }
      std::vector<double> parameters;
      if (plant.Has("parameters")) parameters = plant.Numbers("parameters", 4);
      return model::Plant::ChuaHartley(disturbances, parameters);
    }
    const nlohmann::json& fj = plant.Raw("f");
    if (!fj.is_array() || fj.size() != static_cast<size_t>(n)) {
      throw std::invalid_argument(
          fmt::format("{}: must be an array of {} expressions (n = {})", plant.PathOf("f"), n, n));
    }
    std::vector<std::string> f;
    for (size_t i = 0; i < fj.size(); ++i) {
      if (!fj[i].is_string()) {
        throw std::invalid_argument(
            fmt::format("{}[{}]: must be a string expression", plant.PathOf("f"), i));
      }
      f.push_back(fj[i].get<std::string>());
    }
    std::vector<model::PlantParameter> parameters;
    if (plant.Has("parameters")) {
      const nlohmann::json& pj = plant.Raw("parameters");
      if (!pj.is_object()) {
        throw std::invalid_argument(fmt::format(
            "{}: must be an object of named numbers ({{\"k\": 0.5}})", plant.PathOf("parameters")));
      }
      const JsonReader named(pj, plant.PathOf("parameters"));
      for (const auto& [key, value] : pj.items()) parameters.push_back({key, named.Number(key)});
      named.Finish();
    }
    return model::Plant::FromExpressions(f, disturbances, parameters, plant.path());
  };
  model::Plant built = build_plant();
  plant.Finish();
  built.SetOrders(std::move(state_alpha), in.PathOf("alpha"));
  if (in.Has("actuator")) {
    built.set_actuator(ReadActuator(JsonReader(in.Raw("actuator"), in.PathOf("actuator"))));
  }

  const model::Reference reference =
      in.Has("reference") ? ReadReference(JsonReader(in.Raw("reference"), in.PathOf("reference")))
                          : model::Reference{};

  const fde::FdeOptions solver = ReadSolver(in, alpha);
  in.Finish();

  CaseSpec spec{case_name,
                description,
                std::move(built),
                alpha,
                Eigen::Map<const Eigen::VectorXd>(x0.data(), n),
                reference,
                solver};
  return spec;
}

CaseSpec LoadCaseFile(const std::string& file) {
  const nlohmann::json json = ReadJsonFile(file, "case file");
  try {
    return CaseSpecFromJson(json, std::filesystem::path(file).stem().string());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("case file '{}': {}", file, e.what()));
  }
}

}  // namespace fotune::io
