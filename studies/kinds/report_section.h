// Report sections as data: what a study kind (or a front end's builder for other results) gives
// `fotune report` about one result directory. No HTML here: every string is plain text, and the
// front end escapes it as it writes the page (cli/html_page.h). A section is a list of blocks in
// page order (headings, paragraphs, tables, figures, preformatted text); a result also adds rows
// to the page's gain-set table and yields of sampling studies that rows match by gain set.
#pragma once

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "studies/kinds/gnuplot_script.h"

namespace fotune::studies {

// How a piece of text is marked: plain, a condition that holds or fails, or a side note.
enum class Tone { kPlain, kOk, kBad, kNote };

struct ReportSpan {
  std::string text;
  Tone tone = Tone::kPlain;
};

// A run of spans: a paragraph or a table cell. Converts from plain text and from one span.
struct ReportText {
  std::vector<ReportSpan> spans;
  ReportText() = default;
  ReportText(std::string text) : spans{{std::move(text), Tone::kPlain}} {}  // NOLINT: implicit
  ReportText(const char* text) : ReportText(std::string(text)) {}           // NOLINT: implicit
  ReportText(ReportSpan span) : spans{std::move(span)} {}                   // NOLINT: implicit
  ReportText& operator+=(ReportSpan span) {
    spans.push_back(std::move(span));
    return *this;
  }
};

// A table: a head and rows of cells. `style` names its look ("kv": a field/value table,
// "gainsets": the gain-set table; empty: a plain table); a `folded` table is shown under that
// title, closed until opened (the provenance).
struct ReportTable {
  std::vector<std::string> head;
  std::vector<std::vector<ReportText>> rows;
  std::string style;
  std::string folded;
};

// Figures drawn by the front end from a PNG script run in the result's directory; one caption
// per figure file (a missing caption is the file's name).
struct ReportFigures {
  GnuplotFigures figures;
  std::vector<std::string> captions;
};

struct ReportBlock {
  enum class Kind { kHeading, kParagraph, kTable, kFigures, kPreformatted };
  Kind kind = Kind::kParagraph;
  ReportText text;  // heading, paragraph, preformatted (its one span)
  ReportTable table;
  ReportFigures figures;
};

// One result's section: its kind as shown beside the directory ("study: multistart") and its
// blocks. The front end titles it with the directory.
struct ReportSection {
  std::string kind;
  std::vector<ReportBlock> blocks;

  void Heading(std::string text) { Add(ReportBlock::Kind::kHeading).text = std::move(text); }
  void Paragraph(ReportText text) { Add(ReportBlock::Kind::kParagraph).text = std::move(text); }
  void Preformatted(std::string text) {
    Add(ReportBlock::Kind::kPreformatted).text = std::move(text);
  }
  void Table(ReportTable table) { Add(ReportBlock::Kind::kTable).table = std::move(table); }
  void Figures(GnuplotFigures figures, std::vector<std::string> captions) {
    ReportBlock& b = Add(ReportBlock::Kind::kFigures);
    b.figures = {std::move(figures), std::move(captions)};
  }
  void Append(const ReportSection& other) {
    blocks.insert(blocks.end(), other.blocks.begin(), other.blocks.end());
  }

 private:
  ReportBlock& Add(ReportBlock::Kind kind) {
    blocks.emplace_back();
    blocks.back().kind = kind;
    return blocks.back();
  }
};

// A row of the page's gain-set table: a gain set a result tuned (or compared against), with its
// tracking (ISE, tail max |S1|), effort (max |u|, TV(u)), verdict and step check. NaN: not known.
struct GainSetRow {
  std::string source;  // the directory and what in it ("ms (best trial)")
  std::string verdict;
  double cost = NAN, ise = NAN, s1_tail = NAN, max_u = NAN, tv_u = NAN;
  std::string effort_note;     // why the metrics are missing, when they are
  nlohmann::json gains;        // the gain file's JSON: matched against the yields' gain sets
  std::string training_yield;  // a robust objective's yield over its training scenarios
  std::string step = "-";      // the step check's text
  bool first = false;          // listed before the rows found so far (a compared base)
};

// A sampling study's yield for the gain set it ran (the JSON of its gain file).
struct GainSetYield {
  nlohmann::json gains;
  std::string text;
};

// What one result directory gives the report.
struct ReportPart {
  std::vector<ReportSection> sections;
  std::vector<GainSetRow> gain_sets;
  std::vector<GainSetYield> yields;
};

// What a study kind's report reads: its directory (as the page names it, `label`), the journal's
// header line (trials.jsonl; "definition" holds objects "study" and "inputs") and summary.json.
struct StudyReportInput {
  std::filesystem::path dir;
  std::string label;
  nlohmann::json header;
  nlohmann::json summary;
};

// The report of a study result directory (trials.jsonl with a journal header, and
// summary.json), from the kind the header names (the registry's report function); an empty part
// when `dir` holds no study journal, and a section with a note for a kind this fotune does not
// know. Throws std::invalid_argument naming the file (and what in it) when a file the kind reads
// is not what fotune writes.
ReportPart StudyReport(const std::filesystem::path& dir, const std::string& label);

}  // namespace fotune::studies
