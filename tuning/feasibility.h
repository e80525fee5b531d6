// Feasibility search for the paper's stability conditions (docs/model.md section 7): how close can
// a gain set in a parameter space (tuning/space.h) come to satisfying a chosen subset of H > 0,
// ab_i > 0, bb_i > 0?
//
// The search maximises the smallest normalised margin of the chosen conditions with NLopt: a
// global derivative-free method over the space's box (GN_ISRES by default), then a local polish
// (LN_SBPLX by default) from the best point found. The verdict is "feasible" when every chosen
// margin is > 0 at the best point, else "infeasible". When the chosen set contains H and
// ab_1..ab_(n-1), docs/model.md section 7 proves it infeasible for every gain set (H < b_02/n -
// 4 (n-1) b_02 < 0); the result says so (proved_infeasible) and the search still reports the
// least-violating point and its margins. Otherwise "infeasible" only means none was found.
//
// Normalisation: each margin is m = G - L with one positive term G (lambda_min(Q) for H, a_i
// for ab_i, etab_i / (2 eta_i) for bb_i) and L > 0 the sum of the subtracted terms. The search
// uses m / (G + L) = m / (2 G - m), which lies in (-1, 1), has the sign of m and does not depend
// on the condition's scale, so H (about -1e4 for the paper's gains) does not swamp ab_i (about
// 0.1). To break ties among least-violating points, the search maximises that smallest margin
// plus 1e-3 times the mean of min(normalised margin, 0) over the chosen conditions, so that a
// condition that could hold is not left failing needlessly; reported objectives are the plain
// smallest margin (FeasibilityScore). A point where A is not Hurwitz (or P cannot be computed)
// scores -2 - log(1 + max(0, max Re eig A)): below every Hurwitz point and decreasing away from
// the Hurwitz region, so the search is pushed back towards it.
//
// The searches run through OptimizeGuarded (nlopt_guard.h).
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <nlopt.hpp>
#include <string>
#include <utility>
#include <vector>

#include "sim/model/gains.h"
#include "tuning/conditions.h"
#include "tuning/nlopt_guard.h"
#include "tuning/space.h"
#include "util/validation.h"

namespace fotune::tuning {

// Parses a comma-separated condition list for order n into margin names in the fixed order of
// ConditionReport::Margins() ("H", "ab1".."abn", "bb1".."bbn"), without duplicates. Items:
// "all" (every condition), "H" (or "h"), "ab" (every ab_i), "bb" (every bb_i), "abK", "bbK"
// (K = 1..n). Spaces around items are ignored. Throws std::invalid_argument naming the item, e.g.
// "--conditions: unknown condition 'ab7' (use all, H, ab, bb, ab1..ab3, bb1..bb3)".
std::vector<std::string> ParseConditionList(const std::string& list, int n);

// Whether docs/model.md section 7 proves that `conditions` cannot hold together: they contain H and
// ab_1..ab_(n-1).
bool ProvablyInfeasible(const std::vector<std::string>& conditions, int n);

// One condition's margin at a point: raw (> 0 holds) and normalised as described above (NaN
// when the raw margin is NaN).
struct NormalisedMargin {
  std::string name;  // "H", "ab1", ..., "bbn"
  double raw = 0.0;
  double normalised = 0.0;
};

// Every margin of `report` (computed from `gains`), in the order of ConditionReport::Margins().
std::vector<NormalisedMargin> NormalisedMargins(const ConditionReport& report,
                                                const model::GainSet& gains);

// The search objective at one point: the smallest normalised margin among `conditions` (names
// as from ParseConditionList), or the non-Hurwitz score described above when A is not Hurwitz or
// a chosen margin is NaN. Throws std::invalid_argument for an unknown name.
double FeasibilityScore(const ConditionReport& report, const model::GainSet& gains,
                        const std::vector<std::string>& conditions);

struct FeasibilityOptions {
  std::vector<std::string> conditions;        // from ParseConditionList; must not be empty
  std::string global_algorithm = "GN_ISRES";  // GN_ISRES, GN_DIRECT_L, GN_CRS2_LM, GN_ESCH
  std::string local_algorithm = "LN_SBPLX";   // LN_SBPLX, LN_BOBYQA, LN_NELDERMEAD,
                                              // LN_COBYLA, or "none"
  int max_evaluations = 20000;                // total budget, both phases, >= 10
  double local_fraction = 0.2;                // share of the budget for the polish, [0, 1)
  unsigned seed = 1;                          // nlopt::srand before each phase

  // Every problem (util/validation.h: field, value and allowed range); empty when valid.
  util::Problems Validate() const;
};

// One phase of the search.
struct PhaseSummary {
  std::string algorithm;  // "GN_ISRES", or "none"
  int evaluations = 0;
  std::string result;  // NLopt's result code as text, e.g. "MAXEVAL_REACHED"
  double best = 0.0;   // best objective after this phase
};

struct FeasibilityResult {
  std::vector<std::string> conditions;                     // the chosen margins
  std::vector<double> x;                                   // best point, optimiser coordinates
  std::vector<std::pair<std::string, double>> parameters;  // its coordinates, natural values
  model::GainSet gains;                                    // best gain set
  ConditionReport report;                                  // every condition at the best gain set
  std::vector<NormalisedMargin> margins;                   // every margin there, raw and normalised
  double objective = 0.0;                                  // FeasibilityScore at the best point
  double base_objective = 0.0;     // the same for the space's base gain set as given
  bool feasible = false;           // every chosen margin > 0 (and A Hurwitz)
  bool proved_infeasible = false;  // ProvablyInfeasible(conditions)
  int evaluations = 0;             // objective evaluations, both phases
  PhaseSummary global;
  PhaseSummary local;
  unsigned seed = 1;
  double wall_time_s = 0.0;

  // "feasible" or "infeasible".
  std::string verdict() const { return feasible ? "feasible" : "infeasible"; }
  // One line: verdict, best normalised margin, the worst chosen margin, evaluations and time.
  std::string BriefReport() const;
  // The verdict and why, both phases, every margin (raw, normalised, chosen, pass/FAIL), the H
  // bound and whether it applies, and the best point's coordinates. Ends with a newline.
  std::string FullReport() const;
  // {"verdict", "feasible", "proved_infeasible", "conditions", "objective", "base_objective",
  //  "margins": {name: {"raw", "normalised", "chosen", "holds"}}, "check": ToJson(report),
  //  "point": {label: value}, "evaluations", "global": {...}, "local": {...}, "seed",
  //  "wall_time_s"}. NaN is written as null.
  nlohmann::json ToJson() const;
};

// Runs the search over `space` (Q is the space's: the base gain set's, or its free diagonal).
// Throws std::invalid_argument if the options are invalid (Validate) or name a condition
// unknown for the space's order; rethrows any exception from evaluating a point.
FeasibilityResult SearchFeasibility(const Space& space, const FeasibilityOptions& options);

}  // namespace fotune::tuning
