#include "cli/report_command.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli/output.h"
#include "cli/plots.h"
#include "studies/kinds/gnuplot_script.h"
#include "util/atomic_file.h"

namespace fotune::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// ---- text ---------------------------------------------------------------------------------

// Every string that comes from a file goes through Esc before it enters the page.
std::string Esc(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string Num(double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : "n/a"; }

// A JSON value as page text (numbers to 4 significant digits), escaped.
std::string Cell(const json& v) {
  if (v.is_null()) return "-";
  if (v.is_number()) return Num(v.get<double>());
  if (v.is_string()) return Esc(v.get<std::string>());
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  return Esc(v.dump());
}

// j[key] when j is an object holding an object there, else an empty object.
json Obj(const json& j, const std::string& key) {
  return j.is_object() && j.contains(key) && j[key].is_object() ? j[key] : json::object();
}

double Number(const json& j, const std::string& key) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : NAN;
}

std::string Table(const std::vector<std::string>& head,
                  const std::vector<std::vector<std::string>>& rows, const std::string& cls = "") {
  std::string s =
      "<table" + (cls.empty() ? std::string() : " class=\"" + cls + "\"") + "><thead><tr>";
  for (const auto& h : head) s += "<th>" + h + "</th>";
  s += "</tr></thead><tbody>\n";
  for (const auto& row : rows) {
    s += "<tr>";
    for (const auto& c : row) s += "<td>" + c + "</td>";
    s += "</tr>\n";
  }
  return s + "</tbody></table>\n";
}

// Key/value rows of the scalars of an object (nested objects joined with '.').
void Flatten(const json& j, const std::string& prefix,
             std::vector<std::vector<std::string>>& rows) {
  for (const auto& [k, v] : j.items()) {
    const std::string name = prefix.empty() ? k : prefix + "." + k;
    if (v.is_object()) {
      Flatten(v, name, rows);
    } else {
      rows.push_back({Esc(name), Cell(v)});
    }
  }
}

// ---- files --------------------------------------------------------------------------------

json ReadJson(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw UsageError(fmt::format("{}: cannot open", file.string()));
  json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) throw UsageError(fmt::format("{}: not valid JSON", file.string()));
  return j;
}

json ReadFirstLineJson(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  json j = json::parse(line, nullptr, false);
  return j.is_discarded() ? json() : j;
}

// A CSV file with a header line (RFC 4180 quotes).
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int Column(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  }
  double Value(size_t row, int column) const {
    if (column < 0 || row >= rows.size() || static_cast<size_t>(column) >= rows[row].size())
      return NAN;
    const std::string& s = rows[row][static_cast<size_t>(column)];
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    return end != s.c_str() ? v : NAN;
  }
  std::string Text(size_t row, int column) const {
    if (column < 0 || row >= rows.size() || static_cast<size_t>(column) >= rows[row].size())
      return "";
    return rows[row][static_cast<size_t>(column)];
  }
};

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> cells(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cells.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cells.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.emplace_back();
    } else if (c != '\r') {
      cells.back() += c;
    }
  }
  return cells;
}

Csv ReadCsv(const fs::path& file) {
  Csv csv;
  std::ifstream in(file);
  std::string line;
  if (!std::getline(in, line)) return csv;
  csv.header = SplitCsvLine(line);
  while (std::getline(in, line)) {
    if (!line.empty()) csv.rows.push_back(SplitCsvLine(line));
  }
  return csv;
}

// ---- figures ------------------------------------------------------------------------------

// Draws figures as SVG into a private temporary directory and returns them as inline <svg>
// elements (XML prolog dropped, element ids prefixed per figure so that two figures' ids never
// clash). A figure that cannot be drawn becomes a note on the page and a warning on stderr.
class Figures {
 public:
  Figures() {
    // A new directory of our own (mkdtemp): nothing that exists under the temp dir is touched.
    tmp_ = util::MakeUniqueDirectory(fs::temp_directory_path(), "fotune-report-");
  }
  ~Figures() {
    std::error_code ec;
    fs::remove_all(tmp_, ec);
  }
  Figures(const Figures&) = delete;
  Figures& operator=(const Figures&) = delete;

  // Runs `png` (a script of the project's figures, PNG terminal) as SVG with `data_dir` as
  // gnuplot's working directory and returns the figures with their captions.
  std::string Draw(const fs::path& data_dir, const studies::GnuplotFigures& png,
                   const std::vector<std::string>& captions = {}) {
    if (png.files.empty()) return "";
    const fs::path dir = tmp_ / std::to_string(++count_);
    fs::create_directories(dir);
    const studies::GnuplotFigures svg = studies::SvgFigures(png, dir);
    const fs::path script = dir / "figures.gp";
    {
      std::ofstream out(script);
      out << svg.script;
    }
    try {
      RunGnuplot(data_dir, script.string(), dir / "gnuplot.log");
    } catch (const std::exception& e) {
      std::cerr << fmt::format("fotune report: warning: figures skipped: {}\n", e.what());
      return "<p class=\"note\">Figures not drawn: " + Esc(e.what()) + "</p>\n";
    }
    std::string html;
    for (size_t k = 0; k < svg.files.size(); ++k) {
      std::ifstream in(dir / svg.files[k]);
      std::stringstream s;
      s << in.rdbuf();
      std::string text = s.str();
      const size_t start = text.find("<svg");
      if (start == std::string::npos) continue;
      text = text.substr(start);
      const std::string prefix = fmt::format("f{}_{}_", count_, k);
      for (const char* quote : {"\"", "'"}) {
        text = ReplaceAll(text, std::string("id=") + quote, "id=" + (quote + prefix));
        text = ReplaceAll(text, std::string("href=") + quote + "#",
                          "href=" + (quote + ("#" + prefix)));
      }
      text = ReplaceAll(text, "url(#", "url(#" + prefix);
      const std::string caption = k < captions.size() ? captions[k] : svg.files[k];
      html += "<figure>" + text + "<figcaption>" + Esc(caption) + "</figcaption></figure>\n";
      ++drawn_;
    }
    return html;
  }
  int drawn() const { return drawn_; }

