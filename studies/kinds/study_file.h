// Study files: a kind and the case, gain, space and objective files it refers to (paths relative
// to the study file's folder). The kinds build an engine Study (engine.h): a trial count and a
// function that runs trial i with its seed.
//
//   {
//     "name": "paper_multistart",           results go to results/<name>/ unless --out
//     "kind": "multistart" | "sweep" | "montecarlo" | "compare" | "pareto",
//     "seed": 1,
//     "case": "cases/paper_chua.json", "gains": "gains/paper.json",
//     "space": "spaces/paper_core.json",    multistart, sweep
//     "objective": "objectives/ise.json",   optional (default: ISE over [0, T])
//     "horizon_s": 20,                      optional: overrides the case's T
//     "filter": "nonlinear",                optional
//     "multistart": {"starts": 8, "optimizers": ["nlopt:LN_COBYLA", "ceres"],
//                    "max_evals": 100, "conditions": "ab,bb", "constraint_mode": "hard",
//                    "base_start": false},       true: trial 0 starts from the base gains
//     "sweep": {"axes": [{"coordinate": "c[0]", "points": 9},
//                        {"coordinate": "observer_poles.real[0]", "points": 9}]},
//     "montecarlo": {"samples": 256, "uncertainty": {...}, "pass": {...},
//                    "envelope_dt_s": 0.1},
//     "compare": {"samples": 64, "uncertainty": {...}, "pass": {...},
//                 "variants": [{"name": "nonlinear", "filter": "nonlinear"},
//                              {"name": "linear", "filter": "linear", "gains": "gains/x.json"}]},
//     "pareto": {"objectives": ["ise", "max_abs_u"], "method": "epsilon" | "nsga2",
//                "conditions": "ab,bb", "limits": [...], "reference": [1, 500],
//                "epsilon": {"levels": 8, "bounds": [[40, 400]], "starts": 2, ...},
//                "nsga2": {"population": 32, "generations": 20, ...}}     (pareto.cc)
//   }
// Uncertainty (every entry optional, uniform draws unless named; tuning/uncertainty.h):
// "plant_parameters_pct" (the plant's parameters times 1 +- p/100: built-in p0..p3 or an
// expression plant's named ones) or "plant_parameters" ({"p1": {"range": [9, 11]}, ...}: per
// parameter; tuning/plant_draws.h), "disturbance_amplitude_pct" (sinusoid and expression terms),
// "disturbance_frequency_pct", "disturbance_phase_rad" (+- range; sinusoidal terms), "x0_abs"
// (+- range on each x_i(0)), "alpha": [lo, hi], "reference_amplitude_pct",
// "reference_frequency_pct". An entry that cannot change the case is an error naming its path.
// Pass spec (every entry optional): upper bounds on metrics.json keys ("max_abs_s1_tail",
// "rms_s1_tail", "max_abs_u", "ise", ...); a diverged run never passes.
//
// Trial results (JSON) per kind: multistart {optimizer, start_cost, cost, objective, feasible,
// evaluations, x, parameters, margins, parts; metrics (every metric over the objective's window)
// with a nominal objective; yield and failed_scenarios with a robust objective};
// sweep {coordinates, cost, failed, margins (every condition, normalised), raw margins};
// montecarlo/compare {sample, metrics, pass, (variants)}. Summaries: multistart best trial and cost
// spread; sweep the grid; montecarlo the yield with a 95% Wilson interval, metric quantiles and y -
// y_d envelopes; compare the same per variant.
//
// Each kind lives in its own file (multistart.cc, sweep.cc, montecarlo.cc, compare.cc; the last
// two share sampling.h) and is one entry of the registry (kind.h, registry.cc): LoadStudy knows
// the kinds only through it, and so does the CLI, which writes what LoadedStudy's functions give
// and reports result directories through StudyReport (report_section.h).
#pragma once

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "studies/engine/engine.h"
#include "studies/kinds/gnuplot_script.h"
#include "studies/kinds/report_section.h"

namespace fotune::studies {

// The finished trials of a run, by index (EngineResult::trials).
using TrialRecords = std::vector<std::optional<TrialRecord>>;

// A loaded study: the engine's Study plus what a front end needs to finish the kind's outputs.
// The functions are always set (a kind without figures returns none) and are called serially
// after the run, from one thread.
struct LoadedStudy {
  Study study;
  std::string kind;
  std::filesystem::path folder;  // of the study file (relative paths resolve from here)
  // Kind-specific files written after a complete run from its summary.json, trials and
  // Study::finish's result (EngineResult::finished; null when the study has no finish): best
  // gains, grids, envelopes. Returns the paths written (out_dir / name).
  std::function<std::vector<std::string>(const std::filesystem::path& out_dir,
                                         const nlohmann::json& summary, const TrialRecords& trials,
                                         const nlohmann::json& finished)>
      write_outputs;
  // The lines to print after a run (no '\n'): yield with its 95% interval, per-variant yields,
  // best trial. `result` is summary.json's "result", null when absent; a shard's partial result
  // gives the lines it can.
  std::function<std::vector<std::string>(const nlohmann::json& result)> summary_lines;
  // The kind's figures as a gnuplot script to run in out_dir, made from the files the engine
  // and write_outputs wrote there (trials.csv, grids, envelopes). No files: nothing to plot.
  std::function<GnuplotFigures(const std::filesystem::path& out_dir, const nlohmann::json& summary)>
      figures;
  // Why a complete run's outcome is a failure although every trial ran (multistart: no trial is
  // feasible, so there is no gain set to deploy), or empty. Optional: unset means never. The CLI
  // prints it and exits 1.
  std::function<std::string(const nlohmann::json& result)> outcome_failure;
  // The report of an output directory of this study (`fotune report`): the kind's sections as
  // data, gain-set rows and yields, read from the journal, summary.json and the kind's files
  // there (StudyReport, report_section.h). Set by LoadStudy.
  std::function<ReportPart(const std::filesystem::path& out_dir, const std::string& label)> report;
};

// Reads and validates a study file; throws std::invalid_argument naming the JSON path
// ("study.multistart.starts: ...") or the referenced file. The kind is looked up in the
// registry (kind.h); an unknown kind's error lists StudyKindNames().
LoadedStudy LoadStudy(const std::string& file);

// A loaded study run to its outputs, as `fotune study` and the Python module's fotune.run_study
// run it (figures aside: drawing them is the front end's business).
struct LoadedStudyRun {
  EngineResult engine;             // RunStudy's result: trials, counts, summary.json's content
  std::vector<std::string> files;  // written by the kind's write_outputs (complete runs only)
  std::vector<std::string> lines;  // the kind's summary lines
  std::string failure;             // the kind's outcome failure (complete runs only), or ""
  // Whether this shard ran every trial (unsharded and nothing missing): write_outputs ran.
  bool complete = false;
};
// RunStudy (engine.h: journal, summary.json, trials.csv in options.out_dir), then, when the run
// is complete, the kind's own outputs; then its summary lines and outcome. Throws what RunStudy
// throws (std::invalid_argument on bad options or a journal of another study; util::Cancelled
// when options.cancel is set during the run).
LoadedStudyRun RunLoadedStudy(const LoadedStudy& loaded, const EngineOptions& options);

// The kinds a study file may name, in registry order ("multistart", "sweep", ...).
std::vector<std::string> StudyKindNames();

}  // namespace fotune::studies
