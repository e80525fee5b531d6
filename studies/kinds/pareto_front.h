// What the pareto kind's two methods (pareto.cc: epsilon, nsga2) share: the archive a trial
// returns, the reduction of every trial's archive to the front, the files and the figure
// (pareto_front.cc). Internal to studies/kinds.
//
// A trial's archive is the nondominated set of the points among the evaluations it ran
// (tuning::ParetoAxes::IsPoint: finished, every front margin > 0; a failed evaluation is counted,
// never a point). The nondominated set of the union of the trials' archives is the nondominated
// set of every evaluation of the study, so that is the front.
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "sim/model/gains.h"
#include "studies/kinds/study_file.h"
#include "tuning/pareto.h"
#include "tuning/problem.h"

namespace fotune::studies {

struct ParetoSetup {
  std::string method;  // "epsilon" | "nsga2"
  tuning::ParetoAxes axes{{"ise", "max_abs_u"}};
  // The problem whose feasibility defines the front: objective term = the first axis, the
  // study's conditions (hard) and limits, no epsilon levels. Exports and step checks use it.
  std::shared_ptr<const tuning::TuningProblem> base;
  std::optional<std::vector<double>> reference;  // of the hypervolume; none: 1.1 x front max
  std::string case_file;
  model::GainSet base_gains;  // marked in front.png
  nlohmann::json settings;    // the study file's pareto section, for provenance
  // "single" | "batch" (the section's "simulation"): how nsga2 evaluates its populations.
  std::string simulation = "single";
};

// {"evaluations", "points_seen", "infeasible", "failed", "archive": [{"objectives": [...],
// "x": [...], "metrics": {...}, "margins": {...}}]} of `evaluations` (margins: the front's).
nlohmann::json ArchiveJson(const tuning::ParetoAxes& axes,
                           const std::vector<tuning::Evaluation>& evaluations);

// Sets the study's summarize and the LoadedStudy's write_outputs, summary_lines, figures and
// outcome_failure from the trials' archives (ArchiveJson fields in each trial's result).
void AddParetoOutputs(LoadedStudy& study, std::shared_ptr<const ParetoSetup> setup);

}  // namespace fotune::studies
