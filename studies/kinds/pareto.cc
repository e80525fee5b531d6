// The pareto kind: the trade-off between two or three metrics (each minimised), with the
// study's conditions and limits as hard constraints. Two methods:
//   epsilon  K levels of every objective after the first as hard limits (log or linear between
//            given bounds), each level tuned from M starts (start 0 from the base gains, the
//            others seeded random points): K^(n-1) * M trials, ordinary study trials (parallel,
//            journalled, resumable, sharded);
//   nsga2    pagmo2's NSGA-II (tuning/nsga2.h): trial 0 the first population, trial g generation
//            g, a sequential study (engine.h): one trial at a time, each evaluating its
//            offspring in parallel (mapped as one task per point: over the threads, and over the
//            ranks of an MPI job), journalled per generation, resumable, not shardable. With
//            "simulation": "batch" a task is a pack of up to 8 points (tuning::Packs), simulated
//            in one batched pass (TuningProblem::EvaluateMany).
// Every trial returns the nondominated points of what it evaluated; the front is the
// nondominated set of all of them (pareto_front.h). The report shows the front's points with
// their step checks, the front's figure and the parallel coordinates of its gains.
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <oneapi/tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "studies/kinds/kind.h"
#include "studies/kinds/optimizer_settings.h"
#include "studies/kinds/pareto_front.h"
#include "studies/kinds/report_util.h"
#include "tuning/feasibility.h"
#include "tuning/nsga2.h"
#include "tuning/optimizer.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::vector<std::string> ReadObjectives(const io::JsonReader& p) {
  const json& o = p.Raw("objectives");
  if (!o.is_array()) {
    throw std::invalid_argument(p.PathOf("objectives") + ": must be an array of 2 or 3 metrics");
  }
  std::vector<std::string> names;
  for (size_t k = 0; k < o.size(); ++k) {
    if (!o[k].is_string()) {
      throw std::invalid_argument(
          fmt::format("{}[{}]: must be a string", p.PathOf("objectives"), k));
    }
    names.push_back(o[k].get<std::string>());
  }
  try {
    tuning::ParetoAxes check(names);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{}{}", p.PathOf(""), e.what()));
  }
  return names;
}

// The objective of the base problem: the study's objective with the first axis as its only term
// and the pareto section's limits added; a limit on an axis is refused.
json BaseObjectiveJson(const StudyInputs& c, const io::JsonReader& p,
                       const std::vector<std::string>& axes) {
  json j = c.objective.ToJson();
  j["terms"] = json::array({{{"metric", axes[0]}, {"weight", 1.0}}});
  json limits = j.value("limits", json::object());
  const auto refuse_axis = [&](const std::string& name, const std::string& path) {
    const auto it = std::find(axes.begin(), axes.end(), name);
    if (it != axes.end()) {
      throw std::invalid_argument(fmt::format(
          "{}: a limit on '{}', which is a Pareto axis ({}[{}]): an axis is traded off, not "
          "limited (the epsilon method sets its own levels)",
          path, name, p.PathOf("objectives"), it - axes.begin()));
    }
  };
  for (const auto& [name, bound] : limits.items()) refuse_axis(name, "study.objective.limits");
  if (p.Has("limits")) {
    const tuning::Objective extra = tuning::Objective::FromJson(
        {{"terms", json::array({{{"metric", axes[0]}}})}, {"limits", p.Raw("limits")}}, p.path());
    for (size_t k = 0; k < extra.limits().size(); ++k) {
      const std::string& name = extra.limits()[k].name;
      const std::string path = fmt::format("{}[{}]", p.PathOf("limits"), k);
      refuse_axis(name, path);
      if (limits.contains(name)) {
        throw std::invalid_argument(
            fmt::format("{}: '{}' is limited by the study's objective file already", path, name));
      }
      limits[name] = extra.limits()[k].bound;
    }
  }
  if (!limits.empty()) j["limits"] = limits;
  return j;
}

tuning::TuningProblem Problem(const StudyInputs& c, const json& objective,
                              const tuning::ConstraintOptions& constraints) {
  return tuning::TuningProblem(c.spec(), *c.space, tuning::Objective::FromJson(objective),
                               constraints, c.filter);
}

