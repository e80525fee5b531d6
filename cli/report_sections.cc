#include "cli/report_sections.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "cli/plots.h"
#include "studies/kinds/gnuplot_script.h"
#include "studies/kinds/report_util.h"

namespace fotune::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using studies::GainSetRow;
using studies::ReportPart;
using studies::ReportSection;
using studies::ReportTable;
using studies::ReportText;
using studies::report::Cell;
using studies::report::Num;
using studies::report::Number;
using studies::report::Obj;
using studies::report::ReadCsv;
using studies::report::ReadJson;

// -- simulate -----------------------------------------------------------------------------

int TraceOrder(const fs::path& trace) {
  std::ifstream in(trace);
  std::string header;
  std::getline(in, header);
  int n = 0;
  for (const auto& c : studies::report::SplitCsvLine(header)) {
    if (c.size() > 1 && c[0] == 'x' && std::isdigit(static_cast<unsigned char>(c[1]))) ++n;
  }
  return n;
}

// The gain set `--compare-with` held the run against (the paper's in the main job), for the
// gain-set table; its file, when it can still be read (from here or from the results' parent),
// finds its yield.
GainSetRow CompareRow(const json& cm, const std::string& label, const fs::path& root) {
  GainSetRow row;
  const std::string file = cm.value("gains", std::string());
  row.source = fmt::format("{} (--compare-with {})", label, file);
  row.verdict = "base gains";
  row.ise = Number(cm, "ise");
  row.s1_tail = Number(cm, "max_abs_s1_tail");
  row.max_u = Number(cm, "max_abs_u");
  row.tv_u = Number(cm, "tv_u");
  row.first = true;
  for (const fs::path& candidate : {fs::path(file), root.parent_path() / file}) {
    std::error_code ec;
    if (!file.empty() && fs::is_regular_file(candidate, ec)) {
      std::ifstream in(candidate);
      row.gains = json::parse(in, nullptr, false);
      if (row.gains.is_discarded()) row.gains = json();
      break;
    }
  }
  return row;
}

// The paper's figures of the run and, with --compare-with, the overlay of both runs.
void AddSimulateFigures(const fs::path& dir, bool free, const json& m, const json* cm,
                        ReportSection& s) {
  if (!fs::exists(dir / "trace.csv")) return;
  const int n = TraceOrder(dir / "trace.csv");
  if (free) {
    const std::string name = m.is_object() && m.contains("case") && m["case"].is_string()
                                 ? m["case"].get<std::string>()
                                 : dir.filename().string();
    s.Figures(FreeAttractorFigures(name, std::max(n, 2)), {"Free plant (Figure 1)"});
  } else if (n > 0) {
    s.Figures(ClosedLoopFigures(n),
              {"States and observer estimates (Figure 2)", "Norms of the fuzzy weights (Figure 3)",
               "Bound estimates (Figure 4)", "Tracking y, y_d (Figure 5)", "Control u (Figure 6)"});
  }
  if (cm == nullptr || !fs::exists(dir / "compare_trace.csv") || n <= 0) return;
  const studies::report::Csv head = ReadCsv(dir / "compare_trace.csv");
  const int s1 = head.Column("S1") + 1, u = head.Column("u") + 1;
  if (s1 <= 0 || u <= 0) return;
  studies::GnuplotFigures f{studies::kStudyPlotPreamble, {}};
  studies::AddOverlayFigure(
      {{"trace.csv", s1, u, fmt::format("this run (ISE {})", Num(Number(m, "ise")))},
       {"compare_trace.csv", s1, u,
        fmt::format("--compare-with (ISE {})", Num(Number(*cm, "ise")))}},
      "S_1 and u of two gain sets", f);
  s.Heading("Overlay: tuned against the compared gains");
  s.Figures(std::move(f), {"S1 and u of this run against --compare-with"});
}

// -- tune ---------------------------------------------------------------------------------

ReportTable TuneProvenance(const json& p) {
  ReportTable t{{"field", "value"}, {}, "kv", "Provenance"};
  for (const char* key : {"created_utc", "fotune", "case", "optimizer", "seed", "evaluations",
                          "wall_time_s", "constraints", "verdict"}) {
    if (!p.contains(key)) continue;
    if (p[key].is_object()) {
      studies::report::Flatten(p[key], key, t.rows);
    } else {
      t.rows.push_back({key, Cell(p[key])});
    }
  }
  const json d = Obj(Obj(p, "objective"), "definition");
  if (d.contains("description")) t.rows.push_back({"objective", Cell(d["description"])});
  return t;
}

