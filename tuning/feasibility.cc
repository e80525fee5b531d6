#include "tuning/feasibility.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "tuning/nlopt_algorithms.h"
#include "util/validation.h"

namespace fotune::tuning {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Weight of the mean negative normalised margin added to the search objective (see the header).
constexpr double kTieBreak = 1e-3;

const std::vector<std::string> kGlobalAlgorithms = NloptFeasibilityAlgorithms(true);
const std::vector<std::string> kLocalAlgorithms = NloptFeasibilityAlgorithms(false);

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

std::string Fmt(double v) { return std::isnan(v) ? std::string("n/a") : fmt::format("{:.6g}", v); }

bool Contains(const std::vector<std::string>& list, const std::string& name) {
  return std::find(list.begin(), list.end(), name) != list.end();
}

// The margin names of order n in the order of ConditionReport::Margins().
std::vector<std::string> MarginNames(int n) {
  std::vector<std::string> names = {"H"};
  for (int i = 1; i <= n; ++i) names.push_back(fmt::format("ab{}", i));
  for (int i = 1; i <= n; ++i) names.push_back(fmt::format("bb{}", i));
  return names;
}

// The chosen margin with the smallest normalised value (NaN first), or null.
const NormalisedMargin* WorstChosen(const FeasibilityResult& r) {
  const NormalisedMargin* worst = nullptr;
  for (const NormalisedMargin& m : r.margins) {
    if (!Contains(r.conditions, m.name)) continue;
    if (worst == nullptr || std::isnan(m.normalised) ||
        (!std::isnan(worst->normalised) && m.normalised < worst->normalised)) {
      worst = &m;
    }
    if (std::isnan(worst->normalised)) break;
  }
  return worst;
}

}  // namespace

