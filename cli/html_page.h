// The report's HTML (`fotune report`): report sections (studies/kinds/report_section.h, plain
// text) written as one self-contained page. Every string goes through Esc here; figures are drawn
// by gnuplot's svg terminal and put inline. The page has one style sheet and one script (it
// records what rendered, for the browser test; docs/report.md).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "studies/kinds/gnuplot_script.h"
#include "studies/kinds/report_section.h"

namespace fotune::cli {

// `text` with & < > " ' as HTML entities.
std::string Esc(const std::string& text);

// A paragraph's or cell's spans, escaped, marked ones in <span class="ok|bad|note">.
std::string TextHtml(const studies::ReportText& text);
// <table> (with the style as its class; folded into <details> under its title).
std::string TableHtml(const studies::ReportTable& table);

// Draws figures as SVG into a private temporary directory and returns them as inline <svg>
// elements (XML prolog dropped, element ids prefixed per figure so that two figures' ids never
// clash). A figure that cannot be drawn becomes a note on the page and a warning on stderr.
class FigureDrawer {
 public:
  FigureDrawer();
  ~FigureDrawer();
  FigureDrawer(const FigureDrawer&) = delete;
  FigureDrawer& operator=(const FigureDrawer&) = delete;

  // Runs `png` (a script of the project's figures, PNG terminal) as SVG with `data_dir` as
  // gnuplot's working directory and returns the figures with their captions.
  std::string Draw(const std::filesystem::path& data_dir, const studies::GnuplotFigures& png,
                   const std::vector<std::string>& captions);
  int drawn() const { return drawn_; }

 private:
  std::filesystem::path tmp_;
  int count_ = 0, drawn_ = 0;
};

// The blocks of `section` as HTML, its figures drawn in `dir`.
std::string SectionHtml(const studies::ReportSection& section, const std::filesystem::path& dir,
                        FigureDrawer& figures);

// The whole page: <title> "fotune report: TITLE", the heading, and `body` (HTML) under them.
std::string PageHtml(const std::string& title, const std::string& heading, const std::string& body);

}  // namespace fotune::cli
