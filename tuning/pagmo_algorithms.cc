#include "tuning/pagmo_algorithms.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace fotune::tuning {

namespace {

constexpr double kBig = 1e12;

// name, fallback, lo, hi, lo_open, integer, automatic, what (pagmo's defaults: pagmo 2.18)
constexpr std::array<PagmoKnob, 5> kCmaes = {{
    {"sigma0", 0.5, 0.0, 1.0, true, false, false, "initial step, a fraction of the box"},
    {"cc", -1, 0.0, 1.0, false, false, true, "time horizon of the evolution path"},
    {"cs", -1, 0.0, 1.0, false, false, true, "time horizon of the step-size path"},
    {"c1", -1, 0.0, 1.0, false, false, true, "learning rate of the rank-one update"},
    {"cmu", -1, 0.0, 1.0, false, false, true, "learning rate of the rank-mu update"},
}};
constexpr std::array<PagmoKnob, 4> kXnes = {{
    {"sigma0", -1, 0.0, 1.0, true, false, true, "initial width, a fraction of the box (-1: 0.5)"},
    {"eta_mu", -1, 0.0, 1.0, true, false, true, "learning rate of the mean (-1: 1)"},
    {"eta_sigma", -1, 0.0, 1.0, true, false, true, "learning rate of the step size"},
    {"eta_b", -1, 0.0, 1.0, true, false, true, "learning rate of the covariance"},
}};
constexpr std::array<PagmoKnob, 1> kSade = {{
    {"variant", 2, 1, 18, false, true, false, "mutation variant (2: rand/1/exp)"},
}};
constexpr std::array<PagmoKnob, 7> kPsoGen = {{
    {"omega", 0.7298, 0.0, 1.0, false, false, false, "inertia or constriction coefficient"},
    {"eta1", 2.05, 0.0, 4.0, false, false, false, "pull towards the particle's best"},
    {"eta2", 2.05, 0.0, 4.0, false, false, false, "pull towards the neighbourhood's best"},
    {"max_vel", 0.5, 0.0, 1.0, true, false, false, "largest velocity, a fraction of the box"},
    {"variant", 5, 1, 6, false, true, false, "update rule (5: constriction)"},
    {"neighb_type", 2, 1, 4, false, true, false, "topology: gbest, lbest, von Neumann, random"},
    {"neighb_param", 4, 1, 100000, false, true, false,
     "neighbourhood size (lbest: 2 to population)"},
}};
constexpr std::array<PagmoKnob, 7> kGaco = {{
    {"ker", -1, 2, 100000, false, true, true, "archive size, <= population (-1: min(63, it))"},
    {"q", 1.0, 0.0, kBig, false, false, false, "convergence speed (smaller: faster)"},
    {"oracle", 0.0, 0.0, kBig, false, false, false, "oracle of the penalty method"},
    {"acc", 0.01, 0.0, kBig, false, false, false, "accuracy of the penalty values"},
    {"threshold", 1, 1, 100000, false, true, false, "generation from which q is 0.01"},
    {"n_gen_mark", 7, 1, 100000, false, true, false, "convergence speed of the deviations"},
    {"focus", 0.0, 0.0, kBig, false, false, false, "greed around the best (0: none)"},
}};

// name, min_population, takes_constraints, knobs
const std::array<PagmoAlgorithmInfo, 5> kTable = {{
    {"cmaes", 5, false, kCmaes},
    {"xnes", 4, false, kXnes},
    {"sade", 7, false, kSade},
    {"pso_gen", 2, false, kPsoGen},
    {"gaco", 2, true, kGaco},
}};

std::string Range(const PagmoKnob& k) {
  return fmt::format("{}{}, {}]{}{}", k.lo_open ? "(" : "[", k.lo, k.hi,
                     k.integer ? ", a whole number" : "", k.automatic ? ", or -1 (automatic)" : "");
}

}  // namespace

std::span<const PagmoAlgorithmInfo> PagmoAlgorithms() { return kTable; }

const PagmoAlgorithmInfo* FindPagmoAlgorithm(const std::string& name) {
  for (const PagmoAlgorithmInfo& a : kTable) {
    if (name == a.name) return &a;
  }
  return nullptr;
}

