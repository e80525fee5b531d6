#include "studies/kinds/pareto_front.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "sim/model/metrics.h"
#include "studies/kinds/kind.h"
#include "tuning/export.h"
#include "tuning/nsga2.h"
#include "tuning/optimizer.h"
#include "tuning/step_check.h"
#include "util/atomic_file.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double Number(const json& j) { return j.is_number() ? j.get<double>() : NAN; }

std::string Cell(double v) { return std::isfinite(v) ? fmt::format("{}", v) : std::string(); }

struct FrontPoint {
  int trial = 0;
  const json* point = nullptr;  // an entry of the trial's archive
  std::vector<double> f;
};

// The nondominated points of every trial's archive, sorted by their objective vectors.
std::vector<FrontPoint> CollectFront(const TrialRecords& trials) {
  std::vector<FrontPoint> all;
  for (const auto& t : trials) {
    if (!t || !t->ok || !t->result.contains("archive")) continue;
    for (const json& p : t->result["archive"]) {
      FrontPoint fp{t->trial, &p, {}};
      for (const json& v : p["objectives"]) fp.f.push_back(Number(v));
      all.push_back(std::move(fp));
    }
  }
  std::vector<std::vector<double>> f;
  for (const FrontPoint& p : all) f.push_back(p.f);
  std::vector<FrontPoint> front;
  for (const size_t k : tuning::NondominatedIndices(f)) front.push_back(all[k]);
  std::stable_sort(front.begin(), front.end(),
                   [](const FrontPoint& a, const FrontPoint& b) { return a.f < b.f; });
  return front;
}

// The base gains' axis values (their run, scored by the base problem's objective).
std::vector<double> BaseValues(const ParetoSetup& s) {
  tuning::TuningProblem::Workspace ws;
  const model::SimulationResult run = s.base->Simulate(s.base_gains, ws);
  tuning::Evaluation e;
  e.metrics = s.base->objective().Evaluate(run, s.base->spec().solver.final_time_s).metrics;
  return s.axes.Values(e);
}

json Summarize(const ParetoSetup& s, const TrialRecords& trials) {
  long evaluations = 0, points_seen = 0, infeasible = 0, failed = 0, batched = 0;
  for (const auto& t : trials) {
    if (!t || !t->ok) continue;
    evaluations += t->result.value("evaluations", 0L);
    batched += t->result.value("batched_evaluations", 0L);
    points_seen += t->result.value("points_seen", 0L);
    infeasible += t->result.value("infeasible", 0L);
    failed += t->result.value("failed", 0L);
  }
  const std::vector<FrontPoint> front = CollectFront(trials);
  const auto& names = s.axes.metrics();
  json out = {{"method", s.method},
              {"objectives", names},
              {"evaluations", evaluations},
              {"points_seen", points_seen},
              {"infeasible_evaluations", infeasible},
              {"failed_evaluations", failed},
              {"front_size", front.size()}};
  if (s.simulation == "batch") {  // only then: "single" summaries keep their bytes
    out["simulation"] = s.simulation;
    out["batched_evaluations"] = batched;
  }
  std::vector<std::vector<double>> f;
  for (const FrontPoint& p : front) f.push_back(p.f);
  std::optional<std::vector<double>> reference = s.reference;
  if (!reference && !front.empty()) {
    reference = std::vector<double>(names.size(), 0.0);
    for (const auto& p : f) {
      for (size_t k = 0; k < p.size(); ++k) (*reference)[k] = std::max((*reference)[k], 1.1 * p[k]);
    }
  }
  if (reference) {
    const tuning::HypervolumeResult hv = tuning::Hypervolume(f, *reference);
    out["hypervolume"] = {{"value", hv.value},
                          {"reference", *reference},
                          {"reference_from", s.reference ? "study file" : "1.1 x the front's max"},
                          {"points_counted", hv.counted},
                          {"points_outside", hv.excluded}};
  }
  const std::vector<double> base = BaseValues(s);
  json base_json = json::object();
  for (size_t k = 0; k < names.size(); ++k) base_json[names[k]] = base[k];
  out["base_gains"] = base_json;
  json points = json::array();
  for (size_t k = 0; k < front.size(); ++k) {
    json objectives = json::object();
    for (size_t a = 0; a < names.size(); ++a) objectives[names[a]] = front[k].f[a];
    points.push_back({{"point", k}, {"trial", front[k].trial}, {"objectives", objectives}});
  }
  out["front"] = points;
  return out;
}

