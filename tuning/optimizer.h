// One interface for every optimiser backend (pagmo2's algorithm idea): an Optimizer searches a
// TuningProblem from a start point, records every simulation in a Tracker and returns an
// OptimizerSummary. Backends are chosen by name through one registry:
//
//   OptimizerSettings settings;  settings.max_evaluations = 150;
//   std::unique_ptr<Optimizer> optimizer = MakeOptimizer("nlopt:LN_COBYLA", settings);
//   optimizer->CheckProblem(problem);   // throws when this backend cannot run the problem
//   OptimizerSummary s = optimizer->Run(problem, x0, tracker);
//   Verdict v = JudgeTuning(problem, s.best);
//
// Names: "nlopt:NAME" for every NAME of NloptAlgorithmNames() (nlopt_backend.h), "ceres"
// (ceres_backend.h) and "pagmo:NAME" for every NAME of PagmoAlgorithmNames() (pagmo_backend.h).
// A new backend is one entry in optimizer.cc's registry plus its adapter; OptimizerNameProblem's
// message is the one list of names every front end shows.
//
// Thread safety: an Optimizer is immutable after construction; Run() is const and may be called
// from several threads at once with distinct trackers (each run owns its workspaces).
#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tuning/problem.h"

namespace fotune::tuning {

// Settings shared by the backends; a backend ignores those it has no use for (listed per field).
struct OptimizerSettings {
  int max_evaluations = 200;                  // simulations, >= 1 (Ceres: see ceres_backend.h)
  double max_time_s = 0.0;                    // NLopt: wall-time limit, 0 = none; Ceres: unused
  unsigned seed = 1;                          // NLopt's random seed; Ceres is deterministic
  std::string local_algorithm = "LN_BOBYQA";  // NLopt GN_MLSL and AUGLAG: the local optimiser
  int threads = 0;  // Ceres: threads for the Jacobian columns (0: every core); NLopt: unused
  // pagmo only (pagmo_algorithms.h): points per generation, generations (0: from
  // max_evaluations) and the algorithm's knobs by name (unknown names are refused).
  int population = 16;
  int generations = 0;
  std::map<std::string, double> algorithm_options;
};

// What one run of an optimiser did.
struct OptimizerSummary {
  std::string optimizer;    // the registry name: "nlopt:LN_COBYLA", "ceres"
  std::string termination;  // the backend's code and reason ("MAXEVAL_REACHED", "CONVERGENCE: ..")
  int evaluations = 0;      // simulations of this run, by the backend's count
  double wall_time_s = 0.0;
  Evaluation best;  // this run's best point (the Tracker's rule)
  bool feasible = false;
  std::string brief;  // the backend's one-line report
  std::string full;   // the backend's full report, ending with a newline

  const std::string& BriefReport() const { return brief; }
  const std::string& FullReport() const { return full; }
};

class Optimizer {
 public:
  virtual ~Optimizer() = default;

  // The registry name this optimiser was made from.
  virtual const std::string& name() const = 0;
  // The settings that take effect, as written to provenance and summaries.
  virtual nlohmann::json SettingsJson() const = 0;
  // Whether the OptimizerSettings field `setting` ("max_evaluations", "max_time_s", "seed",
  // "local_algorithm", "threads", "population", "generations", "algorithm_options") takes effect
  // with this backend; front ends refuse a setting given explicitly that does not (no silent
  // no-op).
  virtual bool UsesSetting(const std::string& setting) const = 0;
  // Throws std::invalid_argument when this backend cannot run `problem` (hard constraints with an
  // NLopt algorithm that takes none; a non-least-squares objective for Ceres), before any
  // simulation. The message says what to use instead.
  virtual void CheckProblem(const TuningProblem& problem) const = 0;
  // Minimises from x0 (optimiser coordinates, clamped into the space). Every simulation is
  // recorded in `tracker`. Rethrows exceptions of the problem.
  virtual OptimizerSummary Run(const TuningProblem& problem, const std::vector<double>& x0,
                               Tracker& tracker) const = 0;
};

// Every registered name pattern, for messages and help: "nlopt:NAME", "ceres", "pagmo:NAME".
std::vector<std::string> OptimizerNamePatterns();
// Empty when `name` names a registered optimiser, else why not (listing the valid names).
std::string OptimizerNameProblem(const std::string& name);
// Makes the optimiser `name` with `settings`; throws std::invalid_argument for an unknown name
// or invalid settings (the message names the setting and the allowed range).
std::unique_ptr<Optimizer> MakeOptimizer(const std::string& name,
                                         const OptimizerSettings& settings);

// The verdict of a tuning, from its best point (the rule `fotune tune`, studies and exports use):
//   failed         the best point's run diverged or failed (nothing evaluated ran to T)
//   unconstrained  no condition and no objective limit was asked for
//   feasible       every chosen margin > 0 at the best point
//   infeasible     else (the best point is the least-violating one)
enum class Verdict { kUnconstrained, kFeasible, kInfeasible, kFailed };
const char* VerdictName(Verdict verdict);
Verdict JudgeTuning(const TuningProblem& problem, const Evaluation& best);

}  // namespace fotune::tuning
