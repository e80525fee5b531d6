#include "studies/kinds/report_util.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

namespace fotune::studies::report {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
thread_local std::vector<std::string> files_read;
}  // namespace

json ReadJson(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::invalid_argument(fmt::format("{}: cannot open", file.string()));
  json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded())
    throw std::invalid_argument(fmt::format("{}: not valid JSON", file.string()));
  if (!j.is_object()) {
    throw std::invalid_argument(
        fmt::format("{}: (root): must be a JSON object, got {}", file.string(), j.type_name()));
  }
  files_read.push_back(file.string());
  return j;
}

std::string FilesRead() { return fmt::format("{}", fmt::join(files_read, ", ")); }

void ForgetFilesRead() { files_read.clear(); }

json ReadFirstLineJson(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  json j = json::parse(line, nullptr, false);
  if (j.is_discarded()) return json();
  files_read.push_back(file.string());
  return j;
}

int Csv::Column(const std::string& name) const {
  const auto it = std::find(header.begin(), header.end(), name);
  return it == header.end() ? -1 : static_cast<int>(it - header.begin());
}

double Csv::Value(size_t row, int column) const {
  const std::string s = Text(row, column);
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  return !s.empty() && end != s.c_str() ? v : NAN;
}

std::string Csv::Text(size_t row, int column) const {
  if (column < 0 || row >= rows.size() || static_cast<size_t>(column) >= rows[row].size())
    return "";
  return rows[row][static_cast<size_t>(column)];
}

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

std::string Num(double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : "n/a"; }

std::string Cell(const json& v) {
  if (v.is_null()) return "-";
  if (v.is_number()) return Num(v.get<double>());
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  return v.dump();
}

json Obj(const json& j, const std::string& key) {
  return j.is_object() && j.contains(key) && j[key].is_object() ? j[key] : json::object();
}

double Number(const json& j, const std::string& key) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : NAN;
}

void Flatten(const json& j, const std::string& prefix, std::vector<std::vector<ReportText>>& rows) {
  for (const auto& [k, v] : j.items()) {
    const std::string name = prefix.empty() ? k : prefix + "." + k;
    if (v.is_object()) {
      Flatten(v, name, rows);
    } else {
      rows.push_back({name, Cell(v)});
    }
  }
}

ReportSpan Verdict(double margin) {
  return margin > 0 ? ReportSpan{"holds", Tone::kOk} : ReportSpan{"FAILS", Tone::kBad};
}

std::string StepText(const json& step) {
  if (!step.is_object() || !step.contains("resolved") || !step["resolved"].is_boolean()) return "-";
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

void AddMargins(const json& margins, ReportSection& section, const json& tolerances) {
  if (!margins.is_object() || margins.empty()) return;
  ReportTable t{{"condition or limit", "margin", "verdict"}, {}, "", ""};
  bool any_tolerance = false;
  for (const auto& [name, v] : margins.items()) {
    const double m = v.is_number() ? v.get<double>() : NAN;
    const double tol =
        tolerances.is_object() && tolerances.contains(name) && tolerances[name].is_number()
            ? tolerances[name].get<double>()
            : 0.0;
    any_tolerance = any_tolerance || tol > 0;
    t.rows.push_back({name, Num(m), tol > 0 ? Verdict(m >= -tol ? 1.0 : -1.0) : Verdict(m)});
  }
  section.Heading(any_tolerance ? "Margins (normalised; > 0 holds, or >= -tol/bound with a tol)"
                                : "Margins (normalised; > 0 holds)");
  section.Table(std::move(t));
}

ReportTable StudyProvenance(const json& header) {
  ReportTable t{{"field", "value"},
                {{"study", Cell(header.value("study", json()))},
                 {"fingerprint", Cell(header.value("fingerprint", json()))},
                 {"seed", Cell(header.value("seed", json()))},
                 {"trials", Cell(header.value("trial_count", json()))}},
                "kv",
                "Provenance"};
  const json st = Obj(Obj(header, "definition"), "study");
  for (const char* key : {"kind", "description", "case", "gains", "space", "objective"}) {
    if (st.contains(key)) t.rows.push_back({key, Cell(st[key])});
  }
  return t;
}

double Horizon(const json& header) {
  const json d = Obj(header, "definition");
  const json study = Obj(d, "study");
  if (study.contains("horizon_s")) return Number(study, "horizon_s");
  return Number(Obj(Obj(d, "inputs"), "study.case"), "horizon_s");
}

std::vector<std::pair<std::string, double>> PassOf(const json& section) {
  std::vector<std::pair<std::string, double>> pass;
  const json bounds = Obj(section, "pass");  // kept: items() refers to it
  for (const auto& [k, v] : bounds.items()) {
    if (v.is_number()) pass.emplace_back(k, v.get<double>());
  }
  return pass;
}

std::string PassText(const std::vector<std::pair<std::string, double>>& pass) {
  std::string s;
  for (const auto& [k, v] : pass) s += fmt::format("{}{} <= {}", s.empty() ? "" : ", ", k, Num(v));
  return "Pass: " + (s.empty() ? std::string("no bound") : s) + ", and no divergence.";
}

std::string YieldText(const json& v) {
  if (!v.is_object() || !v.contains("yield")) return "-";
  std::string ci;
  const json& c = v.value("yield_ci95", json());
  if (c.is_array() && c.size() == 2 && c[0].is_number() && c[1].is_number()) {
    ci = fmt::format(" (95% CI {}-{})", Num(c[0].get<double>()), Num(c[1].get<double>()));
  }
  const auto count = [&](const char* key) {
    const json n = v.value(key, json(0));
    return n.is_number_integer() ? std::to_string(n.get<long long>()) : Cell(n);
  };
  return fmt::format("{}/{} = {}{}", count("passed"), count("samples"), Num(Number(v, "yield")),
                     ci);
}

ReportTable SampleTable(const std::vector<std::pair<std::string, json>>& variants) {
  ReportTable t{
      {"gains", "yield (pass)", "ISE median [q05, q95]", "tail max |S1|", "max |u|", "TV(u)"},
      {},
      "",
      ""};
  for (const auto& [name, v] : variants) {
    std::vector<ReportText> row = {name, YieldText(v)};
    const json metrics = Obj(v, "metrics");
    for (const char* metric : {"ise", "max_abs_s1_tail", "max_abs_u", "tv_u"}) {
      const json st = Obj(metrics, metric);
      row.push_back(st.empty() ? std::string("-")
                               : fmt::format("{} [{}, {}]", Num(Number(st, "median")),
                                             Num(Number(st, "q05")), Num(Number(st, "q95"))));
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

void AddParallel(const Csv& csv, const std::string& prefix, const std::string& colour_column,
                 bool log_colour, const std::function<bool(size_t)>& keep, const std::string& title,
                 ReportSection& section) {
  std::vector<int> cols;
  std::vector<std::string> names;
  for (size_t c = 0; c < csv.header.size(); ++c) {
    const std::string& h = csv.header[c];
    if (h.rfind(prefix, 0) != 0) continue;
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
  if (rows.empty() || names.empty()) return;
  GnuplotFigures f{kStudyPlotPreamble, {}};
  AddParallelCoordinates(names, rows, colour, log_colour ? "log10 " + colour_column : colour_column,
                         title, "parallel.png", f);
  section.Figures(std::move(f), {title});
}

}  // namespace fotune::studies::report