 private:
  static std::string ReplaceAll(std::string s, const std::string& from, const std::string& to) {
    for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) {
      s.replace(p, from.size(), to);
    }
    return s;
  }
  fs::path tmp_;
  int count_ = 0, drawn_ = 0;
};

// ---- the results found --------------------------------------------------------------------

// One row of the tuned-results table: tracking, effort, robustness and step resolution.
struct TunedRow {
  std::string source, verdict;
  double cost = NAN, ise = NAN, s1_tail = NAN, max_u = NAN, tv_u = NAN;
  std::string effort_note;  // when the nominal metrics are not in the directory
  json gains;               // the gain file's JSON (to find its yield in a sampling study)
  std::string training_yield, yield, step = "-";
};

struct Report {
  fs::path root;
  std::string toc, body;
  std::vector<TunedRow> tuned;
  // Yields of sampling studies by the JSON of the gain set they ran: (text, source).
  std::vector<std::pair<json, std::string>> yields;
  int sections = 0;
  Figures figures;

  std::string Rel(const fs::path& dir) const {
    const fs::path r = fs::relative(dir, root);
    return r.empty() || r == "." ? std::string(".") : r.string();
  }
  void Section(const fs::path& dir, const std::string& kind, const std::string& html) {
    const std::string id = fmt::format("s{}", ++sections);
    toc += fmt::format("<li><a href=\"#{}\">{}</a> <span class=\"kind\">{}</span></li>\n", id,
                       Esc(Rel(dir)), Esc(kind));
    body +=
        fmt::format("<section id=\"{}\"><h2>{} <span class=\"kind\">{}</span></h2>\n{}</section>\n",
                    id, Esc(Rel(dir)), Esc(kind), html);
  }
};

std::string StepText(const json& step) {
  if (!step.is_object() || !step.contains("resolved")) return "-";
  const double u = Number(step, "u_peak_rel_diff");
  std::string worst;
  if (step.contains("metrics") && step["metrics"].is_object()) {
    for (const auto& [name, v] : step["metrics"].items()) {
      if (v.is_array() && v.size() == 3 && v[2].is_number()) {
        worst += fmt::format(", {} off by {:.2g}%", name, 100 * v[2].get<double>());
      }
    }
  }
  return fmt::format("{} (h {} vs h/2: u off by {:.2g}%{})",
                     step["resolved"].get<bool>() ? "resolved" : "UNRESOLVED",
                     Num(Number(step, "h")), 100 * u, worst);
}

std::string ProvenanceHtml(const json& p) {
  std::vector<std::vector<std::string>> rows;
  for (const char* key : {"created_utc", "fotune", "case", "optimizer", "seed", "evaluations",
                          "wall_time_s", "constraints", "verdict"}) {
    if (!p.contains(key)) continue;
    if (p[key].is_object()) {
      Flatten(p[key], key, rows);
    } else {
      rows.push_back({Esc(key), Cell(p[key])});
    }
  }
  if (p.contains("objective") && p["objective"].contains("definition")) {
    const json& d = p["objective"]["definition"];
    if (d.contains("description")) rows.push_back({"objective", Cell(d["description"])});
  }
  return "<details><summary>Provenance</summary>" + Table({"field", "value"}, rows, "kv") +
         "</details>\n";
}

std::string MarginsHtml(const json& margins) {
  if (!margins.is_object() || margins.empty()) return "";
  std::vector<std::vector<std::string>> rows;
  for (const auto& [name, v] : margins.items()) {
    const double m = v.is_number() ? v.get<double>() : NAN;
    rows.push_back(
        {Esc(name), Num(m),
         m > 0 ? "<span class=\"ok\">holds</span>" : "<span class=\"bad\">FAILS</span>"});
  }
  return "<h3>Margins (normalised; &gt; 0 holds)</h3>" +
         Table({"condition or limit", "margin", "verdict"}, rows);
}

const std::vector<std::pair<std::string, std::string>>& KeyMetrics() {
  static const std::vector<std::pair<std::string, std::string>> m = {
      {"ise", "ISE"},
      {"iae", "IAE"},
      {"max_abs_s1_tail", "tail max |S1|"},
      {"rms_s1_tail", "tail RMS |S1|"},
      {"max_abs_u", "max |u|"},
      {"tv_u", "TV(u) (chatter)"},
      {"control_energy", "integral u^2"},
      {"settling_time_s", "settling time [s]"}};
  return m;
}

// -- simulate -----------------------------------------------------------------------------

int TraceOrder(const fs::path& trace) {
  std::ifstream in(trace);
  std::string header;
  std::getline(in, header);
  int n = 0;
  for (const auto& c : SplitCsvLine(header)) {
    if (c.size() > 1 && c[0] == 'x' && std::isdigit(static_cast<unsigned char>(c[1]))) ++n;
  }
  return n;
}