// The best evaluation's metrics (history.csv) into `row`, and the table of them against the
// start's; a note on the row when history.csv lacks the best evaluation.
void AddTuneMetrics(const fs::path& dir, GainSetRow& row, ReportSection& s) {
  const studies::report::Csv history = ReadCsv(dir / "history.csv");
  const int cost = history.Column("cost"), feasible = history.Column("feasible");
  int best = -1;
  for (size_t k = 0; k < history.rows.size(); ++k) {
    if (history.Value(k, cost) == row.cost && (best < 0 || history.Value(k, feasible) == 1)) {
      best = static_cast<int>(k);
    }
  }
  if (best < 0) {
    row.effort_note = "history.csv lacks the best evaluation";
    return;
  }
  const auto b = static_cast<size_t>(best);
  row.ise = history.Value(b, history.Column("ise"));
  row.s1_tail = history.Value(b, history.Column("max_abs_s1_tail"));
  row.max_u = history.Value(b, history.Column("max_abs_u"));
  row.tv_u = history.Value(b, history.Column("tv_u"));
  ReportTable t{
      {"metric", "start (evaluation 1)", fmt::format("best (evaluation {})", history.Text(b, 0))},
      {},
      "",
      ""};
  for (const auto& [key, label] : studies::report::KeyMetrics()) {
    const int c = history.Column(key);
    t.rows.push_back({label, Num(history.Value(0, c)), Num(history.Value(b, c))});
  }
  s.Heading("Tracking and effort (over the objective's window)");
  s.Table(std::move(t));
}

}  // namespace

ReportPart SimulateReport(const fs::path& dir, const std::string& label, const fs::path& root) {
  ReportPart part;
  const json m = ReadJson(dir / "metrics.json");
  const bool free = m.value("filter", std::string()).find("free") != std::string::npos;
  ReportSection s{free ? "simulate (free plant)" : "simulate", {}};
  ReportTable run{{"run", "value"}, {}, "kv", ""};
  for (const char* key : {"case", "filter", "T", "h", "method", "history", "status", "diverged"}) {
    if (m.contains(key)) run.rows.push_back({key, Cell(m[key])});
  }
  s.Table(std::move(run));
  const bool compare = fs::exists(dir / "compare_metrics.json");
  const json cm = compare ? ReadJson(dir / "compare_metrics.json") : json();
  if (!free) {
    ReportTable t{{"metric", "this run"}, {}, "", ""};
    if (compare) t.head.push_back("--compare-with " + Cell(cm.value("gains", json())));
    for (const auto& [key, name] : studies::report::KeyMetrics()) {
      std::vector<ReportText> row = {name, Num(Number(m, key))};
      if (compare) row.push_back(Num(Number(cm, key)));
      t.rows.push_back(std::move(row));
    }
    s.Heading("Tracking and effort");
    s.Table(std::move(t));
    if (compare) part.gain_sets.push_back(CompareRow(cm, label, root));
  }
  AddSimulateFigures(dir, free, m, compare && !free ? &cm : nullptr, s);
  part.sections.push_back(std::move(s));
  return part;
}

ReportPart FilterComparisonReport(const fs::path& dir) {
  const json c = ReadJson(dir / "comparison.json");
  ReportTable t{{"metric"}, {}, "", ""};
  std::vector<json> runs;
  for (const auto& [name, v] : c.items()) {
    if (!v.is_object()) continue;
    t.head.push_back(name);
    runs.push_back(v);
  }
  for (const auto& [key, label] : studies::report::KeyMetrics()) {
    std::vector<ReportText> row = {label};
    for (const json& v : runs) row.push_back(Num(Number(v, key)));
    t.rows.push_back(std::move(row));
  }
  ReportPart part;
  part.sections.push_back({"filter comparison", {}});
  part.sections.back().Table(std::move(t));
  return part;
}