std::vector<std::string> PagmoAlgorithmNames() {
  std::vector<std::string> out;
  for (const PagmoAlgorithmInfo& a : kTable) out.emplace_back(a.name);
  return out;
}

int PagmoOptions::Generations() const {
  if (generations > 0) return generations;
  return population > 0 ? std::max(0, (max_evaluations - population) / population) : 0;
}

std::vector<std::pair<std::string, double>> PagmoOptions::ResolvedKnobs() const {
  std::vector<std::pair<std::string, double>> out;
  const PagmoAlgorithmInfo* info = FindPagmoAlgorithm(algorithm);
  if (info == nullptr) return out;
  for (const PagmoKnob& k : info->knobs) {
    const auto given = knobs.find(k.name);
    double v = given != knobs.end() ? given->second : k.fallback;
    if (algorithm == "gaco" && std::string(k.name) == "ker" && v == -1) {
      v = std::min(63, population);
    }
    out.emplace_back(k.name, v);
  }
  return out;
}

util::Problems PagmoOptions::Validate() const {
  util::Problems out;
  const PagmoAlgorithmInfo* info = FindPagmoAlgorithm(algorithm);
  if (info == nullptr) {
    out.Add("algorithm", fmt::format("'{}' must be one of {}", algorithm,
                                     fmt::join(PagmoAlgorithmNames(), ", ")));
    return out;
  }
  if (population < info->min_population || population > 100000) {
    out.Add("population",
            fmt::format("{} must be in [{}, 100000] (pagmo:{} needs >= {})", population,
                        info->min_population, algorithm, info->min_population));
  }
  if (max_evaluations < 1) {
    out.Add("max_evaluations", fmt::format("{} must be >= 1", max_evaluations));
  }
  if (generations < 0 || generations > 100000) {
    out.Add("generations",
            fmt::format("{} must be in [0, 100000] (0: from max_evaluations)", generations));
  }
  if (!out.empty()) return out;
  const long need = static_cast<long>(population) * (1 + std::max(1, generations));
  if (need > max_evaluations) {
    out.Add(generations > 0 ? "generations" : "max_evaluations",
            fmt::format("{} generation(s) of {} after a first population of {} need {} "
                        "evaluations, max_evaluations is {}",
                        std::max(1, generations), population, population, need, max_evaluations));
  }
  std::vector<std::string> names;
  for (const PagmoKnob& k : info->knobs) names.emplace_back(k.name);
  for (const auto& [name, value] : knobs) {
    const std::string path = "algorithm_options." + name;
    const auto k = std::find_if(info->knobs.begin(), info->knobs.end(),
                                [&](const PagmoKnob& row) { return name == row.name; });
    if (k == info->knobs.end()) {
      out.Add(path, fmt::format("pagmo:{} has no such option (allowed: {})", algorithm,
                                fmt::join(names, ", ")));
      continue;
    }
    const bool in = (k->lo_open ? value > k->lo : value >= k->lo) && value <= k->hi &&
                    (!k->integer || value == std::floor(value));
    if (!in && !(k->automatic && value == -1)) {
      out.Add(path, fmt::format("{} must be in {}", value, Range(*k)));
    }
  }
  if (!out.empty()) return out;
  const std::vector<std::pair<std::string, double>> resolved = ResolvedKnobs();
  const bool lbest = algorithm == "pso_gen" &&
                     std::find(resolved.begin(), resolved.end(),
                               std::pair<std::string, double>("neighb_type", 2)) != resolved.end();
  for (const auto& [name, value] : resolved) {
    if (name == "ker" && value > population) {
      out.Add("algorithm_options.ker",
              fmt::format("{} must be <= population {} (pagmo:gaco's archive)", value, population));
    }
    // pagmo's lbest ring crashes with fewer than 2 neighbours or more than the swarm (measured).
    if (name == "neighb_param" && lbest && (value < 2 || value > population)) {
      out.Add("algorithm_options.neighb_param",
              fmt::format("{} must be in [2, population {}] with neighb_type 2 (lbest)", value,
                          population));
    }
    if (name == "threshold" && value > Generations()) {
      out.Add("algorithm_options.threshold",
              fmt::format("{} must be <= the generations, {}", value, Generations()));
    }
  }
  return out;
}

}  // namespace fotune::tuning