// What each exported point needs: its evaluation by the base problem and its step check.
struct ExportedPoint {
  tuning::Evaluation evaluation;
  json step_check;  // StepCheck::ToJson()
  bool resolved = false;
};

// Export task {"export": x} (Study::finish's): {"evaluation": EvaluationToJson, "step_check":
// StepCheck::ToJson, "resolved": bool}, or {"error": message} when the point could not be
// evaluated or checked (WriteOutputs then fails with it, as it would have computing it itself).
json ExportTask(const tuning::TuningProblem& problem, const json& x,
                tuning::TuningProblem::Workspace& ws) {
  try {
    const std::vector<double> point = x.get<std::vector<double>>();
    const tuning::Evaluation e = problem.Evaluate(point, ws);
    const tuning::StepCheck check = tuning::CheckStep(problem, point);
    return {{"evaluation", tuning::EvaluationToJson(e)},
            {"step_check", check.ToJson()},
            {"resolved", check.resolved}};
  } catch (const std::exception& e) {
    return {{"error", e.what()}};
  }
}

// The exports of `xs`: from Study::finish's results when it ran (`finished`, one per point, in
// order), else computed here, in parallel by index (the epsilon method, which has no tasks).
std::vector<ExportedPoint> ExportedPoints(const tuning::TuningProblem& problem,
                                          const std::vector<std::vector<double>>& xs,
                                          const json& finished) {
  std::vector<ExportedPoint> points(xs.size());
  if (finished.is_array() && finished.size() == xs.size()) {
    for (size_t k = 0; k < xs.size(); ++k) {
      const json& r = finished[k];
      if (r.contains("error")) {
        throw std::runtime_error(
            fmt::format("front point {}: {}", k, r.at("error").get<std::string>()));
      }
      points[k] = {tuning::EvaluationFromJson(r.at("evaluation")), r.at("step_check"),
                   r.at("resolved").get<bool>()};
      if (points[k].evaluation.x != xs[k]) {
        throw std::runtime_error(fmt::format(
            "front point {}: its exported evaluation is of another point (a bug in fotune)", k));
      }
    }
    return points;
  }
  const std::vector<tuning::Evaluation> evaluated = tuning::EvaluateBatch(problem, xs);
  oneapi::tbb::parallel_for(size_t{0}, xs.size(), [&](size_t k) {
    const tuning::StepCheck check = tuning::CheckStep(problem, xs[k]);
    points[k] = {evaluated[k], check.ToJson(), check.resolved};
  });
  return points;
}

