// NLopt backend: derivative-free NLopt algorithms, chosen by name, searching a TuningProblem.
//
// Algorithms: global GN_ISRES, GN_DIRECT_L, GN_CRS2_LM, GN_MLSL (multi-level single linkage
// with a local optimiser, low-discrepancy starts: G_MLSL_LDS); local LN_COBYLA, LN_BOBYQA,
// LN_SBPLX, LN_NELDERMEAD; AUGLAG (augmented Lagrangian around a local optimiser). Hard
// inequality constraints are passed to NLopt only by the algorithms that take them (GN_ISRES,
// LN_COBYLA, AUGLAG); asking another algorithm for hard constraints is an error that says so
// (use --constraint-mode penalty, or one of those three).
//
// The wrapper (OptimizeGuarded, feasibility.h) keeps exceptions out of NLopt's C callback and
// rethrows the original after optimize(); every evaluation goes to the Tracker, which keeps the
// best feasible point (COBYLA returns its last point, not its best). Runs are deterministic for
// a given seed: nlopt::srand(seed) is called before optimize(), on the calling thread.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "tuning/problem.h"
#include "util/validation.h"

namespace fotune::tuning {

struct NloptOptions {
  std::string algorithm = "LN_COBYLA";
  std::string local_algorithm = "LN_BOBYQA";  // for GN_MLSL and AUGLAG
  int max_evaluations = 200;                  // >= 1 (simulations)
  double max_time_s = 0.0;                    // 0: no limit
  double xtol_rel = 1e-6;                     // relative step tolerance, >= 0
  double ftol_rel = 1e-9;                     // relative cost tolerance, >= 0
  double initial_step = 0.0;                  // local methods: 0 lets NLopt choose
  unsigned seed = 1;
  // Every problem (util/validation.h: field, value and allowed range); empty when valid.
  util::Problems Validate() const;
};

const std::vector<std::string>& NloptAlgorithmNames();
// Whether the algorithm takes inequality constraints (GN_ISRES, LN_COBYLA, AUGLAG).
bool NloptTakesConstraints(const std::string& algorithm);

struct NloptSummary {
  std::string algorithm;
  std::string result;  // NLopt's code: "MAXEVAL_REACHED", "XTOL_REACHED", ...
  int evaluations = 0;
  double wall_time_s = 0.0;
  Evaluation best;  // the Tracker's best after the run
  bool feasible = false;
  std::string BriefReport() const;
  std::string FullReport() const;
};

// Minimises problem cost from x0 (clamped into the bounds). Throws std::invalid_argument for
// invalid options, and rethrows whatever the problem threw.
NloptSummary RunNlopt(const TuningProblem& problem, std::vector<double> x0,
                      const NloptOptions& options, Tracker& tracker);

// The same search on any evaluation function (cost, and constraints c_k <= 0 when
// num_constraints > 0), for problems other than a closed loop (tests use analytic ones).
using EvaluationFunction = std::function<Evaluation(const std::vector<double>& x)>;
NloptSummary MinimizeWithNlopt(const EvaluationFunction& evaluate, const std::vector<double>& lower,
                               const std::vector<double>& upper, int num_constraints,
                               const std::vector<std::string>& constraint_names,
                               std::vector<double> x0, const NloptOptions& options,
                               Tracker& tracker);

}  // namespace fotune::tuning