void AddSimulate(Report& r, const fs::path& dir) {
  const json m = ReadJson(dir / "metrics.json");
  std::string html;
  const bool free = m.value("filter", std::string()).find("free") != std::string::npos;
  std::vector<std::vector<std::string>> prov;
  for (const char* key : {"case", "filter", "T", "h", "method", "history", "status", "diverged"}) {
    if (m.contains(key)) prov.push_back({key, Cell(m[key])});
  }
  html += Table({"run", "value"}, prov, "kv");
  const bool compare = fs::exists(dir / "compare_metrics.json");
  const json cm = compare ? ReadJson(dir / "compare_metrics.json") : json();
  if (!free) {
    std::vector<std::vector<std::string>> rows;
    for (const auto& [key, label] : KeyMetrics()) {
      std::vector<std::string> row = {Esc(label), Num(Number(m, key))};
      if (compare) row.push_back(Num(Number(cm, key)));
      rows.push_back(row);
    }
    std::vector<std::string> head = {"metric", "this run"};
    if (compare) head.push_back("--compare-with " + Cell(cm.value("gains", json())));
    html += "<h3>Tracking and effort</h3>" + Table(head, rows);
    if (compare) {
      // The compared gain set (the paper's in the main job) joins the gain-set table; its file,
      // when it can still be read (from here or from the results' parent), finds its yield.
      TunedRow row;
      const std::string file = cm.value("gains", std::string());
      row.source = fmt::format("{} (--compare-with {})", r.Rel(dir), file);
      row.verdict = "base gains";
      row.ise = Number(cm, "ise");
      row.s1_tail = Number(cm, "max_abs_s1_tail");
      row.max_u = Number(cm, "max_abs_u");
      row.tv_u = Number(cm, "tv_u");
      for (const fs::path& candidate : {fs::path(file), r.root.parent_path() / file}) {
        std::error_code ec;
        if (!file.empty() && fs::is_regular_file(candidate, ec)) {
          std::ifstream in(candidate);
          row.gains = json::parse(in, nullptr, false);
          if (row.gains.is_discarded()) row.gains = json();
          break;
        }
      }
      r.tuned.insert(r.tuned.begin(), row);
    }
  }
  if (fs::exists(dir / "trace.csv")) {
    const int n = TraceOrder(dir / "trace.csv");
    if (free) {
      html += r.figures.Draw(dir, FreeAttractorFigures(), {"Free plant (Figure 1)"});
    } else if (n > 0) {
      studies::GnuplotFigures all = ClosedLoopFigures(n);
      html += r.figures.Draw(
          dir, all,
          {"States and observer estimates (Figure 2)", "Norms of the fuzzy weights (Figure 3)",
           "Bound estimates (Figure 4)", "Tracking y, y_d (Figure 5)", "Control u (Figure 6)"});
    }
    if (compare && fs::exists(dir / "compare_trace.csv") && n > 0) {
      const Csv head = ReadCsv(dir / "compare_trace.csv");
      studies::GnuplotFigures f{studies::kStudyPlotPreamble, {}};
      const int s1 = head.Column("S1") + 1, u = head.Column("u") + 1;
      if (s1 > 0 && u > 0) {
        studies::AddOverlayFigure(
            {{"trace.csv", s1, u, fmt::format("this run (ISE {})", Num(Number(m, "ise")))},
             {"compare_trace.csv", s1, u,
              fmt::format("--compare-with (ISE {})", Num(Number(cm, "ise")))}},
            "S_1 and u of two gain sets", f);
        html += "<h3>Overlay: tuned against the compared gains</h3>" +
                r.figures.Draw(dir, f, {"S1 and u of this run against --compare-with"});
      }
    }
  }
  r.Section(dir, free ? "simulate (free plant)" : "simulate", html);
}

void AddFilterComparison(Report& r, const fs::path& dir) {
  const json c = ReadJson(dir / "comparison.json");
  std::vector<std::string> head = {"metric"};
  std::vector<const json*> runs;
  for (const auto& [name, v] : c.items()) {
    if (!v.is_object()) continue;
    head.push_back(Esc(name));
    runs.push_back(&v);
  }
  std::vector<std::vector<std::string>> rows;
  for (const auto& [key, label] : KeyMetrics()) {
    std::vector<std::string> row = {Esc(label)};
    for (const json* v : runs) row.push_back(Num(Number(*v, key)));
    rows.push_back(row);
  }
  r.Section(dir, "filter comparison", Table(head, rows));
}

void AddCheck(Report& r, const fs::path& dir) {
  const json c = ReadJson(dir / "check.json");
  std::vector<std::vector<std::string>> rows;
  for (const auto& [name, v] : c.items()) {
    if (v.is_number()) {
      rows.push_back({Esc(name), Num(v.get<double>()), ""});
    } else if (v.is_array() && !v.empty() && v[0].is_number()) {
      for (size_t i = 0; i < v.size(); ++i) {
        const double m = v[i].get<double>();
        rows.push_back(
            {Esc(fmt::format("{}{}", name, i + 1)), Num(m),
             m > 0 ? "<span class=\"ok\">holds</span>" : "<span class=\"bad\">FAILS</span>"});
      }
    } else if (v.is_boolean()) {
      rows.push_back({Esc(name), Cell(v), ""});
    }
  }
  r.Section(
      dir, "stability conditions (check.json)",
      "<p>Verdict: " +
          std::string(c.value("all_hold", false) ? "<span class=\"ok\">every condition holds</span>"
                                                 : "<span class=\"bad\">a condition fails</span>") +
          "</p>" + Table({"quantity", "value", "verdict"}, rows));
}

// The tables `fotune verify` printed (saved as NAME.txt beside its --csv NAME.csv, as the main
// job does), verbatim.
void AddVerify(Report& r, const fs::path& dir) {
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
  if (files.empty()) return;
  std::sort(files.begin(), files.end());
  std::string html;
  for (const auto& f : files) {
    std::ifstream in(f);
    std::stringstream text;
    text << in.rdbuf();
    html += "<h3>" + Esc(f.filename().string()) + "</h3><pre>" + Esc(text.str()) + "</pre>\n";
  }
  r.Section(dir, "solver verification (fotune verify)", html);
}

