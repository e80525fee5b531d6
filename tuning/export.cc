#include "tuning/export.h"

#include <fmt/format.h>

#include <chrono>
#include <ctime>

#include "sim/io/gain_file.h"
#include "tuning/scenario_bound.h"

// The one version: CMakeLists.txt's project(VERSION), given by tuning/CMakeLists.txt.
#ifndef FOTUNE_VERSION
#error "FOTUNE_VERSION must come from CMake's PROJECT_VERSION"
#endif
namespace fotune::tuning {

extern const char* const kGitCommit;  // git_commit.cc, generated at build time

const char* FotuneVersion() { return FOTUNE_VERSION; }
const char* FotuneGitCommit() { return kGitCommit; }

namespace {

// {scenarios N, coordinates d, violated k, beta, epsilon} of `best` (robust.h); epsilon 1 when
// k + d > N (no bound).
nlohmann::json ScenarioBoundJson(const TuningProblem& problem, const Evaluation& best) {
  const RobustSpec& robust = *problem.objective().robust();
  const int n = robust.samples, d = problem.space().dimension(), k = best.violated_draws;
  const double beta = robust.certificate_beta;
  return {{"scenarios", n},
          {"coordinates", d},
          {"violated", k},
          {"beta", beta},
          {"epsilon", k + d > n ? 1.0 : ScenarioEpsilon(n, d, k, beta)}};
}

}  // namespace

nlohmann::json BestGainsJson(const TuningProblem& problem, const Evaluation& best,
                             const Provenance& p) {
  nlohmann::json j = io::GainSetToJson(problem.space().ToGains(best.x));
  const io::CaseSpec& spec = problem.spec();
  nlohmann::json parts = nlohmann::json::object();
  for (const auto& [name, value] : best.parts) parts[name] = value;
  nlohmann::json margins = nlohmann::json::object();
  for (const auto& [name, value] : best.margins) margins[name] = value;
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  j["provenance"] = {{"case",
                      {{"name", spec.name},
                       {"file", p.case_file},
                       {"T", spec.solver.final_time_s},
                       {"h", spec.solver.step_s},
                       {"method", fde::MethodName(spec.solver.method)},
                       {"history", fde::HistoryAlgorithmName(spec.solver.history)},
                       {"filter", model::FilterKindName(problem.filter())}}},
                     {"objective",
                      {{"definition", problem.objective().ToJson()},
                       {"value", best.objective},
                       {"cost_with_penalties", best.cost},
                       {"parts", parts}}},
                     {"constraints",
                      {{"conditions", problem.constraints().conditions},
                       {"mode", ConstraintModeName(problem.constraints().mode)}}},
                     {"margins", margins},
                     {"verdict", p.verdict},
                     {"parameters", problem.space().PointToJson(best.x)},
                     {"optimizer", {{"name", p.optimizer}, {"settings", p.settings}}},
                     {"evaluations", p.evaluations},
                     {"wall_time_s", p.wall_time_s},
                     {"seed", p.seed},
                     {"fotune", {{"version", FotuneVersion()}, {"git_commit", FotuneGitCommit()}}},
                     {"created_utc", stamp}};
  // A multi-order case's orders (only then: other files keep their bytes).
  if (!spec.plant.orders().empty()) j["provenance"]["case"]["alpha"] = spec.plant.orders();
  if (!p.step_check.is_null()) j["provenance"]["step_check"] = p.step_check;
  if (best.scenarios > 0) {
    j["provenance"]["robust"] = {{"scenarios", best.scenarios},
                                 {"yield", best.yield},
                                 {"failed_scenarios", best.failed_scenarios},
                                 {"scenario_bound", ScenarioBoundJson(problem, best)}};
    // Which path ran (robust "simulation"), only when it is not the default one.
    if (problem.objective().robust()->simulation == RobustSimulation::kBatch) {
      j["provenance"]["robust"]["simulation"] = "batch";
      j["provenance"]["robust"]["batched_scenarios"] = best.batched_scenarios;
    }
  }
  if (!best.margin_tolerances.empty()) {  // only with a limit's tol: other files keep their bytes
    nlohmann::json tolerances = nlohmann::json::object();
    for (size_t k = 0; k < best.margins.size(); ++k) {
      tolerances[best.margins[k].first] = best.margin_tolerances[k];
    }
    j["provenance"]["margin_tolerances"] = tolerances;
  }
  return j;
}

}  // namespace fotune::tuning