std::vector<std::string> WriteOutputs(const ParetoSetup& s, const fs::path& out,
                                      const TrialRecords& trials, const json& finished) {
  const std::vector<FrontPoint> front = CollectFront(trials);
  const tuning::TuningProblem& problem = *s.base;
  const auto& coords = problem.space().coordinates();
  const std::vector<std::string> metrics = model::MetricNames();
  const std::vector<std::string>& margins = problem.hard_constraint_names();
  std::string csv = "point,trial";
  for (const auto& m : metrics) csv.append(",").append(m);
  for (const auto& m : margins) csv.append(",margin.").append(m);
  for (const auto& c : coords) csv.append(",").append(c.label);
  csv += "\n";
  std::vector<std::vector<double>> xs;
  for (size_t k = 0; k < front.size(); ++k) {
    const json& p = *front[k].point;
    csv += fmt::format("{},{}", k, front[k].trial);
    for (const auto& m : metrics)
      csv.append(",").append(Cell(Number(p["metrics"].value(m, json()))));
    for (const auto& m : margins)
      csv.append(",").append(Cell(Number(p["margins"].value(m, json()))));
    xs.push_back(p["x"].get<std::vector<double>>());
    for (size_t i = 0; i < coords.size(); ++i)
      csv.append(",").append(Cell(coords[i].FromOptimizer(xs[k][i])));
    csv += "\n";
  }
  util::WriteFileAtomically(out / "pareto.csv", csv);
  std::vector<std::string> files = {(out / "pareto.csv").string()};

  const std::vector<double> base = BaseValues(s);
  std::string base_csv = fmt::format("{}\n", fmt::join(s.axes.metrics(), ","));
  for (size_t k = 0; k < base.size(); ++k) base_csv.append(k ? "," : "").append(Cell(base[k]));
  util::WriteFileAtomically(out / "base.csv", base_csv + "\n");
  files.push_back((out / "base.csv").string());

  // Every exported point re-evaluated by the base problem and step-checked.
  const std::vector<ExportedPoint> exported = ExportedPoints(problem, xs, finished);
  fs::remove_all(out / "front");
  fs::create_directories(out / "front");
  long evaluations = 0;
  for (const auto& t : trials) {
    if (t && t->ok) evaluations += t->result.value("evaluations", 0L);
  }
  for (size_t k = 0; k < xs.size(); ++k) {
    const ExportedPoint& e = exported[k];
    tuning::StepCheck check;
    check.resolved = e.resolved;
    const tuning::Provenance p{
        s.case_file,
        fmt::format("pareto:{} (point {} of {}, trial {})", s.method, k, xs.size(), front[k].trial),
        s.settings,
        static_cast<int>(evaluations),
        0.0,
        0,
        tuning::VerdictWithStepCheck(
            tuning::VerdictName(tuning::JudgeTuning(problem, e.evaluation)), check),
        e.step_check};
    const fs::path file = out / "front" / fmt::format("point_{}.json", k);
    util::WriteFileAtomically(file, tuning::BestGainsJson(problem, e.evaluation, p).dump(2) + "\n");
    files.push_back(file.string());
  }
  return files;
}

std::vector<std::string> SummaryLines(const json& r) {
  std::vector<std::string> lines;
  if (!r.is_object() || !r.contains("front_size")) return lines;
  lines.push_back(
      fmt::format("front ({}): {} nondominated feasible points of {} evaluations ({} feasible, {} "
                  "infeasible, {} failed)",
                  r["method"].get<std::string>(), r["front_size"].get<int>(),
                  r["evaluations"].get<long>(), r["points_seen"].get<long>(),
                  r["infeasible_evaluations"].get<long>(), r["failed_evaluations"].get<long>()));
  const auto names = r["objectives"].get<std::vector<std::string>>();
  if (!r["front"].empty()) {
    std::string spans;
    for (const auto& n : names) {
      double lo = INFINITY, hi = -INFINITY;
      for (const json& p : r["front"]) {
        lo = std::min(lo, Number(p["objectives"][n]));
        hi = std::max(hi, Number(p["objectives"][n]));
      }
      spans += fmt::format("{}{} in [{:.4g}, {:.4g}]", spans.empty() ? "" : ", ", n, lo, hi);
    }
    lines.push_back("front spans " + spans);
  }
  if (r.contains("hypervolume")) {
    const json& hv = r["hypervolume"];
    lines.push_back(fmt::format("hypervolume {:.6g} against the reference ({}) ({})",
                                hv["value"].get<double>(),
                                fmt::join(hv["reference"].get<std::vector<double>>(), ", "),
                                hv["reference_from"].get<std::string>()));
  }
  return lines;
}