// -- tune ---------------------------------------------------------------------------------

void AddTune(Report& r, const fs::path& dir) {
  const json s = ReadJson(dir / "summary.json");
  const json gains =
      fs::exists(dir / "best_gains.json") ? ReadJson(dir / "best_gains.json") : json();
  const json p = Obj(s, "provenance");
  std::string html;
  html += Table({"tuning", "value"},
                {{"optimizer", Cell(s.value("optimizer", json()))},
                 {"termination", Cell(s.value("termination", json()))},
                 {"verdict", Cell(s.value("verdict", json()))},
                 {"evaluations", Cell(s.value("evaluations", json()))},
                 {"start cost", Cell(s.value("start_cost", json()))},
                 {"best cost", Cell(s.value("best_cost", json()))},
                 {"step check", Esc(StepText(p.value("step_check", json())))}},
                "kv");
  TunedRow row;
  row.source = r.Rel(dir);
  row.verdict = s.value("verdict", std::string());
  row.cost = Number(s, "best_cost");
  row.step = StepText(p.value("step_check", json()));
  row.gains = gains;
  const Csv history = ReadCsv(dir / "history.csv");
  const int cost = history.Column("cost"), feasible = history.Column("feasible");
  int best = -1;
  for (size_t k = 0; k < history.rows.size(); ++k) {
    if (history.Value(k, cost) == row.cost && (best < 0 || history.Value(k, feasible) == 1)) {
      best = static_cast<int>(k);
    }
  }
  if (best >= 0) {
    const auto b = static_cast<size_t>(best);
    row.ise = history.Value(b, history.Column("ise"));
    row.s1_tail = history.Value(b, history.Column("max_abs_s1_tail"));
    row.max_u = history.Value(b, history.Column("max_abs_u"));
    row.tv_u = history.Value(b, history.Column("tv_u"));
    std::vector<std::vector<std::string>> rows;
    const size_t start = 0;
    for (const auto& [key, label] : KeyMetrics()) {
      const int c = history.Column(key);
      rows.push_back({Esc(label), Num(history.Value(start, c)), Num(history.Value(b, c))});
    }
    html += "<h3>Tracking and effort (over the objective's window)</h3>" +
            Table({"metric", "start (evaluation 1)",
                   fmt::format("best (evaluation {})", history.Text(b, 0))},
                  rows);
  } else {
    row.effort_note = "history.csv lacks the best evaluation";
  }
  html += MarginsHtml(p.value("margins", json()));
  studies::GnuplotFigures f{studies::kStudyPlotPreamble, {}};
  std::vector<std::string> captions;
  if (fs::exists(dir / "history.csv")) {
    studies::AddConvergenceFigure(
        {"history.csv", 1, 2, 4,
         fmt::format("Cost per evaluation of {}", s.value("optimizer", std::string()))},
        f);
    captions.push_back("Convergence (history.csv)");
  }
  const Csv overlay = ReadCsv(dir / "overlay.csv");
  if (overlay.Column("S1_tuned") > 0) {
    studies::AddOverlayFigure(
        {{"overlay.csv", 2, 3, "base gains"}, {"overlay.csv", 4, 5, "tuned gains"}},
        "Base against tuned gains", f);
    captions.push_back("Base against tuned gains: S1 and u (overlay.csv)");
  }
  html += r.figures.Draw(dir, f, captions);
  html += ProvenanceHtml(p);
  r.tuned.push_back(row);
  r.Section(dir, "tune", html);
}

// -- studies ------------------------------------------------------------------------------

double Horizon(const json& header) {
  const json& d = header["definition"];
  if (d.contains("study") && d["study"].contains("horizon_s"))
    return Number(d["study"], "horizon_s");
  if (d.contains("inputs") && d["inputs"].contains("study.case")) {
    return Number(d["inputs"]["study.case"], "horizon_s");
  }
  return NAN;
}

std::vector<std::pair<std::string, double>> PassOf(const json& section) {
  std::vector<std::pair<std::string, double>> pass;
  if (section.contains("pass") && section["pass"].is_object()) {
    for (const auto& [k, v] : section["pass"].items()) {
      if (v.is_number()) pass.emplace_back(k, v.get<double>());
    }
  }
  return pass;
}

std::string YieldText(const json& v) {
  if (!v.contains("yield")) return "-";
  std::string ci;
  if (v.contains("yield_ci95") && v["yield_ci95"].is_array() && v["yield_ci95"].size() == 2) {
    ci = fmt::format(" (95% CI {}-{})", Num(v["yield_ci95"][0].get<double>()),
                     Num(v["yield_ci95"][1].get<double>()));
  }
  return fmt::format("{}/{} = {}{}", v.value("passed", 0), v.value("samples", 0),
                     Num(Number(v, "yield")), ci);
}

std::string SampleTable(const std::vector<std::pair<std::string, const json*>>& variants) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& [name, v] : variants) {
    std::vector<std::string> row = {Esc(name), Esc(YieldText(*v))};
    for (const char* metric : {"ise", "max_abs_s1_tail", "max_abs_u", "tv_u"}) {
      const json& st = (*v).contains("metrics") && (*v)["metrics"].contains(metric)
                           ? (*v)["metrics"][metric]
                           : json();
      row.push_back(st.is_object() ? fmt::format("{} [{}, {}]", Num(Number(st, "median")),
                                                 Num(Number(st, "q05")), Num(Number(st, "q95")))
                                   : "-");
    }
    rows.push_back(row);
  }
  return Table(
      {"gains", "yield (pass)", "ISE median [q05, q95]", "tail max |S1|", "max |u|", "TV(u)"},
      rows);
}

