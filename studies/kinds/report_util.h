// What the report builders share (the kinds' report functions and the front end's builders for
// other results): reading result files, numbers and JSON values as text, and the tables and
// figures more than one section shows. Plain text only (report_section.h).
#pragma once

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "studies/kinds/report_section.h"

namespace fotune::studies::report {

// ---- files

// The JSON object of `file`; throws std::invalid_argument "FILE: cannot open", "FILE: not valid
// JSON" or "FILE: (root): must be a JSON object, got TYPE". Notes the file for FilesRead().
nlohmann::json ReadJson(const std::filesystem::path& file);
// The files ReadJson read on this thread since the last ForgetFilesRead(), joined with ", ":
// the message of a result whose content is not what fotune writes names them.
std::string FilesRead();
void ForgetFilesRead();
// The first line of `file` as JSON (noted for FilesRead()); null when it is not (or no file).
nlohmann::json ReadFirstLineJson(const std::filesystem::path& file);

// A CSV file with a header line (RFC 4180 quotes); no file reads as no header and no rows.
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  // The 0-based column of `name`, or -1.
  int Column(const std::string& name) const;
  // The cell as a number; NaN when there is no such cell or it is not a number.
  double Value(size_t row, int column) const;
  // The cell's text; empty when there is no such cell.
  std::string Text(size_t row, int column) const;
};
std::vector<std::string> SplitCsvLine(const std::string& line);
Csv ReadCsv(const std::filesystem::path& file);

// ---- values as text

// 4 significant digits; "n/a" when not finite.
std::string Num(double v);
// A JSON value as page text: "-" for null, numbers by Num, strings as they are, yes/no.
std::string Cell(const nlohmann::json& v);
// j[key] when j is an object holding an object there, else an empty object.
nlohmann::json Obj(const nlohmann::json& j, const std::string& key);
// j[key] when j is an object holding a number there, else NaN.
double Number(const nlohmann::json& j, const std::string& key);
// Key/value rows of the scalars of an object (nested objects joined with '.').
void Flatten(const nlohmann::json& j, const std::string& prefix,
             std::vector<std::vector<ReportText>>& rows);
// "holds" (ok) when m > 0, else "FAILS" (bad).
ReportSpan Verdict(double margin);
// A step check's text ("resolved (h 0.01 vs h/2: u off by 0.1%, ise off by ...)"), "-" without.
std::string StepText(const nlohmann::json& step);

// The key metrics of the tracking tables: (metrics.json key, label).
const std::vector<std::pair<std::string, std::string>>& KeyMetrics();

// ---- shared blocks

// "Margins (normalised; > 0 holds)" and a row per margin; nothing when there is none.
// `tolerances` (provenance.margin_tolerances, optional): how far below 0 each margin may be and
// still hold (a limit's tol / bound).
void AddMargins(const nlohmann::json& margins, ReportSection& section,
                const nlohmann::json& tolerances = nlohmann::json());
// The study's provenance (folded): the journal header's name, fingerprint, seed and trial count,
// and the study file's kind, description and input files.
ReportTable StudyProvenance(const nlohmann::json& header);
// The study's horizon (its horizon_s, or the case's), NaN when neither is recorded.
double Horizon(const nlohmann::json& header);
// The pass rule of a sampling study's section (its "pass": metric -> upper bound).
std::vector<std::pair<std::string, double>> PassOf(const nlohmann::json& section);
// "Pass: max_abs_u <= 150, ..., and no divergence."
std::string PassText(const std::vector<std::pair<std::string, double>>& pass);
// "5/6 = 0.8333 (95% CI 0.4365-0.9699)" of a sampling summary; "-" without a yield.
std::string YieldText(const nlohmann::json& summary);
// The yield and metric spreads of each (name, sampling summary).
ReportTable SampleTable(const std::vector<std::pair<std::string, nlohmann::json>>& variants);

// Parallel coordinates of the columns of `csv` whose names start with `prefix` (the gains),
// one line per row where `keep` holds, coloured by `colour_column` (its log10 with
// `log_colour`); added to `section` titled `title`, nothing when no row or column is left.
void AddParallel(const Csv& csv, const std::string& prefix, const std::string& colour_column,
                 bool log_colour, const std::function<bool(size_t)>& keep, const std::string& title,
                 ReportSection& section);

}  // namespace fotune::studies::report