// front.png: the second objective across, the first up (ISE against max|u|), the base gains
// marked; an axis is logarithmic when every plotted value on it is > 0 and they span 3x or more.
GnuplotFigures Figures(const json& summary) {
  GnuplotFigures f{kStudyPlotPreamble, {}};
  const json r = summary.is_object() ? summary.value("result", json()) : json();
  if (!r.is_object() || !r.contains("front") || !r["front"].is_array() || r["front"].empty() ||
      !r.contains("objectives")) {
    return f;
  }
  const auto names = r["objectives"].get<std::vector<std::string>>();  // throws when not names
  if (names.size() < 2) return f;
  const json base = r.value("base_gains", json::object());
  const std::vector<std::string> metrics = model::MetricNames();
  const auto column = [&](const std::string& n) {
    return 3 + (std::find(metrics.begin(), metrics.end(), n) - metrics.begin());
  };
  std::string log;
  for (const auto& [axis, name] : {std::pair{"x", names[1]}, std::pair{"y", names[0]}}) {
    double lo = INFINITY, hi = -INFINITY;
    if (const double b = Number(base.value(name, json())); std::isfinite(b)) lo = hi = b;
    for (const json& p : r["front"]) {
      const json o = p.value("objectives", json::object());
      lo = std::min(lo, Number(o.value(name, json())));
      hi = std::max(hi, Number(o.value(name, json())));
    }
    if (lo > 0 && hi >= 3 * lo) log += fmt::format("set logscale {}\n", axis);
  }
  f.script += fmt::format(
      "set output 'front.png'\nset title {} noenhanced\nset xlabel {} noenhanced\n"
      "set ylabel {} noenhanced\n{}set key top right\n"
      "plot 'pareto.csv' skip 1 using {}:{} with linespoints pt 7 ps 0.8 title {}, "
      "'base.csv' skip 1 using 2:1 with points pt 5 ps 2 title 'base gains (the study file)'\n",
      GnuplotQuoted(fmt::format("Pareto front ({}): {} nondominated feasible points",
                                r.value("method", std::string()), r["front"].size())),
      GnuplotQuoted(names[1]), GnuplotQuoted(names[0]), log, column(names[1]), column(names[0]),
      GnuplotQuoted("front"));
  f.files.push_back("front.png");
  return f;
}

}  // namespace

GnuplotFigures ParetoFrontFigure(const json& summary) { return Figures(summary); }

json ArchiveJson(const tuning::ParetoAxes& axes, const std::vector<tuning::Evaluation>& evals) {
  long points = 0, infeasible = 0, failed = 0;
  std::vector<size_t> index;
  std::vector<std::vector<double>> f;
  for (size_t k = 0; k < evals.size(); ++k) {
    if (evals[k].failed) {
      ++failed;
    } else if (!axes.IsPoint(evals[k])) {
      ++infeasible;
    } else {
      ++points;
      index.push_back(k);
      f.push_back(axes.Values(evals[k]));
    }
  }
  json archive = json::array();
  for (const size_t j : tuning::NondominatedIndices(f)) {
    const tuning::Evaluation& e = evals[index[j]];
    json metrics = json::object();
    for (const auto& [name, value] : e.metrics) metrics[name] = value;
    archive.push_back({{"objectives", f[j]},
                       {"x", e.x},
                       {"metrics", metrics},
                       {"margins", MarginsJson(axes.FrontMargins(e))}});
  }
  return {{"evaluations", evals.size()},
          {"points_seen", points},
          {"infeasible", infeasible},
          {"failed", failed},
          {"archive", archive}};
}

void AddParetoOutputs(LoadedStudy& study, std::shared_ptr<const ParetoSetup> setup) {
  study.study.summarize = [setup](const TrialRecords& trials) { return Summarize(*setup, trials); };
  study.write_outputs = [setup](const fs::path& out, const json&, const TrialRecords& trials,
                                const json& finished) {
    return WriteOutputs(*setup, out, trials, finished);
  };
  if (study.study.evaluate) {
    // NSGA-II: the front's exports are tasks too ({"export": x}), mapped over the ranks once the
    // generations are done (Study::finish), instead of running on rank 0 alone afterwards.
    using Workspaces = oneapi::tbb::enumerable_thread_specific<tuning::TuningProblem::Workspace>;
    const auto workspaces = std::make_shared<Workspaces>();
    study.study.evaluate = [setup, workspaces, points = study.study.evaluate](const json& task) {
      if (task.is_object() && task.contains("export")) {
        return ExportTask(*setup->base, task["export"], workspaces->local());
      }
      return points(task);
    };
    study.study.finish = [](const TrialRecords& trials, const TaskMap& map) {
      std::vector<json> tasks;
      for (const FrontPoint& p : CollectFront(trials))
        tasks.push_back({{"export", (*p.point)["x"]}});
      return json(map(tasks));
    };
  }
  study.summary_lines = SummaryLines;
  study.figures = [](const fs::path&, const json& summary) { return Figures(summary); };
  study.outcome_failure = [](const json& r) {
    return r.value("front_size", 0) > 0
               ? std::string()
               : std::string(
                     "the front is empty: no evaluation finished with every condition and limit "
                     "met (no pareto.csv point, no front/ gain file)");
  };
}

}  // namespace fotune::studies