std::string PassHtml(const std::vector<std::pair<std::string, double>>& pass) {
  std::string s;
  for (const auto& [k, v] : pass)
    s += fmt::format("{}{} &lt;= {}", s.empty() ? "" : ", ", Esc(k), Num(v));
  return "<p>Pass: " + (s.empty() ? std::string("no bound") : s) + ", and no divergence.</p>\n";
}

std::string StudyProvenance(const json& header) {
  std::vector<std::vector<std::string>> rows = {
      {"study", Cell(header.value("study", json()))},
      {"fingerprint", Cell(header.value("fingerprint", json()))},
      {"seed", Cell(header.value("seed", json()))},
      {"trials", Cell(header.value("trial_count", json()))}};
  const json& st = header["definition"].value("study", json::object());
  for (const char* key : {"kind", "description", "case", "gains", "space", "objective"}) {
    if (st.contains(key)) rows.push_back({key, Cell(st[key])});
  }
  return "<details><summary>Provenance</summary>" + Table({"field", "value"}, rows, "kv") +
         "</details>\n";
}

void AddMonteCarlo(Report& r, const fs::path& dir, const json& header, const json& summary) {
  const json result = Obj(summary, "result");
  const json& sec = header["definition"]["study"].value("montecarlo", json::object());
  const auto pass = PassOf(sec);
  std::string html = PassHtml(pass) + SampleTable({{"study gains", &result}});
  studies::GnuplotFigures f =
      studies::EnvelopesFigure({{"envelope.csv", "samples"}}, pass, Horizon(header));
  studies::AddTrialsHistogram(dir, "metrics.ise", f);
  html += r.figures.Draw(
      dir, f, {"S1 envelope over the samples with the pass bounds", "ISE over the samples"});
  if (header["definition"]["inputs"].contains("study.gains")) {
    r.yields.emplace_back(header["definition"]["inputs"]["study.gains"],
                          YieldText(result) + " (" + r.Rel(dir) + ")");
  }
  r.Section(dir, "study: montecarlo", html + StudyProvenance(header));
}

void AddCompare(Report& r, const fs::path& dir, const json& header, const json& summary) {
  const json result = Obj(summary, "result");
  const json& sec = header["definition"]["study"].value("compare", json::object());
  const auto pass = PassOf(sec);
  std::vector<std::pair<std::string, const json*>> variants;
  std::vector<studies::EnvelopeCurve> curves;
  const json& inputs = header["definition"].value("inputs", json::object());
  const json& vs = sec.value("variants", json::array());
  for (size_t k = 0; k < vs.size(); ++k) {
    const std::string name = vs[k].value("name", std::string());
    if (!result.contains(name)) continue;
    variants.emplace_back(name, &result[name]);
    if (fs::exists(dir / fmt::format("envelope_{}.csv", name))) {
      curves.push_back({fmt::format("envelope_{}.csv", name), name});
    }
    const std::string key = fmt::format("study.compare.variants[{}].gains", k);
    const json& g = inputs.contains(key) ? inputs[key] : inputs.value("study.gains", json());
    if (vs[k].value("filter", std::string("nonlinear")) == "nonlinear" && !g.is_null()) {
      r.yields.emplace_back(g, YieldText(result[name]) + " (" + r.Rel(dir) + ", " + name + ")");
    }
  }
  std::string html = PassHtml(pass) + SampleTable(variants);
  if (!curves.empty()) {
    html += r.figures.Draw(dir, studies::EnvelopesFigure(curves, pass, Horizon(header)),
                           {"S1 envelopes by variant with the pass bounds"});
  }
  r.Section(dir, "study: compare", html + StudyProvenance(header));
}

// Parallel coordinates of the columns of `csv` whose names start with `prefix` (the gains),
// one line per row where `keep` holds, coloured by `colour_column`.
std::string Parallel(Report& r, const fs::path& dir, const Csv& csv, const std::string& prefix,
                     const std::vector<std::string>& exclude, const std::string& colour_column,
                     bool log_colour, const std::function<bool(size_t)>& keep,
                     const std::string& title) {
  std::vector<int> cols;
  std::vector<std::string> names;
  for (size_t c = 0; c < csv.header.size(); ++c) {
    const std::string& h = csv.header[c];
    if (h.rfind(prefix, 0) != 0) continue;
    if (std::find(exclude.begin(), exclude.end(), h) != exclude.end()) continue;
    cols.push_back(static_cast<int>(c));
    names.push_back(h.substr(prefix.size()));
  }
  std::vector<std::vector<double>> rows;
  std::vector<double> colour;
  for (size_t k = 0; k < csv.rows.size(); ++k) {
    if (!keep(k)) continue;
    std::vector<double> row;
    for (int c : cols) row.push_back(csv.Value(k, c));
    rows.push_back(row);
    const double v = csv.Value(k, csv.Column(colour_column));
    colour.push_back(log_colour ? (v > 0 ? std::log10(v) : NAN) : v);
  }
  if (rows.empty() || names.empty()) return "";
  studies::GnuplotFigures f{studies::kStudyPlotPreamble, {}};
  studies::AddParallelCoordinates(names, rows, colour,
                                  log_colour ? "log10 " + colour_column : colour_column, title,
                                  "parallel.png", f);
  return r.figures.Draw(dir, f, {title});
}