// The epsilon method's trials: level combinations (axis 1 fastest), M starts each.
void LoadEpsilon(const StudyInputs& c, const io::JsonReader& p, const json& base_objective,
                 const tuning::ConstraintOptions& constraints, const ParetoSetup& setup,
                 LoadedStudy& s) {
  const io::JsonReader e(p.Raw("epsilon"), p.PathOf("epsilon"));
  const int levels = e.Integer("levels", 8, 1, 1000);
  const int starts = e.Integer("starts", 2, 1, 10000);
  const std::string spacing = e.Choice("spacing", {"log", "linear"}, "log");
  const std::string optimizer = e.String("optimizer", "nlopt:LN_COBYLA");
  if (const std::string problem = tuning::OptimizerNameProblem(optimizer); !problem.empty()) {
    throw std::invalid_argument(fmt::format("{}: {}", e.PathOf("optimizer"), problem));
  }
  tuning::OptimizerSettings settings;
  settings.max_evaluations = e.Integer("max_evals", 100, 1, 10000000);
  settings.threads = 1;
  ReadOptimizerSettings(e, {optimizer}, e.PathOf("optimizer"), settings);
  const auto& axes = setup.axes.metrics();
  const json& bounds = e.Raw("bounds");
  if (!bounds.is_array() || bounds.size() != axes.size() - 1) {
    throw std::invalid_argument(fmt::format(
        "{}: must list {} pair(s) [lo, hi], one per objective after the first ({})",
        e.PathOf("bounds"), axes.size() - 1, fmt::join(axes.begin() + 1, axes.end(), ", ")));
  }
  std::vector<std::vector<double>> values(axes.size() - 1);  // the levels of each limited axis
  for (size_t a = 0; a < bounds.size(); ++a) {
    const std::string path = fmt::format("{}[{}]", e.PathOf("bounds"), a);
    const json& b = bounds[a];
    if (!b.is_array() || b.size() != 2 || !b[0].is_number() || !b[1].is_number()) {
      throw std::invalid_argument(path + ": must be [lo, hi], two numbers");
    }
    const double lo = b[0].get<double>(), hi = b[1].get<double>();
    if (!(lo > 0 && std::isfinite(hi) && hi >= lo)) {
      throw std::invalid_argument(
          fmt::format("{}: [{}, {}] must have 0 < lo <= hi (finite)", path, lo, hi));
    }
    for (int k = 0; k < levels; ++k) {
      const double t = levels == 1 ? 0.0 : static_cast<double>(k) / (levels - 1);
      values[a].push_back(spacing == "log" ? lo * std::pow(hi / lo, t) : lo + (hi - lo) * t);
    }
  }
  e.Finish();
  int combinations = 1;
  for (size_t a = 1; a < axes.size(); ++a) combinations *= levels;
  std::vector<std::shared_ptr<const tuning::TuningProblem>> problems;
  std::vector<json> level_json;
  for (int l = 0; l < combinations; ++l) {
    json objective = base_objective, at = json::object();
    objective["limits"] = base_objective.value("limits", json::object());
    for (size_t a = 1, rest = static_cast<size_t>(l); a < axes.size(); ++a, rest /= levels) {
      const double bound = values[a - 1][rest % static_cast<size_t>(levels)];
      objective["limits"][axes[a]] = bound;
      at[axes[a]] = bound;
    }
    problems.push_back(std::make_shared<tuning::TuningProblem>(Problem(c, objective, constraints)));
    level_json.push_back(at);
  }
  try {
    tuning::MakeOptimizer(optimizer, settings)->CheckProblem(*problems[0]);
  } catch (const std::invalid_argument& err) {
    throw std::invalid_argument(fmt::format("{}: {}", e.PathOf("optimizer"), err.what()));
  }
  const std::vector<double> base_x = c.space->Clamp(c.space->FromGains(c.gains));
  const tuning::ParetoAxes axes_of_trial(axes, {axes.begin() + 1, axes.end()});
  s.study.trial_count = combinations * starts;
  s.study.run = [problems, level_json, starts, optimizer, settings, base_x,
                 axes_of_trial](const TrialContext& t) {
    const int level = t.index / starts, start = t.index % starts;
    const tuning::TuningProblem& problem = *problems[static_cast<size_t>(level)];
    std::vector<double> x0 = base_x;
    if (start > 0) {
      std::mt19937_64 rng(t.seed);
      const auto lo = problem.LowerBounds(), hi = problem.UpperBounds();
      for (size_t k = 0; k < lo.size(); ++k)
        x0[k] = std::uniform_real_distribution<double>(lo[k], hi[k])(rng);
    }
    tuning::Tracker tracker;
    tuning::TuningProblem::Workspace ws;
    tracker.Record(problem.Evaluate(x0, ws));
    tuning::OptimizerSettings trial_settings = settings;
    trial_settings.seed = static_cast<unsigned>(t.seed);
    tuning::MakeOptimizer(optimizer, trial_settings)->Run(problem, x0, tracker);
    tuning::Evaluation best;
    tracker.Best(best);
    json out = ArchiveJson(axes_of_trial, tracker.History());
    out["level"] = level_json[static_cast<size_t>(level)];
    out["start"] = start;
    out["tuned"] = {{"cost", best.cost}, {"feasible", best.feasible}};
    return out;
  };
}

