// Tuned gain sets as files: a complete gain file (sim/io/gain_file.h) that `simulate` and
// `check` accept as is, plus a "provenance" block that says where it came from:
//   provenance.case            {name, file, T, h, method, history, filter}
//   provenance.objective       {definition, value, parts {metric: value}}
//   provenance.margins         {name: normalised margin}, provenance.verdict "feasible" | ...
//                              (", step_unresolved" appended when the step check fails)
//   provenance.step_check      {h, h_half, metrics {name: [at_h, at_h_half, rel_change]},
//                              u_peak_rel_diff, tolerance, resolved} (step_check.h), when given
//   provenance.robust          {scenarios, yield, failed_scenarios, scenario_bound {scenarios,
//                              coordinates, violated, beta, epsilon}} of a robust objective's
//                              best point (robust.h); the step check is then of the nominal case
//   provenance.optimizer       {name, settings}, provenance.evaluations, wall_time_s, seed
//                              (a multistart's best trial: that trial's settings, seed and time)
//   provenance.start_clamped   [{coordinate, given, used}] (tune, only when the base gains lay
//                              outside the space and the start was clamped into it)
//   provenance.fotune          {version, git_commit}, provenance.created_utc
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "tuning/problem.h"

namespace fotune::tuning {

// The project version (CMakeLists.txt's project(VERSION), the only place it is written) and the
// git commit the binary was built from, stamped at every build: 12 hex digits, "-dirty" appended
// when tracked files differed from it, "unknown" outside a checkout.
const char* FotuneVersion();
const char* FotuneGitCommit();

struct Provenance {
  std::string case_file;
  std::string optimizer;    // "nlopt:LN_COBYLA" | "ceres"
  nlohmann::json settings;  // the optimiser's options
  int evaluations = 0;
  double wall_time_s = 0.0;
  unsigned seed = 0;
  std::string verdict;        // "feasible" | "infeasible" | "unconstrained" (+ ", step_unresolved")
  nlohmann::json step_check;  // StepCheck::ToJson(); null: no step check block
};

// The gain file of `best` (a point of problem's space) with its provenance block.
nlohmann::json BestGainsJson(const TuningProblem& problem, const Evaluation& best,
                             const Provenance& provenance);

}  // namespace fotune::tuning