// What a multistart trial's result implies about its nominal metrics: the ISE when the objective
// is a nominal ISE over [0, T] alone (its part "ise"), and the value of every limit from its
// margin (max - value) / max. NaN where the objective does not give it.
struct Implied {
  double ise = NAN, max_u = NAN, tv_u = NAN;
};
Implied ImpliedMetrics(const json& objective,
                       const std::function<double(const std::string&)>& get) {
  Implied m;
  if (!objective.is_object() || objective.contains("robust")) return m;
  const json window = Obj(objective, "window");
  const bool whole = !window.contains("begin_s") || Number(window, "begin_s") == 0;
  const json& terms = objective.value("terms", json::array());
  if (whole && terms.is_array() && terms.size() == 1 && terms[0].value("metric", "") == "ise" &&
      !window.contains("end_s")) {
    m.ise = get("parts.ise");
  }
  for (const json& limit : objective.value("limits", json::array())) {
    const std::string metric = limit.value("metric", std::string());
    const double max = Number(limit, "max"), margin = get("margins." + metric);
    if (!(max > 0) || !std::isfinite(margin) || !whole || limit.contains("min")) continue;
    if (metric == "max_abs_u") m.max_u = max * (1 - margin);
    if (metric == "tv_u") m.tv_u = max * (1 - margin);
  }
  return m;
}

void AddMultistart(Report& r, const fs::path& dir, const json& header, const json& summary) {
  const json result = Obj(summary, "result");
  const Csv trials = ReadCsv(dir / "trials.csv");
  std::string html;
  std::vector<std::vector<std::string>> rows;
  const std::vector<std::string> cols = {"trial",    "optimizer",   "start_cost", "cost",
                                         "feasible", "evaluations", "yield"};
  std::vector<std::string> head;
  for (const auto& c : cols) {
    if (trials.Column(c) >= 0) head.push_back(Esc(c));
  }
  for (size_t k = 0; k < trials.rows.size(); ++k) {
    std::vector<std::string> row;
    for (const auto& c : cols) {
      const int i = trials.Column(c);
      if (i < 0) continue;
      const double v = trials.Value(k, i);
      row.push_back(c != "optimizer" && c != "feasible" && std::isfinite(v)
                        ? Num(v)
                        : Esc(trials.Text(k, i)));
    }
    rows.push_back(row);
  }
  html += fmt::format("<p>{} feasible of {} trials; best trial {}.</p>\n",
                      Cell(result.value("feasible_trials", json())), trials.rows.size(),
                      Cell(result.value("best_trial", json())));
  html += "<h3>Trials</h3>" + Table(head, rows);
  if (fs::exists(dir / "best_gains.json")) {
    const json g = ReadJson(dir / "best_gains.json");
    const json p = Obj(g, "provenance");
    TunedRow row;
    row.source = r.Rel(dir) + " (best trial)";
    row.verdict = p.value("verdict", std::string());
    row.cost = result.contains("best") ? Number(result["best"], "cost") : NAN;
    row.step = StepText(p.value("step_check", json()));
    row.gains = g;
    const json objective = Obj(header["definition"]["inputs"], "study.objective");
    const json best = Obj(result, "best");
    const Implied m = ImpliedMetrics(objective, [&](const std::string& key) {
      const size_t dot = key.find('.');
      return Number(Obj(best, key.substr(0, dot)), key.substr(dot + 1));
    });
    row.ise = m.ise;
    row.max_u = m.max_u;
    row.tv_u = m.tv_u;
    if (std::isfinite(m.ise) || std::isfinite(m.max_u)) {
      row.source += " [ISE: the objective's part; max |u|, TV(u): from the limits' margins]";
    }
    if (p.contains("robust")) {
      row.training_yield =
          fmt::format("{} over {} training scenarios", Num(Number(p["robust"], "yield")),
                      Cell(p["robust"].value("scenarios", json())));
    }
    r.tuned.push_back(row);
    html += "<h3>Best gain set (best_gains.json)</h3>" +
            Table({"field", "value"},
                  {{"verdict", Esc(row.verdict)},
                   {"cost", Num(row.cost)},
                   {"step check", Esc(row.step)},
                   {"training yield", row.training_yield.empty() ? "-" : Esc(row.training_yield)}},
                  "kv") +
            MarginsHtml(p.value("margins", json()));
  }
  studies::GnuplotFigures f{studies::kStudyPlotPreamble, {}};
  std::vector<std::string> captions;
  if (fs::exists(dir / "convergence.csv")) {
    studies::AddConvergenceFigure({"convergence.csv", 2, 3, 4, "Convergence of every trial"}, f);
    captions.push_back("Convergence of every trial (convergence.csv)");
  }
  html += r.figures.Draw(dir, f, captions);
  const int ok = trials.Column("ok");
  {
    // The trials' trade-off between ISE (the objective's part) and max |u| (from its limit),
    // where the objective gives both.
    const json objective = Obj(header["definition"]["inputs"], "study.objective");
    std::vector<std::vector<double>> points;
    for (size_t k = 0; k < trials.rows.size(); ++k) {
      if (trials.Text(k, ok) != "true") continue;
      const Implied m = ImpliedMetrics(
          objective, [&](const std::string& key) { return trials.Value(k, trials.Column(key)); });
      if (!std::isfinite(m.ise) || !std::isfinite(m.max_u)) continue;
      points.push_back(
          {m.max_u, m.ise, trials.Text(k, trials.Column("feasible")) == "true" ? 1.0 : 0.0});
    }
    studies::GnuplotFigures f{studies::kStudyPlotPreamble, {}};
    studies::AddTradeOffFigure("max_abs_u (from the limit's margin)", "ise (the objective's part)",
                               points, "The trials' tuned points: ISE against max |u|",
                               "tradeoff.png", f);
    html += r.figures.Draw(dir, f, {"The trials' ISE against max |u| (each trial's best point)"});
  }
  html += Parallel(
      r, dir, trials, "parameters.", {}, "cost", /*log_colour=*/true,
      [&](size_t k) { return trials.Text(k, ok) == "true"; },
      "Parallel coordinates of the trials' tuned gains, coloured by log10 cost");
  r.Section(dir, "study: multistart", html + StudyProvenance(header));
}