// The nsga2 method's trials: 0 the first population, g >= 1 generation g from g - 1's.
void LoadNsga2(const StudyInputs& c, const io::JsonReader& p, const ParetoSetup& setup,
               LoadedStudy& s) {
  const io::JsonReader n(p.Raw("nsga2"), p.PathOf("nsga2"));
  tuning::Nsga2Options o;
  o.population = n.Integer("population", o.population, 8, 100000);
  if (o.population % 4 != 0) {
    throw std::invalid_argument(fmt::format("{}: {} must be a multiple of 4 (pagmo's NSGA-II)",
                                            n.PathOf("population"), o.population));
  }
  o.generations = n.Integer("generations", o.generations, 1, 100000);
  o.crossover_probability = n.Number("crossover_probability", o.crossover_probability);
  o.crossover_eta = n.Number("crossover_eta", o.crossover_eta);
  if (n.Has("mutation_probability")) o.mutation_probability = n.Number("mutation_probability");
  o.mutation_eta = n.Number("mutation_eta", o.mutation_eta);
  n.Finish();
  util::Problems problems;
  problems.Append(o.Validate(), n.path());
  util::ThrowIfProblems(problems);
  const std::shared_ptr<const tuning::TuningProblem> problem = setup.base;
  const tuning::ParetoAxes axes = setup.axes;
  const std::vector<double> base_x = c.space->FromGains(c.gains);
  s.study.trial_count = o.generations + 1;
  s.study.sequential = true;
  // "single": a task is one point (optimiser coordinates), its result the point's Evaluation.
  // "batch": a task is a pack of up to kPointBatchLanes points (tuning::Packs, by index), its
  // result their Evaluations, simulated in one batched pass (TuningProblem::EvaluateMany). What
  // the trials' batches (the offspring) are mapped as, here and on the worker ranks of an MPI job.
  using Workspaces = oneapi::tbb::enumerable_thread_specific<tuning::TuningProblem::Workspace>;
  const auto workspaces = std::make_shared<Workspaces>();
  const int dimension = problem->dimension();
  const bool batch = setup.simulation == "batch";
  const auto point_of = [dimension](const json& task, const char* what) {
    if (!task.is_array() || static_cast<int>(task.size()) != dimension ||
        !std::all_of(task.begin(), task.end(), [](const json& v) { return v.is_number(); })) {
      throw std::invalid_argument(
          fmt::format("an nsga2 task must be {} of {} numbers, not {}", what, dimension,
                      task.dump(-1, ' ', false, json::error_handler_t::replace).substr(0, 200)));
    }
    return task.get<std::vector<double>>();
  };
  if (batch) {
    s.study.evaluate = [problem, workspaces, point_of](const json& task) {
      if (!task.is_array() || task.empty() ||
          task.size() > static_cast<size_t>(tuning::kPointBatchLanes)) {
        throw std::invalid_argument(fmt::format(
            "an nsga2 task must be a pack of 1 to {} points, not {}", tuning::kPointBatchLanes,
            task.dump(-1, ' ', false, json::error_handler_t::replace).substr(0, 200)));
      }
      std::vector<std::vector<double>> points;
      for (const json& p : task) points.push_back(point_of(p, "a pack of points"));
      json out = json::array();
      for (const tuning::Evaluation& e : problem->EvaluateMany(points, workspaces->local())) {
        out.push_back(tuning::EvaluationToJson(e));
      }
      return out;
    };
  } else {
    s.study.evaluate = [problem, workspaces, point_of](const json& task) {
      return tuning::EvaluationToJson(
          problem->Evaluate(point_of(task, "a point"), workspaces->local()));
    };
  }
  s.study.run = [problem, axes, o, base_x, batch](const TrialContext& t) {
    tuning::BatchEvaluator evaluator;
    if (t.map && !batch) {
      evaluator = [&t](const std::vector<std::vector<double>>& points) {
        const std::vector<json> results = (*t.map)(std::vector<json>(points.begin(), points.end()));
        std::vector<tuning::Evaluation> out;
        for (const json& r : results) out.push_back(tuning::EvaluationFromJson(r));
        return out;
      };
    } else if (t.map) {
      evaluator = [&t](const std::vector<std::vector<double>>& points) {
        std::vector<json> tasks;
        for (const auto& pack : tuning::Packs(points, tuning::kPointBatchLanes)) {
          tasks.emplace_back(pack);
        }
        const std::vector<json> results = (*t.map)(tasks);
        std::vector<tuning::Evaluation> out;
        for (size_t k = 0; k < results.size(); ++k) {
          if (!results[k].is_array() || results[k].size() != tasks[k].size()) {
            throw std::runtime_error(fmt::format("nsga2: pack {} returned {} evaluations for {}", k,
                                                 results[k].size(), tasks[k].size()));
          }
          for (const json& r : results[k]) out.push_back(tuning::EvaluationFromJson(r));
        }
        return out;
      };
    } else if (batch) {
      evaluator = [&problem](const std::vector<std::vector<double>>& points) {
        return tuning::EvaluatePacked(*problem, points);
      };
    }
    std::vector<tuning::Evaluation> seen;
    tuning::Nsga2Population pop;
    if (t.index == 0) {
      pop = tuning::Nsga2Initial(*problem, axes, o, base_x, t.seed, &seen, evaluator);
    } else {
      const auto& before = (*t.earlier)[static_cast<size_t>(t.index - 1)];
      if (!before || !before->ok) {
        throw std::runtime_error(fmt::format("generation {} has no population (it failed: {})",
                                             t.index - 1, before ? before->error : "missing"));
      }
      const json& parents = before->result["population"];
      pop.x = parents["x"].get<std::vector<std::vector<double>>>();
      pop.fitness = parents["fitness"].get<std::vector<std::vector<double>>>();
      pop = tuning::Nsga2Generation(*problem, axes, o, pop, static_cast<unsigned>(t.seed), &seen,
                                    evaluator);
    }
    json out = ArchiveJson(axes, seen);
    out["generation"] = t.index;
    out["population"] = {{"x", pop.x}, {"fitness", pop.fitness}};
    if (batch) {  // only then: the records of "single" studies keep their bytes
      out["simulation"] = "batch";
      out["batched_evaluations"] = std::count_if(
          seen.begin(), seen.end(), [](const tuning::Evaluation& e) { return e.batched; });
    }
    return out;
  };
}

}  // namespace

