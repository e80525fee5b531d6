// The multistart kind's report (`fotune report`): the trials, the best gain set with its metrics
// as the trials recorded them, the convergence of every trial, the trials' ISE against max |u|
// and the parallel coordinates of their tuned gains.
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "studies/kinds/kind.h"
#include "studies/kinds/report_util.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;
using report::Cell;
using report::Num;
using report::Number;
using report::Obj;

namespace {

ReportTable TrialsTable(const report::Csv& trials) {
  const std::vector<std::string> cols = {"trial",    "optimizer",   "start_cost", "cost",
                                         "feasible", "evaluations", "yield"};
  ReportTable t;
  for (const auto& c : cols) {
    if (trials.Column(c) >= 0) t.head.push_back(c);
  }
  for (size_t k = 0; k < trials.rows.size(); ++k) {
    std::vector<ReportText> row;
    for (const auto& c : cols) {
      const int i = trials.Column(c);
      if (i < 0) continue;
      const double v = trials.Value(k, i);
      row.push_back(c != "optimizer" && c != "feasible" && std::isfinite(v) ? Num(v)
                                                                            : trials.Text(k, i));
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

// Whether the objective's window is not the whole run [0, T] (its metrics are over the window).
bool PartialWindow(const StudyReportInput& in) {
  const json objective = Obj(Obj(in.header["definition"], "inputs"), "study.objective");
  const json window = Obj(objective, "window");
  return window.contains("end_s") || Number(window, "begin_s") > 0;
}

// The best trial's gain set (best_gains.json): its gain-set row and its table and margins.
void AddBestGainSet(const StudyReportInput& in, const json& result, ReportPart& part,
                    ReportSection& s) {
  const json g = report::ReadJson(in.dir / "best_gains.json");
  const json p = Obj(g, "provenance");
  const json best = Obj(result, "best");
  GainSetRow row;
  row.source = in.label + " (best trial)";
  row.verdict = Cell(p.value("verdict", json("")));
  row.cost = Number(best, "cost");
  row.step = report::StepText(p.value("step_check", json()));
  row.gains = g;
  const json metrics = Obj(best, "metrics");
  row.ise = Number(metrics, "ise");
  row.s1_tail = Number(metrics, "max_abs_s1_tail");
  row.max_u = Number(metrics, "max_abs_u");
  row.tv_u = Number(metrics, "tv_u");
  if (metrics.empty()) {
    row.effort_note = best.contains("yield")
                          ? "a robust objective: the trials' metrics are over its scenarios"
                          : "the trials record no metrics (a study run before they did)";
  } else if (PartialWindow(in)) {
    row.source += " [metrics over the objective's window]";
  }
  const json robust = Obj(p, "robust");
  if (!robust.empty()) {
    row.training_yield = fmt::format("{} over {} training scenarios", Num(Number(robust, "yield")),
                                     Cell(robust.value("scenarios", json())));
  }
  s.Heading("Best gain set (best_gains.json)");
  s.Table({{"field", "value"},
           {{"verdict", row.verdict},
            {"cost", Num(row.cost)},
            {"step check", row.step},
            {"training yield", row.training_yield.empty() ? "-" : row.training_yield}},
           "kv",
           ""});
  report::AddMargins(p.value("margins", json()), s, p.value("margin_tolerances", json()));
  part.gain_sets.push_back(std::move(row));
}

// The trials' trade-off between ISE and max |u| (their best points' metrics), where recorded.
void AddTradeOff(const report::Csv& trials, ReportSection& s) {
  const int ok = trials.Column("ok"), feasible = trials.Column("feasible");
  const int ise = trials.Column("metrics.ise"), max_u = trials.Column("metrics.max_abs_u");
  std::vector<std::vector<double>> points;
  for (size_t k = 0; k < trials.rows.size(); ++k) {
    if (trials.Text(k, ok) != "true") continue;
    const double x = trials.Value(k, max_u), y = trials.Value(k, ise);
    if (!std::isfinite(x) || !std::isfinite(y)) continue;
    points.push_back({x, y, trials.Text(k, feasible) == "true" ? 1.0 : 0.0});
  }
  GnuplotFigures f{kStudyPlotPreamble, {}};
  AddTradeOffFigure("max_abs_u", "ise", points, "The trials' tuned points: ISE against max |u|",
                    "tradeoff.png", f);
  s.Figures(std::move(f), {"The trials' ISE against max |u| (each trial's best point)"});
}

}  // namespace

ReportPart ReportMultistart(const StudyReportInput& in) {
  ReportPart part;
  const json result = Obj(in.summary, "result");
  const report::Csv trials = report::ReadCsv(in.dir / "trials.csv");
  ReportSection s{"study: multistart", {}};
  s.Paragraph(fmt::format("{} feasible of {} trials; best trial {}.",
                          Cell(result.value("feasible_trials", json())), trials.rows.size(),
                          Cell(result.value("best_trial", json()))));
  s.Heading("Trials");
  s.Table(TrialsTable(trials));
  if (fs::exists(in.dir / "best_gains.json")) AddBestGainSet(in, result, part, s);
  if (fs::exists(in.dir / "convergence.csv")) {
    GnuplotFigures f{kStudyPlotPreamble, {}};
    AddConvergenceFigure({"convergence.csv", 2, 3, 4, "Convergence of every trial"}, f);
    s.Figures(std::move(f), {"Convergence of every trial (convergence.csv)"});
  }
  AddTradeOff(trials, s);
  const int ok = trials.Column("ok");
  report::AddParallel(
      trials, "parameters.", "cost", /*log_colour=*/true,
      [&](size_t k) { return trials.Text(k, ok) == "true"; },
      "Parallel coordinates of the trials' tuned gains, coloured by log10 cost", s);
  s.Table(report::StudyProvenance(in.header));
  part.sections.push_back(std::move(s));
  return part;
}

}  // namespace fotune::studies