void AddPareto(Report& r, const fs::path& dir, const json& header, const json& summary) {
  const json result = Obj(summary, "result");
  const Csv front = ReadCsv(dir / "pareto.csv");
  std::string html;
  const json& hv = result.value("hypervolume", json::object());
  html += fmt::format(
      "<p>{} nondominated feasible points of {} evaluations (method {}); hypervolume {}.</p>\n",
      Cell(result.value("front_size", json())), Cell(result.value("evaluations", json())),
      Cell(result.value("method", json())), Cell(hv.value("value", json())));
  std::vector<std::vector<std::string>> rows;
  for (size_t k = 0; k < front.rows.size(); ++k) {
    const std::string point = front.Text(k, front.Column("point"));
    json step;
    const fs::path pj = dir / "front" / fmt::format("point_{}.json", point);
    if (point.find_first_not_of("0123456789") == std::string::npos && fs::exists(pj)) {
      step = ReadJson(pj).value("provenance", json::object()).value("step_check", json());
    }
    rows.push_back({Esc(point), Num(front.Value(k, front.Column("ise"))),
                    Num(front.Value(k, front.Column("max_abs_s1_tail"))),
                    Num(front.Value(k, front.Column("max_abs_u"))),
                    Num(front.Value(k, front.Column("tv_u"))), Esc(StepText(step))});
  }
  html += "<h3>Front points</h3>" +
          Table({"point", "ISE", "tail max |S1|", "max |u|", "TV(u)", "step check"}, rows);
  html += r.figures.Draw(dir, studies::ParetoFrontFigure(summary), {"Pareto front"});
  // The gain columns: after the last margin column.
  int first_gain = -1;
  for (size_t c = 0; c < front.header.size(); ++c) {
    if (front.header[c].rfind("margin.", 0) == 0) first_gain = static_cast<int>(c) + 1;
  }
  if (first_gain > 0) {
    Csv gains = front;
    gains.header.assign(front.header.begin(), front.header.end());
    for (size_t c = static_cast<size_t>(first_gain); c < gains.header.size(); ++c) {
      gains.header[c] = "gain:" + gains.header[c];
    }
    html += Parallel(
        r, dir, gains, "gain:", {}, "ise", /*log_colour=*/false, [](size_t) { return true; },
        "Parallel coordinates of the front's gains, coloured by ISE");
  }
  r.Section(dir, "study: pareto", html + StudyProvenance(header));
}

void AddSweep(Report& r, const fs::path& dir, const json& header, const json& summary) {
  std::vector<std::vector<std::string>> rows;
  const json result = Obj(summary, "result");
  for (const auto& [k, v] : result.items()) {
    if (!v.is_array()) rows.push_back({Esc(k), Cell(v)});
  }
  std::string html = Table({"result", "value"}, rows, "kv");
  const std::vector<studies::SweepAxis> axes = studies::SweepAxesOf(result);
  if (!axes.empty() && fs::exists(dir / "sweep_grid.csv")) {
    const std::vector<std::string> captions =
        axes.size() == 2 ? std::vector<std::string>{"Cost over the grid",
                                                    "Smallest condition margin over the grid"}
                         : std::vector<std::string>{"Cost and smallest margin along the axis"};
    html += r.figures.Draw(dir, studies::SweepFigures(axes), captions);
  }
  r.Section(dir, "study: sweep", html + StudyProvenance(header));
}

// ---- discovery --------------------------------------------------------------------------

void AddResults(Report& r, const fs::path& dir) {
  if (fs::exists(dir / "trials.jsonl") && fs::exists(dir / "summary.json")) {
    json header = ReadFirstLineJson(dir / "trials.jsonl");
    if (header.is_object() && header.contains("fotune_journal") && header.contains("definition")) {
      header["definition"] = Obj(header, "definition");
      header["definition"]["study"] = Obj(header["definition"], "study");
      header["definition"]["inputs"] = Obj(header["definition"], "inputs");
      const json summary = ReadJson(dir / "summary.json");
      const std::string kind =
          header["definition"].value("study", json::object()).value("kind", std::string());
      if (kind == "montecarlo") AddMonteCarlo(r, dir, header, summary);
      if (kind == "compare") AddCompare(r, dir, header, summary);
      if (kind == "multistart") AddMultistart(r, dir, header, summary);
      if (kind == "pareto") AddPareto(r, dir, header, summary);
      if (kind == "sweep") AddSweep(r, dir, header, summary);
      return;
    }
  }
  if (fs::exists(dir / "summary.json") && fs::exists(dir / "history.csv")) AddTune(r, dir);
  if (fs::exists(dir / "metrics.json")) AddSimulate(r, dir);
  if (fs::exists(dir / "comparison.json")) AddFilterComparison(r, dir);
  if (fs::exists(dir / "check.json")) AddCheck(r, dir);
  AddVerify(r, dir);
}

// The results of `dir`; a result file whose content is not what fotune writes is bad input
// naming the directory.
void AddDirectory(Report& r, const fs::path& dir) {
  try {
    AddResults(r, dir);
  } catch (const json::exception& e) {
    throw UsageError(fmt::format("{}: a result file there does not hold what fotune writes ({})",
                                 dir.string(), e.what()));
  }
}

void Walk(Report& r, const fs::path& dir, int depth) {
  AddDirectory(r, dir);
  if (depth >= 4) return;
  std::vector<fs::path> children;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_directory() && !e.is_symlink()) children.push_back(e.path());
  }
  std::sort(children.begin(), children.end());
  for (const auto& c : children) Walk(r, c, depth + 1);
}