LoadedStudy LoadPareto(const StudyInputs& c, const io::JsonReader& in) {
  if (!c.space) throw std::invalid_argument("study.space: is required for kind pareto");
  const io::JsonReader p(in.Raw("pareto"), in.PathOf("pareto"));
  const std::vector<std::string> axes = ReadObjectives(p);
  const std::string method = p.Choice("method", {"epsilon", "nsga2"}, "epsilon");
  for (const char* other : {"epsilon", "nsga2"}) {
    if (other != method && p.Has(other)) {
      throw std::invalid_argument(
          fmt::format("{}: only with \"method\": \"{}\" (this study's is \"{}\")", p.PathOf(other),
                      other, method));
    }
  }
  tuning::ConstraintOptions constraints;
  const std::string conditions = p.String("conditions", "none");
  if (conditions != "none")
    constraints.conditions = tuning::ParseConditionList(conditions, c.spec().order());
  const json base_objective = BaseObjectiveJson(c, p, axes);
  auto setup = std::make_shared<ParetoSetup>();
  setup->method = method;
  setup->axes = tuning::ParetoAxes(axes);
  setup->base = std::make_shared<tuning::TuningProblem>(Problem(c, base_objective, constraints));
  if (p.Has("reference")) {
    setup->reference = p.Numbers("reference", static_cast<int>(axes.size()));
  }
  setup->case_file = c.case_file;
  setup->base_gains = c.gains;
  setup->settings = in.Raw("pareto");
  setup->simulation = p.Choice("simulation", {"single", "batch"}, "single");
  if (setup->simulation == "batch" && method != "nsga2") {
    throw std::invalid_argument(fmt::format(
        "{}: \"batch\" only with \"method\": \"nsga2\" (the epsilon method's optimisers "
        "evaluate one point at a time; valid here: single)",
        p.PathOf("simulation")));
  }
  LoadedStudy s;
  if (method == "epsilon") {
    if (!p.Has("epsilon")) throw std::invalid_argument(p.PathOf("epsilon") + ": is required");
    LoadEpsilon(c, p, base_objective, constraints, *setup, s);
  } else {
    if (!p.Has("nsga2")) throw std::invalid_argument(p.PathOf("nsga2") + ": is required");
    LoadNsga2(c, p, *setup, s);
  }
  p.Finish();
  AddParetoOutputs(s, setup);
  return s;
}