std::vector<std::string> ParseConditionList(const std::string& list, int n) {
  const std::vector<std::string> names = MarginNames(n);
  const std::string usage =
      fmt::format("use all, H, ab, bb, ab1..ab{}, bb1..bb{}, separated by commas", n, n);
  std::vector<bool> chosen(names.size(), false);
  size_t start = 0;
  while (true) {
    const size_t comma = list.find(',', start);
    std::string item = list.substr(start, comma == std::string::npos ? comma : comma - start);
    const size_t first = item.find_first_not_of(" \t");
    item = first == std::string::npos
               ? ""
               : item.substr(first, item.find_last_not_of(" \t") - first + 1);
    if (item.empty()) {
      throw std::invalid_argument(
          fmt::format("--conditions: empty item in '{}' ({})", list, usage));
    }
    bool known = false;
    for (size_t k = 0; k < names.size(); ++k) {
      const std::string& m = names[k];
      const bool match = item == "all" || m == item || (item == "h" && m == "H") ||
                         ((item == "ab" || item == "bb") && m.starts_with(item));
      if (match) chosen[k] = known = true;
    }
    if (!known) {
      throw std::invalid_argument(
          fmt::format("--conditions: unknown condition '{}' ({})", item, usage));
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  std::vector<std::string> out;
  for (size_t k = 0; k < names.size(); ++k) {
    if (chosen[k]) out.push_back(names[k]);
  }
  return out;
}

bool ProvablyInfeasible(const std::vector<std::string>& conditions, int n) {
  if (n < 2 || !Contains(conditions, "H")) return false;
  for (int i = 1; i < n; ++i) {
    if (!Contains(conditions, fmt::format("ab{}", i))) return false;
  }
  return true;
}

std::vector<NormalisedMargin> NormalisedMargins(const ConditionReport& report,
                                                const model::GainSet& gains) {
  const auto margins = report.Margins();
  const size_t n = report.ab.size();
  std::vector<NormalisedMargin> out;
  out.reserve(margins.size());
  for (size_t k = 0; k < margins.size(); ++k) {
    const auto& [name, raw] = margins[k];
    double positive;  // G of m = G - L
    if (k == 0) {
      positive = report.lambda_min_Q;
    } else if (k <= n) {
      positive = gains.a[k - 1];
    } else {
      positive = gains.etab[k - 1 - n] / (2.0 * gains.eta[k - 1 - n]);
    }
    double normalised = kNaN;
    if (raw == -std::numeric_limits<double>::infinity()) {
      normalised = -1.0;
    } else if (!std::isnan(raw)) {
      normalised = raw / (2.0 * positive - raw);
    }
    out.push_back({name, raw, normalised});
  }
  return out;
}

double FeasibilityScore(const ConditionReport& report, const model::GainSet& gains,
                        const std::vector<std::string>& conditions) {
  const std::vector<NormalisedMargin> margins = NormalisedMargins(report, gains);
  double score = std::numeric_limits<double>::infinity();
  bool defined = report.hurwitz;
  for (const std::string& name : conditions) {
    const auto it = std::find_if(margins.begin(), margins.end(),
                                 [&](const NormalisedMargin& m) { return m.name == name; });
    if (it == margins.end()) {
      throw std::invalid_argument(
          fmt::format("FeasibilityScore: unknown condition '{}' for order {}", name, report.n));
    }
    if (std::isnan(it->normalised)) defined = false;
    score = std::min(score, it->normalised);
  }
  if (!defined) {
    const double max_re = report.eig_A.empty() ? 0.0 : report.eig_A.front().real();
    return -2.0 - std::log1p(std::max(0.0, std::isfinite(max_re) ? max_re : 1e300));
  }
  return score;
}

util::Problems FeasibilityOptions::Validate() const {
  util::Problems out;
  if (conditions.empty()) out.Add("conditions", "choose at least one condition");
  if (!Contains(kGlobalAlgorithms, global_algorithm)) {
    out.Add("global_algorithm", fmt::format("'{}' must be one of {}", global_algorithm,
                                            fmt::join(kGlobalAlgorithms, ", ")));
  }
  if (local_algorithm != "none" && !Contains(kLocalAlgorithms, local_algorithm)) {
    out.Add("local_algorithm", fmt::format("'{}' must be one of {}, or none", local_algorithm,
                                           fmt::join(kLocalAlgorithms, ", ")));
  }
  if (max_evaluations < 10) {
    out.Add("max_evaluations", fmt::format("{} must be >= 10", max_evaluations));
  }
  if (!(local_fraction >= 0.0 && local_fraction < 1.0)) {
    out.Add("local_fraction", fmt::format("{} must be in [0, 1)", local_fraction));
  }
  return out;
}

FeasibilityResult SearchFeasibility(const Space& space, const FeasibilityOptions& options) {
  util::ThrowIfProblems(options.Validate(), "feasibility search");
  const int n = space.order();
  const std::vector<std::string> names = MarginNames(n);
  for (const std::string& c : options.conditions) {
    if (!Contains(names, c)) {
      throw std::invalid_argument(
          fmt::format("feasibility search: unknown condition '{}' for order {}", c, n));
    }
  }
  const auto start = std::chrono::steady_clock::now();
  const std::vector<std::string>& conditions = options.conditions;
  const auto score_at = [&](const std::vector<double>& x) {
    const model::GainSet g = space.ToGains(x);
    return FeasibilityScore(CheckConditions(g), g, conditions);
  };
  const ScalarFunction objective = [&](const std::vector<double>& x) {
    const model::GainSet g = space.ToGains(x);
    const ConditionReport report = CheckConditions(g);
    const double score = FeasibilityScore(report, g, conditions);
    if (score <= -2.0) return score;  // not Hurwitz
    double negative = 0.0;
    for (const NormalisedMargin& m : NormalisedMargins(report, g)) {
      if (Contains(conditions, m.name)) negative += std::min(m.normalised, 0.0);
    }
    return score + kTieBreak * negative / static_cast<double>(conditions.size());
  };
  const std::vector<double> lower = space.LowerBounds(), upper = space.UpperBounds();
  const unsigned dim = static_cast<unsigned>(space.dimension());

  std::vector<double> x0;
  try {
    x0 = space.Clamp(space.FromGains(space.base()));
  } catch (const std::invalid_argument&) {
    x0 = space.Midpoint();  // the base is not representable in this space
  }
  const bool polish = options.local_algorithm != "none";
  const int local_budget =
      polish ? static_cast<int>(std::lround(options.max_evaluations * options.local_fraction)) : 0;
  const int global_budget = options.max_evaluations - local_budget;

  FeasibilityResult result;
  result.conditions = conditions;
  result.seed = options.seed;
  result.proved_infeasible = ProvablyInfeasible(conditions, n);
  {
    const model::GainSet& base = space.base();
    result.base_objective = FeasibilityScore(CheckConditions(base), base, conditions);
  }

  nlopt::opt global(NloptAlgorithmFromName(options.global_algorithm), dim);
  global.set_lower_bounds(lower);
  global.set_upper_bounds(upper);
  global.set_maxeval(global_budget);
  nlopt::srand(options.seed);
  GuardedResult best = OptimizeGuarded(global, objective, true, x0);
  result.global = {options.global_algorithm, best.evaluations, NloptResultName(best.result),
                   score_at(best.x)};
  result.local = {"none", 0, "", result.global.best};

  if (polish && local_budget > 0) {
    nlopt::opt local(NloptAlgorithmFromName(options.local_algorithm), dim);
    local.set_lower_bounds(lower);
    local.set_upper_bounds(upper);
    local.set_maxeval(local_budget);
    local.set_xtol_rel(1e-10);
    std::vector<double> step(dim);
    for (unsigned k = 0; k < dim; ++k) step[k] = 0.05 * (upper[k] - lower[k]);
    local.set_initial_step(step);
    nlopt::srand(options.seed);
    const GuardedResult polished = OptimizeGuarded(local, objective, true, space.Clamp(best.x));
    if (polished.value > best.value) best = polished;
    result.local = {options.local_algorithm, polished.evaluations, NloptResultName(polished.result),
                    score_at(best.x)};
  }

  result.evaluations = result.global.evaluations + result.local.evaluations;
  result.x = best.x;
  result.gains = space.ToGains(best.x);
  result.report = CheckConditions(result.gains);
  result.margins = NormalisedMargins(result.report, result.gains);
  result.objective = FeasibilityScore(result.report, result.gains, conditions);
  const std::vector<double> natural = space.NaturalValues(best.x);
  for (int k = 0; k < space.dimension(); ++k) {
    result.parameters.emplace_back(space.coordinates()[static_cast<size_t>(k)].label,
                                   natural[static_cast<size_t>(k)]);
  }
  result.feasible = result.report.hurwitz;
  for (const NormalisedMargin& m : result.margins) {
    if (Contains(conditions, m.name) && !(m.raw > 0.0)) result.feasible = false;
  }
  result.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

std::string FeasibilityResult::BriefReport() const {
  const NormalisedMargin* worst = WorstChosen(*this);
  const std::string worst_text =
      worst ? fmt::format("{} = {}", worst->name, Fmt(worst->raw)) : std::string("none");
  return fmt::format(
      "{}{}: smallest normalised margin {} (worst chosen margin {}); {} evaluations "
      "in {:.3g} s",
      verdict(), !feasible && proved_infeasible ? " (proved, docs/model.md section 7)" : "",
      Fmt(objective), worst_text, evaluations, wall_time_s);
}

std::string FeasibilityResult::FullReport() const {
  std::string out =
      fmt::format("Feasibility search for {} (seed {})\n", fmt::join(conditions, ", "), seed);
  out += fmt::format("  global {}: {} evaluations, {}, best {}\n", global.algorithm,
                     global.evaluations, global.result, Fmt(global.best));
  if (local.algorithm != "none") {
    out += fmt::format("  local  {}: {} evaluations, {}, best {}\n", local.algorithm,
                       local.evaluations, local.result, Fmt(local.best));
  }
  out += fmt::format("  smallest normalised margin: base gain set {}, best point {}\n",
                     Fmt(base_objective), Fmt(objective));
  out += fmt::format("  A Hurwitz at the best point: {}; ||P|| = {}, lambda_min(Q) = {}\n",
                     report.hurwitz ? "yes" : "NO", Fmt(report.norm_P), Fmt(report.lambda_min_Q));
  out += fmt::format("  {:<10} {:>14} {:>12}  {:<6}  {}\n", "condition", "margin", "normalised",
                     "chosen", "verdict");
  for (const NormalisedMargin& m : margins) {
    out += fmt::format("  {:<10} {:>14} {:>12}  {:<6}  {}\n", m.name + " > 0", Fmt(m.raw),
                       Fmt(m.normalised), Contains(conditions, m.name) ? "yes" : "no",
                       m.raw > 0.0 ? "pass" : "FAIL");
  }
  out += fmt::format("  H bound b02/n - 4(n-1) b02 = {} ({})\n", Fmt(report.H_upper_bound),
                     report.BoundApplies()
                         ? fmt::format("applies, every ab_i > 0; H = {}", Fmt(report.H))
                         : std::string("does not apply here: some ab_i <= 0"));
  out += fmt::format("  Verdict: {}. ", verdict());
  if (feasible) {
    out += "Every chosen condition holds at the best point.\n";
  } else if (proved_infeasible) {
    out +=
        "The chosen set contains H and ab_1..ab_(n-1), which docs/model.md section 7 proves "
        "cannot\n"
        "  hold together (ab_i > 0 forces H < b02/n - 4(n-1) b02 < 0); the best point is the\n"
        "  least-violating one found. The conditions are sufficient, not necessary.\n";
  } else {
    out +=
        "No point of the space satisfying every chosen condition was found (this is not a\n"
        "  proof that none exists); the best point is the least-violating one found.\n";
  }
  out += "  best point:\n";
  for (const auto& [label, value] : parameters) {
    out += fmt::format("    {:<28} {:.10g}\n", label, value);
  }
  out += fmt::format("    {:<28} [{:.10g}]\n", "r", fmt::join(gains.r, ", "));
  out += fmt::format("  {} evaluations in {:.3g} s\n", evaluations, wall_time_s);
  return out;
}

nlohmann::json FeasibilityResult::ToJson() const {
  nlohmann::json margin_json = nlohmann::json::object();
  for (const NormalisedMargin& m : margins) {
    margin_json[m.name] = {{"raw", Num(m.raw)},
                           {"normalised", Num(m.normalised)},
                           {"chosen", Contains(conditions, m.name)},
                           {"holds", m.raw > 0.0}};
  }
  nlohmann::json point = nlohmann::json::object();
  for (const auto& [label, value] : parameters) point[label] = Num(value);
  point["r"] = gains.r;
  const auto phase = [](const PhaseSummary& p) {
    return nlohmann::json{{"algorithm", p.algorithm},
                          {"evaluations", p.evaluations},
                          {"result", p.result},
                          {"best", Num(p.best)}};
  };
  return {{"verdict", verdict()},
          {"feasible", feasible},
          {"proved_infeasible", proved_infeasible},
          {"conditions", conditions},
          {"objective", Num(objective)},
          {"base_objective", Num(base_objective)},
          {"margins", margin_json},
          {"check", tuning::ToJson(report)},
          {"point", point},
          {"evaluations", evaluations},
          {"global", phase(global)},
          {"local", phase(local)},
          {"seed", seed},
          {"wall_time_s", wall_time_s}};
}

}  // namespace fotune::tuning