std::string TunedTable(const Report& r) {
  std::vector<std::vector<std::string>> rows;
  for (const TunedRow& t : r.tuned) {
    std::string yield;
    for (const auto& [gains, text] : r.yields) {
      if (!t.gains.is_null() && gains == t.gains) yield += (yield.empty() ? "" : "; ") + text;
    }
    if (!t.training_yield.empty()) {
      yield += (yield.empty() ? "" : "; ") + ("training: " + t.training_yield);
    }
    const auto metric = [&](double v) {
      return std::isfinite(v) ? Num(v) : std::string("<span class=\"note\">-</span>");
    };
    const std::string note =
        t.effort_note.empty() ? "" : " <span class=\"note\">(" + Esc(t.effort_note) + ")</span>";
    rows.push_back({Esc(t.source) + note, Esc(t.verdict), Num(t.cost), metric(t.ise),
                    metric(t.s1_tail), metric(t.max_u), metric(t.tv_u),
                    yield.empty() ? "<span class=\"note\">no sampling study of these gains</span>"
                                  : Esc(yield),
                    Esc(t.step)});
  }
  return "<section id=\"tuned\"><h2>Gain sets</h2>\n<p>Every tuned (and compared) gain set with "
         "its "
         "tracking (ISE, tail error), effort (max |u|, total variation of u), robustness (yield "
         "of a montecarlo or compare study in this directory that ran the same gain file) and "
         "step resolution (the best point again at h/2).</p>\n" +
         Table({"result", "verdict", "cost", "ISE", "tail max |S1|", "max |u|", "TV(u)", "yield",
                "step check"},
               rows, "gainsets") +
         "<p class=\"note\">-: not in the directory (a multistart study keeps each trial's cost, "
         "the objective's parts and the margins, not its nominal metrics; with a robust objective "
         "they are over the scenarios).</p>\n</section>\n";
}

constexpr const char* kStyle = R"(
body{font-family:sans-serif;margin:1.5em auto;max-width:1200px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:2px solid #203060;padding-bottom:.2em;margin-top:2em}
.kind{font-size:.7em;color:#666;font-weight:normal}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em;max-width:100%}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top;overflow-wrap:anywhere}
th{background:#eef1f8}tbody tr:nth-child(even){background:#f8f8f8}
.ok{color:#207020}.bad{color:#b02020;font-weight:bold}.note{color:#777}
figure{margin:1em 0;display:inline-block;max-width:100%}
figure svg{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-size:.85em;color:#555}
pre{background:#f6f6f6;border:1px solid #ddd;padding:.5em;overflow-x:auto;font-size:.85em}
nav ul{columns:2}
table.gainsets td:nth-child(2){overflow-wrap:normal;min-width:9em}
table.gainsets td:nth-child(n+3):nth-child(-n+7),table.gainsets th:nth-child(n+3):nth-child(-n+7){white-space:nowrap}
)";

// The page's one inline script: counts what rendered and records it on <html> (the headless
// browser test reads data-rendered and data-error from the DOM dump; docs/report.md).
constexpr const char* kCheckScript = R"(<script>
window.addEventListener('error', function (e) {
  document.documentElement.setAttribute('data-error', String(e.message));
});
window.addEventListener('load', function () {
  document.documentElement.setAttribute('data-rendered',
    'svg:' + document.querySelectorAll('figure svg').length +
    ' tables:' + document.querySelectorAll('table').length +
    ' sections:' + document.querySelectorAll('section').length);
});
</script>
)";

int RunReport(const std::string& dir_arg) {
  const fs::path dir(dir_arg);
  std::error_code ec;
  if (dir_arg.empty() || !fs::is_directory(dir, ec)) {
    throw UsageError(fmt::format("DIR '{}': is not a directory", dir_arg));
  }
  Report r;
  r.root = fs::canonical(dir);
  Walk(r, r.root, 0);
  if (r.sections == 0) {
    throw UsageError(fmt::format(
        "DIR '{}': holds no fotune result (looked for metrics.json of simulate, summary.json with "
        "history.csv of tune, trials.jsonl with summary.json of a study, check.json, in it and "
        "its subdirectories); nothing written",
        dir_arg));
  }
  std::string page = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n";
  page += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  page += "<title>fotune report: " + Esc(r.root.filename().string()) + "</title>\n";
  page += std::string("<style>") + kStyle + "</style>\n" + kCheckScript + "</head><body>\n";
  page += "<h1>fotune report: " + Esc(r.root.string()) + "</h1>\n";
  page += fmt::format(
      "<p>{} results, {} figures. Written by fotune report (fotune 0.1.0) from the "
      "files in this directory; figures drawn by gnuplot (svg terminal).</p>\n",
      r.sections, r.figures.drawn());
  page += "<nav><h2>Contents</h2><ul>\n";
  if (!r.tuned.empty()) page += "<li><a href=\"#tuned\">Gain sets</a></li>\n";
  page += r.toc + "</ul></nav>\n";
  if (!r.tuned.empty()) page += TunedTable(r);
  page += r.body + "</body></html>\n";
  WriteFileAtomically(r.root / "report.html", page);
  fmt::print("wrote {}/report.html ({} results, {} figures)\n", dir_arg, r.sections,
             r.figures.drawn());
  return kExitOk;
}

}  // namespace

std::function<int()> AddReportCommand(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "report",
      "Write DIR/report.html: every fotune result in DIR (simulate, tune, study, Pareto, or the "
      "main job's results/) on one self-contained page; see docs/report.md");
  cmd->add_option("dir", *dir, "directory of fotune results")->required();
  return [cmd, dir]() { return cmd->parsed() ? RunReport(*dir) : -1; };
}

}  // namespace fotune::cli
