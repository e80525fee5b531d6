// fotune.simulate, fotune.check, fotune.tune, fotune.run_study: each loads and checks its
// arguments with the GIL held, then runs the libraries with it released (RunReleased).
#include <fmt/format.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <filesystem>
#include <memory>

#include "python/bindings.h"
#include "sim/fde/history.h"
#include "sim/fde/steppers.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "sim/model/simulation.h"
#include "studies/kinds/study_file.h"
#include "tuning/conditions.h"
#include "tuning/feasibility.h"
#include "tuning/objective.h"
#include "tuning/optimizer.h"
#include "tuning/problem.h"
#include "tuning/space.h"
#include "tuning/tuning_run.h"

namespace fotune::python {

namespace {

// Columns of a row-major table as numpy arrays by name.
py::dict Columns(const std::vector<std::string>& names,
                 const std::vector<std::vector<double>>& rows) {
  py::dict out;
  for (size_t c = 0; c < names.size(); ++c) {
    py::array_t<double> column(static_cast<py::ssize_t>(rows.size()));
    double* data = column.mutable_data();
    for (size_t k = 0; k < rows.size(); ++k) data[k] = rows[k][c];
    out[py::str(names[c])] = column;
  }
  return out;
}

py::dict Pairs(const std::vector<std::pair<std::string, double>>& pairs) {
  py::dict out;
  for (const auto& [name, v] : pairs) out[py::str(name)] = v;
  return out;
}

void CheckOrder(const Gains& gains, const Case& c) {
  if (gains.gains.order() != c.spec.order()) {
    throw std::invalid_argument(
        fmt::format("gains: the gain set is for n = {}, the case has n = {}", gains.gains.order(),
                    c.spec.order()));
  }
}

// A JSON input given as a file path (str) or as its value (a dict).
template <class FromFile, class FromJsonValue>
auto FileOrValue(const py::object& value, const std::string& what, FromFile from_file,
                 FromJsonValue from_json) {
  if (py::isinstance<py::str>(value)) return from_file(value.cast<std::string>());
  if (py::isinstance<py::dict>(value)) return from_json(ToJson(value, what));
  throw std::invalid_argument(fmt::format("{}: must be a file path (str) or a dict", what));
}

struct SimulateRun {
  model::SimulationResult result;
  nlohmann::json metrics;
};

// The optimiser `name` made with `settings`; a setting given (by its OptimizerSettings name) that
// it does not use is refused, named as fotune.tune's keyword.
std::unique_ptr<tuning::Optimizer> MakeTuneOptimizer(
    const std::string& name, const tuning::OptimizerSettings& settings,
    const std::vector<std::pair<std::string, bool>>& given) {
  std::unique_ptr<tuning::Optimizer> optimizer = tuning::MakeOptimizer(name, settings);
  for (const auto& [setting, is_given] : given) {
    if (is_given && !optimizer->UsesSetting(setting)) {
      throw std::invalid_argument(fmt::format("{}: {} does not use it (leave it out)",
                                              setting == "max_time_s"        ? "max_time"
                                              : setting == "local_algorithm" ? "local"
                                                                             : setting,
                                              name));
    }
  }
  return optimizer;
}

}  // namespace

py::dict EvaluationDict(const tuning::Evaluation& e) {
  py::dict d;
  d["x"] = e.x;
  d["cost"] = e.cost;
  d["objective"] = e.objective;
  d["feasible"] = e.feasible;
  d["failed"] = e.failed;
  d["failure"] = e.failure;
  d["parts"] = Pairs(e.parts);
  d["metrics"] = Pairs(e.metrics);
  d["margins"] = Pairs(e.margins);
  d["rhs_evals"] = e.rhs_evals;
  d["batched"] = e.batched;
  if (e.scenarios > 0) {
    d["scenarios"] = e.scenarios;
    d["yield"] = e.yield;
    d["failed_scenarios"] = e.failed_scenarios;
  }
  return d;
}

tuning::TuningProblem MakeTuningProblem(const Case& c, const Gains& gains,
                                        const py::object& space_arg,
                                        const py::object& objective_arg,
                                        const std::string& conditions,
                                        const std::string& constraint_mode, double penalty_weight,
                                        const std::string& filter, std::optional<double> T) {
  io::CaseSpec spec = c.spec;
  if (T) {
    spec.solver.final_time_s = *T;
    util::ThrowIfProblems(spec.solver.Validate());
  }
  CheckOrder(gains, c);
  const model::GainSet& base = gains.gains;
  tuning::Space space = FileOrValue(
      space_arg, "space", [&](const std::string& f) { return tuning::Space::Load(f, base); },
      [&](const nlohmann::json& j) { return tuning::Space::FromJson(j, base); });
  tuning::Objective objective =
      objective_arg.is_none()
          ? tuning::Objective()
          : FileOrValue(
                objective_arg, "objective",
                [](const std::string& f) { return tuning::Objective::Load(f); },
                [](const nlohmann::json& j) { return tuning::Objective::FromJson(j); });
  tuning::ConstraintOptions constraints;
  if (conditions != "none")
    constraints.conditions = tuning::ParseConditionList(conditions, spec.order());
  if (constraint_mode != "hard" && constraint_mode != "penalty") {
    throw std::invalid_argument(fmt::format(
        "constraint_mode: must be \"hard\" or \"penalty\", got \"{}\"", constraint_mode));
  }
  constraints.mode = tuning::ConstraintModeFromName(constraint_mode);
  constraints.penalty_weight = penalty_weight;
  return tuning::TuningProblem(spec, space, objective, constraints,
                               model::FilterKindFromName(filter));
}

void RegisterRuns(py::module_& m) {
  m.def(
      "simulate",
      [](const Case& c, const Gains& gains, const std::string& filter, std::optional<double> h,
         std::optional<double> T, std::optional<std::string> method,
         std::optional<std::string> history, double sample_dt, bool trace) {
        io::CaseSpec spec = c.spec;
        if (T) spec.solver.final_time_s = *T;
        if (h) spec.solver.step_s = *h;
        // Unknown names throw std::invalid_argument (ValueError) naming the field and every
        // valid name.
        if (method) spec.solver.method = fde::MethodFromName(*method);
        if (history) spec.solver.history = fde::HistoryAlgorithmFromName(*history);
        util::ThrowIfProblems(spec.solver.Validate());
        CheckOrder(gains, c);
        const model::FilterKind kind = model::FilterKindFromName(filter);
        const model::GainSet g = gains.gains;
        SimulateRun run = RunReleased([&](const util::CancelFlag& cancel) {
          const model::ClosedLoop loop(spec.plant, g, spec.reference, spec.alpha, kind);
          model::SimulationOptions options;
          options.sample_dt_s = sample_dt;
          options.record_trace = trace;
          options.cancel = &cancel;
          SimulateRun r;
          r.result = model::Simulate(loop, spec.x0, spec.solver, options);
          r.metrics = model::RunMetricsJson(r.result, spec.name, filter, spec.solver);
          return r;
        });
        py::dict out;
        out["metrics"] = FromJson(run.metrics);
        out["trace"] = trace ? py::object(Columns(run.result.trace_columns, run.result.trace))
                             : py::object(py::none());
        return out;
      },
      py::arg("case"), py::arg("gains"), py::arg("filter") = "nonlinear", py::arg("h") = py::none(),
      py::arg("T") = py::none(), py::arg("method") = py::none(), py::arg("history") = py::none(),
      py::arg("sample_dt") = 0.01, py::arg("trace") = true,
      R"(Simulates the closed loop of `case` with `gains` (as `fotune simulate`).

h, T, method and history override the case's. Returns {"metrics": dict, "trace": {column: numpy
array}}: metrics as in metrics.json, the trace's columns named as in trace.csv (t, x1.., u, S1..),
sampled every sample_dt seconds (None with trace=False). A diverged run is a result (metrics
"status"), not an exception. Releases the GIL; Ctrl-C stops it (KeyboardInterrupt).)");

  m.def(
      "check",
      [](const Gains& gains, const py::object& Q) {
        model::GainSet g = gains.gains;
        if (py::isinstance<py::str>(Q)) {
          g.Q = tuning::ParseQ(Q.cast<std::string>(), g.order());
        } else if (!Q.is_none()) {
          nlohmann::json json = gains.Json();
          json["Q"] = ToJson(Q, "Q");
          g = io::GainSetFromJson(json);
        }
        return FromJson(tuning::ToJson(tuning::CheckConditions(g)));
      },
      py::arg("gains"), py::arg("Q") = py::none(),
      R"(The paper's stability conditions for a gain set (as `fotune check --json`): A Hurwitz,
P, H, ab_i, bb_i with margins and pass/fail, the bound on H and the verdict ("all_hold").
Q: None (the set's own), "identity", "diag:q1,...,qn", a file, or an n x n matrix.)");

  m.def(
      "tune",
      [](const Case& c, const Gains& gains, const py::object& space_arg,
         const py::object& objective_arg, const std::string& optimizer_name,
         const std::string& conditions, const std::string& constraint_mode, double penalty_weight,
         const std::string& filter, int max_evals, std::optional<double> max_time,
         std::optional<unsigned> seed, std::optional<std::string> local, std::optional<int> threads,
         double step_check_tol, std::optional<double> T, std::optional<int> population,
         std::optional<int> generations,
         std::optional<std::map<std::string, double>> algorithm_options) {
        tuning::TuningProblem problem =
            MakeTuningProblem(c, gains, space_arg, objective_arg, conditions, constraint_mode,
                              penalty_weight, filter, T);
        tuning::OptimizerSettings settings;
        settings.max_evaluations = max_evals;
        if (max_time) settings.max_time_s = *max_time;
        if (seed) settings.seed = *seed;
        if (local) settings.local_algorithm = *local;
        if (threads) settings.threads = *threads;
        if (population) settings.population = *population;
        if (generations) settings.generations = *generations;
        if (algorithm_options) settings.algorithm_options = *algorithm_options;
        const std::unique_ptr<tuning::Optimizer> optimizer =
            MakeTuneOptimizer(optimizer_name, settings,
                              {{"max_time_s", max_time.has_value()},
                               {"seed", seed.has_value()},
                               {"local_algorithm", local.has_value()},
                               {"population", population.has_value()},
                               {"generations", generations.has_value()},
                               {"algorithm_options", algorithm_options.has_value()}});
        tuning::TuningRunOptions options;
        options.case_file = "";
        options.seed = settings.seed;
        if (threads) options.threads = *threads;
        options.step_check.tolerance = step_check_tol;
        util::ThrowIfProblems(options.step_check.Validate());
        optimizer->CheckProblem(problem);
        tuning::TuningRun run = RunReleased([&](const util::CancelFlag& cancel) {
          problem.set_cancel(&cancel);
          return tuning::RunTuning(problem, *optimizer, gains.gains, options);
        });
        const tuning::HistoryTable table = tuning::MakeHistoryTable(problem, run.history);
        py::dict out;
        out["gains"] = py::cast(Gains::FromJsonValue(run.best_gains));
        out["evaluation"] = EvaluationDict(run.best);
        out["start"] = EvaluationDict(run.start);
        out["history"] = Columns(table.columns, table.rows);
        out["verdict"] = run.verdict;
        out["summary"] = FromJson(run.summary);
        return out;
      },
      py::arg("case"), py::arg("gains"), py::arg("space"), py::arg("objective") = py::none(),
      py::arg("optimizer") = "nlopt:LN_COBYLA", py::arg("conditions") = "none",
      py::arg("constraint_mode") = "hard", py::arg("penalty_weight") = 1e3,
      py::arg("filter") = "nonlinear",
      py::arg("max_evals") = tuning::OptimizerSettings{}.max_evaluations,
      py::arg("max_time") = py::none(), py::arg("seed") = py::none(), py::arg("local") = py::none(),
      py::arg("threads") = py::none(),
      py::arg("step_check_tol") = tuning::StepCheckOptions{}.tolerance, py::arg("T") = py::none(),
      py::arg("population") = py::none(), py::arg("generations") = py::none(),
      py::arg("algorithm_options") = py::none(),
      R"(Tunes `gains` over `space` (as `fotune tune`): space and objective are file paths or
dicts of their JSON (objective None: ISE over [0, T]). Returns {"gains": the best Gains (with
provenance), "evaluation": the best point's evaluation (cost, objective, margins, metrics, ...),
"start": the start's, "history": {column: numpy array} (the columns of history.csv), "verdict",
"summary": summary.json's content}. population, generations and algorithm_options ({knob:
value}) are the pagmo: optimizers' (docs/tuning.md), refused by the others. Releases the GIL;
Ctrl-C stops it (KeyboardInterrupt).)");

  m.def(
      "run_study",
      [](const std::string& path, const std::string& out, int threads, bool resume,
         bool retry_failed, bool quiet) {
        const studies::LoadedStudy loaded = studies::LoadStudy(path);
        studies::EngineOptions options;
        options.out_dir = out;
        options.threads = threads;
        options.resume = resume;
        options.retry_failed = retry_failed;
        options.quiet = quiet;
        util::ThrowIfProblems(options.Validate());
        namespace fs = std::filesystem;
        if (out.empty()) throw std::invalid_argument("out: must not be empty");
        std::error_code ec;
        if (fs::exists(out, ec) && !fs::is_directory(out, ec)) {
          throw std::invalid_argument(fmt::format("out '{}': is a file, not a directory", out));
        }
        fs::create_directories(out, ec);
        if (ec) {
          throw std::invalid_argument(
              fmt::format("out '{}': cannot create it: {}", out, ec.message()));
        }
        const studies::LoadedStudyRun run = RunReleased([&](const util::CancelFlag& cancel) {
          options.cancel = &cancel;
          return studies::RunLoadedStudy(loaded, options);
        });
        py::dict d;
        d["summary"] = FromJson(nlohmann::json(run.engine.summary));
        d["files"] = run.files;
        d["lines"] = run.lines;
        d["failure"] = run.failure;
        d["ran"] = run.engine.ran;
        d["skipped"] = run.engine.skipped;
        d["failed"] = run.engine.failed;
        d["missing"] = run.engine.missing;
        return d;
      },
      py::arg("path"), py::arg("out"), py::arg("threads") = 2, py::arg("resume") = false,
      py::arg("retry_failed") = false, py::arg("quiet") = true,
      R"(Runs a study file into `out` (as `fotune study FILE --out OUT`, without the figures):
trials.jsonl, summary.json, trials.csv and the kind's outputs. Returns {"summary": summary.json's
content, "files": the kind's files, "lines": its summary lines, "failure": why the outcome fails
("" if not), "ran", "skipped", "failed", "missing"}. Releases the GIL; Ctrl-C stops starting
trials, lets the running ones finish into the journal (resume=True continues) and raises
KeyboardInterrupt.)");
}

}  // namespace fotune::python