ReportPart ReportPareto(const StudyReportInput& in) {
  using report::Num;
  const json result = report::Obj(in.summary, "result");
  const report::Csv front = report::ReadCsv(in.dir / "pareto.csv");
  ReportSection s{"study: pareto", {}};
  s.Paragraph(
      fmt::format("{} nondominated feasible points of {} evaluations (method {}); hypervolume {}.",
                  report::Cell(result.value("front_size", json())),
                  report::Cell(result.value("evaluations", json())),
                  report::Cell(result.value("method", json())),
                  report::Cell(report::Obj(result, "hypervolume").value("value", json()))));
  ReportTable points{
      {"point", "ISE", "tail max |S1|", "max |u|", "TV(u)", "step check"}, {}, "", ""};
  for (size_t k = 0; k < front.rows.size(); ++k) {
    const std::string point = front.Text(k, front.Column("point"));
    json step;
    const fs::path file = in.dir / "front" / fmt::format("point_{}.json", point);
    if (point.find_first_not_of("0123456789") == std::string::npos && fs::exists(file)) {
      step = report::Obj(report::ReadJson(file), "provenance").value("step_check", json());
    }
    std::vector<ReportText> row = {point};
    for (const char* metric : {"ise", "max_abs_s1_tail", "max_abs_u", "tv_u"}) {
      row.push_back(Num(front.Value(k, front.Column(metric))));
    }
    row.push_back(report::StepText(step));
    points.rows.push_back(std::move(row));
  }
  s.Heading("Front points");
  s.Table(std::move(points));
  s.Figures(ParetoFrontFigure(in.summary), {"Pareto front"});
  // The gain columns: after the last margin column.
  size_t first_gain = 0;
  for (size_t c = 0; c < front.header.size(); ++c) {
    if (front.header[c].rfind("margin.", 0) == 0) first_gain = c + 1;
  }
  if (first_gain > 0) {
    report::Csv gains = front;
    for (size_t c = first_gain; c < gains.header.size(); ++c) {
      gains.header[c] = "gain:" + gains.header[c];
    }
    report::AddParallel(
        gains, "gain:", "ise", /*log_colour=*/false, [](size_t) { return true; },
        "Parallel coordinates of the front's gains, coloured by ISE", s);
  }
  s.Table(report::StudyProvenance(in.header));
  ReportPart part;
  part.sections.push_back(std::move(s));
  return part;
}

}  // namespace fotune::studies
