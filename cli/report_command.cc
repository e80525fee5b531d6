// `fotune report DIR`: finds the results under DIR, asks each for its sections (a study's kind
// through studies::StudyReport, the other commands' results through report_sections.h), and
// writes them with the gain-set table as one page (html_page.h).
#include "cli/report_command.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/html_page.h"
#include "cli/output.h"
#include "cli/report_sections.h"
#include "studies/kinds/report_section.h"
#include "studies/kinds/report_util.h"
#include "tuning/export.h"

namespace fotune::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using studies::GainSetRow;
using studies::ReportPart;
using studies::ReportSpan;
using studies::ReportTable;
using studies::ReportText;
using studies::Tone;
using studies::report::Num;

struct Report {
  fs::path root;
  std::string toc, body;
  std::vector<GainSetRow> gain_sets;
  std::vector<studies::GainSetYield> yields;
  int sections = 0;
  FigureDrawer figures;

  std::string Rel(const fs::path& dir) const {
    const fs::path r = fs::relative(dir, root);
    return r.empty() || r == "." ? std::string(".") : r.string();
  }
  void Add(const fs::path& dir, const ReportPart& part) {
    for (const studies::ReportSection& section : part.sections) {
      const std::string id = fmt::format("s{}", ++sections);
      toc += fmt::format("<li><a href=\"#{}\">{}</a> <span class=\"kind\">{}</span></li>\n", id,
                         Esc(Rel(dir)), Esc(section.kind));
      body += fmt::format(
          "<section id=\"{}\"><h2>{} <span class=\"kind\">{}</span></h2>\n{}</section>\n", id,
          Esc(Rel(dir)), Esc(section.kind), SectionHtml(section, dir, figures));
    }
    for (const GainSetRow& row : part.gain_sets) {
      gain_sets.insert(row.first ? gain_sets.begin() : gain_sets.end(), row);
    }
    yields.insert(yields.end(), part.yields.begin(), part.yields.end());
  }
};

// ---- discovery --------------------------------------------------------------------------

void AddResults(Report& r, const fs::path& dir) {
  const std::string label = r.Rel(dir);
  ReportPart study = studies::StudyReport(dir, label);
  if (!study.sections.empty()) {
    r.Add(dir, study);
    return;
  }
  if (fs::exists(dir / "summary.json") && fs::exists(dir / "history.csv")) {
    r.Add(dir, TuneReport(dir, label));
  }
  if (fs::exists(dir / "metrics.json")) r.Add(dir, SimulateReport(dir, label, r.root));
  if (fs::exists(dir / "comparison.json")) r.Add(dir, FilterComparisonReport(dir));
  if (fs::exists(dir / "check.json")) r.Add(dir, CheckReport(dir));
  r.Add(dir, VerifyReport(dir));
}

// The results of `dir`; a result file that is not JSON, or whose content is not what fotune
// writes, is bad input naming it (or the directory).
void AddDirectory(Report& r, const fs::path& dir) {
  studies::report::ForgetFilesRead();
  try {
    AddResults(r, dir);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  } catch (const json::exception& e) {
    throw UsageError(
        fmt::format("{}: a result file there ({}) does not hold what fotune writes ({})",
                    dir.string(), studies::report::FilesRead(), e.what()));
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

// ---- the gain-set table -----------------------------------------------------------------

// The yields of the sampling studies that ran `row`'s gain set, and its training yield.
std::string YieldsOf(const Report& r, const GainSetRow& row) {
  std::string yield;
  for (const auto& [gains, text] : r.yields) {
    if (!row.gains.is_null() && gains == row.gains) yield += (yield.empty() ? "" : "; ") + text;
  }
  if (!row.training_yield.empty()) {
    yield += (yield.empty() ? "" : "; ") + ("training: " + row.training_yield);
  }
  return yield;
}

std::string GainSetsHtml(const Report& r) {
  ReportTable t{{"result", "verdict", "cost", "ISE", "tail max |S1|", "max |u|", "TV(u)", "yield",
                 "step check"},
                {},
                "gainsets",
                ""};
  const auto metric = [](double v) {
    return std::isfinite(v) ? ReportText(Num(v)) : ReportText(ReportSpan{"-", Tone::kNote});
  };
  for (const GainSetRow& g : r.gain_sets) {
    ReportText source(g.source);
    if (!g.effort_note.empty()) {
      source += {" ", Tone::kPlain};
      source += {"(" + g.effort_note + ")", Tone::kNote};
    }
    const std::string yield = YieldsOf(r, g);
    t.rows.push_back({source, g.verdict, Num(g.cost), metric(g.ise), metric(g.s1_tail),
                      metric(g.max_u), metric(g.tv_u),
                      yield.empty()
                          ? ReportText(ReportSpan{"no sampling study of these gains", Tone::kNote})
                          : ReportText(yield),
                      g.step});
  }
  return "<section id=\"tuned\"><h2>Gain sets</h2>\n<p>" +
         Esc("Every tuned (and compared) gain set with its tracking (ISE, tail error), effort "
             "(max |u|, total variation of u), robustness (yield of a montecarlo or compare study "
             "in this directory that ran the same gain file) and step resolution (the best point "
             "again at h/2).") +
         "</p>\n" + TableHtml(t) + "<p class=\"note\">" +
         Esc("-: not in the directory (a multistart study records its trials' metrics with a "
             "nominal objective only, and only since fotune recorded them: with a robust "
             "objective they are over the scenarios).") +
         "</p>\n</section>\n";
}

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
  std::string body = fmt::format(
      "<p>{} results, {} figures. Written by fotune report (fotune {}) from the "
      "files in this directory; figures drawn by gnuplot (svg terminal).</p>\n",
      r.sections, r.figures.drawn(), tuning::FotuneVersion());
  body += "<nav><h2>Contents</h2><ul>\n";
  if (!r.gain_sets.empty()) body += "<li><a href=\"#tuned\">Gain sets</a></li>\n";
  body += r.toc + "</ul></nav>\n";
  if (!r.gain_sets.empty()) body += GainSetsHtml(r);
  body += r.body;
  WriteFileAtomically(r.root / "report.html",
                      PageHtml(r.root.filename().string(), r.root.string(), body));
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