ReportPart CheckReport(const fs::path& dir) {
  const json c = ReadJson(dir / "check.json");
  ReportTable t{{"quantity", "value", "verdict"}, {}, "", ""};
  for (const auto& [name, v] : c.items()) {
    if (v.is_number()) {
      t.rows.push_back({name, Num(v.get<double>()), ""});
    } else if (v.is_array() && !v.empty() && v[0].is_number()) {
      for (size_t i = 0; i < v.size(); ++i) {
        const double m = v[i].is_number() ? v[i].get<double>() : NAN;
        t.rows.push_back({fmt::format("{}{}", name, i + 1), Num(m), studies::report::Verdict(m)});
      }
    } else if (v.is_boolean()) {
      t.rows.push_back({name, Cell(v), ""});
    }
  }
  const bool hold = c.is_object() && c.value("all_hold", false);
  ReportText verdict("Verdict: ");
  verdict += hold ? studies::ReportSpan{"every condition holds", studies::Tone::kOk}
                  : studies::ReportSpan{"a condition fails", studies::Tone::kBad};
  ReportPart part;
  ReportSection& s = part.sections.emplace_back();
  s.kind = "stability conditions (check.json)";
  s.Paragraph(std::move(verdict));
  s.Table(std::move(t));
  return part;
}

// The tables `fotune verify` printed (saved as NAME.txt beside its --csv NAME.csv, as the main
// job does), verbatim.
ReportPart VerifyReport(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const fs::path& f = e.path();
    if (!e.is_regular_file() || f.extension() != ".txt") continue;
    if (!fs::exists(fs::path(f).replace_extension(".csv"))) continue;
    std::ifstream in(f);
    std::string first;
    std::getline(in, first);
    if (first.rfind("problem ", 0) == 0) files.push_back(f);
  }
  ReportPart part;
  if (files.empty()) return part;
  std::sort(files.begin(), files.end());
  ReportSection& s = part.sections.emplace_back();
  s.kind = "solver verification (fotune verify)";
  for (const auto& f : files) {
    std::ifstream in(f);
    std::stringstream text;
    text << in.rdbuf();
    s.Heading(f.filename().string());
    s.Preformatted(text.str());
  }
  return part;
}

ReportPart TuneReport(const fs::path& dir, const std::string& label) {
  const json summary = ReadJson(dir / "summary.json");
  const json p = Obj(summary, "provenance");
  GainSetRow row;
  row.source = label;
  row.verdict = Cell(summary.value("verdict", json("")));
  row.cost = Number(summary, "best_cost");
  row.step = studies::report::StepText(p.value("step_check", json()));
  if (fs::exists(dir / "best_gains.json")) row.gains = ReadJson(dir / "best_gains.json");
  ReportSection s{"tune", {}};
  s.Table({{"tuning", "value"},
           {{"optimizer", Cell(summary.value("optimizer", json()))},
            {"termination", Cell(summary.value("termination", json()))},
            {"verdict", Cell(summary.value("verdict", json()))},
            {"evaluations", Cell(summary.value("evaluations", json()))},
            {"start cost", Cell(summary.value("start_cost", json()))},
            {"best cost", Cell(summary.value("best_cost", json()))},
            {"step check", row.step}},
           "kv",
           ""});
  AddTuneMetrics(dir, row, s);
  studies::report::AddMargins(p.value("margins", json()), s, p.value("margin_tolerances", json()));
  studies::GnuplotFigures f{studies::kStudyPlotPreamble, {}};
  std::vector<std::string> captions;
  if (fs::exists(dir / "history.csv")) {
    studies::AddConvergenceFigure(
        {"history.csv", 1, 2, 4,
         fmt::format("Cost per evaluation of {}", Cell(summary.value("optimizer", json(""))))},
        f);
    captions.push_back("Convergence (history.csv)");
  }
  if (ReadCsv(dir / "overlay.csv").Column("S1_tuned") > 0) {
    studies::AddOverlayFigure(
        {{"overlay.csv", 2, 3, "base gains"}, {"overlay.csv", 4, 5, "tuned gains"}},
        "Base against tuned gains", f);
    captions.push_back("Base against tuned gains: S1 and u (overlay.csv)");
  }
  s.Figures(std::move(f), std::move(captions));
  s.Table(TuneProvenance(p));
  ReportPart part;
  part.sections.push_back(std::move(s));
  part.gain_sets.push_back(std::move(row));
  return part;
}

}  // namespace fotune::cli
