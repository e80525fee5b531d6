#include "studies/kinds/study_file.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "studies/kinds/kind.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string Resolve(const fs::path& folder, const std::string& file) {
  const fs::path p(file);
  return (p.is_absolute() ? p : folder / p).lexically_normal().string();
}

// The parts every kind shares, read from the study file's top level.
StudyInputs ReadInputs(const io::JsonReader& in, const std::string& file,
                       const std::vector<std::string>& kinds) {
  StudyInputs c;
  c.folder = fs::path(file).parent_path();
  c.name = in.FileName("name", fs::path(file).stem().string());
  c.kind = in.Choice("kind", kinds, "");
  const double seed = in.Number("seed", 1);
  if (!(seed >= 0) || seed != std::floor(seed) || seed > 9.0e15) {
    throw std::invalid_argument(fmt::format("study.seed: must be an integer >= 0, got {}", seed));
  }
  c.seed = static_cast<uint64_t>(seed);
  in.String("description", "");
  c.case_file = c.Input(in.String("case"), in.PathOf("case"));
  c.case_spec = io::LoadCaseFile(c.case_file);
  if (in.Has("horizon_s")) {
    c.case_spec->solver.final_time_s = in.Positive("horizon_s");
    if (const util::Problems p = c.case_spec->solver.Validate(); !p.empty()) {
      throw std::invalid_argument("study.horizon_s: " + p.OneLine());
    }
  }
  c.gains_file = c.Input(in.String("gains"), in.PathOf("gains"));
  c.gains = io::LoadGainFile(c.gains_file);
  if (c.gains.order() != c.spec().order()) {
    throw std::invalid_argument(fmt::format("study.gains: n = {} differs from the case's n = {}",
                                            c.gains.order(), c.spec().order()));
  }
  if (in.Has("space")) {
    c.space = tuning::Space::Load(c.Input(in.String("space"), in.PathOf("space")), c.gains);
  }
  if (in.Has("objective")) {
    c.objective = tuning::Objective::Load(c.Input(in.String("objective"), in.PathOf("objective")));
  }
  c.filter = model::FilterKindFromName(in.Choice("filter", {"nonlinear", "linear"}, "nonlinear"));
  return c;
}

}  // namespace

std::string StudyInputs::Input(const std::string& file, const std::string& key) const {
  const std::string path = Resolve(folder, file);
  inputs[key] = io::ReadJsonFile(path, key + ": file");
  return path;
}

tuning::TuningProblem MakeProblem(const StudyInputs& c, const io::CaseSpec& spec,
                                  tuning::ConstraintOptions constraints) {
  return tuning::TuningProblem(spec, *c.space, c.objective, std::move(constraints), c.filter);
}

json MarginsJson(const std::vector<std::pair<std::string, double>>& margins) {
  json j = json::object();
  for (const auto& [k, v] : margins) j[k] = v;
  return j;
}

LoadedStudy LoadStudy(const std::string& file) {
  const json j = io::ReadJsonFile(file, "study file");
  try {
    const io::JsonReader in(j, "study");
    const StudyInputs c = ReadInputs(in, file, StudyKindNames());
    const auto& kinds = StudyKinds();
    const auto kind = std::find_if(kinds.begin(), kinds.end(),
                                   [&](const StudyKind& k) { return k.name == c.kind; });
    LoadedStudy s = kind->load(c, in);
    in.Finish();
    s.kind = c.kind;
    s.folder = c.folder;
    s.study.name = c.name;
    s.study.seed = c.seed;
    s.study.definition = {{"study", j}, {"inputs", c.inputs}};
    if (!s.write_outputs) {
      s.write_outputs = [](const fs::path&, const json&, const TrialRecords&, const json&) {
        return std::vector<std::string>{};
      };
    }
    if (!s.summary_lines) s.summary_lines = [](const json&) { return std::vector<std::string>{}; };
    if (!s.figures) s.figures = [](const fs::path&, const json&) { return GnuplotFigures{}; };
    s.report = [](const fs::path& dir, const std::string& label) {
      return StudyReport(dir, label);
    };
    return s;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("study file '{}': {}", file, e.what()));
  }
}

LoadedStudyRun RunLoadedStudy(const LoadedStudy& loaded, const EngineOptions& options) {
  LoadedStudyRun run;
  run.engine = RunStudy(loaded.study, options);
  run.complete = options.shard.count == 1 && run.engine.missing == 0;
  const nlohmann::json summary = run.engine.summary;
  try {
    if (run.complete) {
      run.files =
          loaded.write_outputs(options.out_dir, summary, run.engine.trials, run.engine.finished);
    }
    const nlohmann::json result = summary.contains("result") ? summary["result"] : nlohmann::json();
    run.lines = loaded.summary_lines(result);
    if (run.complete && loaded.outcome_failure) run.failure = loaded.outcome_failure(result);
  } catch (const nlohmann::json::exception& e) {
    if (run.engine.skipped == 0) throw;  // no resumed trial: not the journal's doing
    throw std::invalid_argument(ResumedResultError(options.out_dir, e));
  }
  return run;
}

}  // namespace fotune::studies
