#include "cli/html_page.h"

#include <fmt/format.h>

#include <fstream>
#include <iostream>
#include <sstream>

#include "cli/plots.h"
#include "util/atomic_file.h"

namespace fotune::cli {

namespace fs = std::filesystem;
using studies::ReportBlock;
using studies::Tone;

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

std::string TextHtml(const studies::ReportText& text) {
  std::string s;
  for (const studies::ReportSpan& span : text.spans) {
    const char* cls = span.tone == Tone::kOk     ? "ok"
                      : span.tone == Tone::kBad  ? "bad"
                      : span.tone == Tone::kNote ? "note"
                                                 : nullptr;
    s += cls ? fmt::format("<span class=\"{}\">{}</span>", cls, Esc(span.text)) : Esc(span.text);
  }
  return s;
}

std::string TableHtml(const studies::ReportTable& table) {
  std::string s = "<table" +
                  (table.style.empty() ? std::string() : " class=\"" + Esc(table.style) + "\"") +
                  "><thead><tr>";
  for (const auto& h : table.head) s += "<th>" + Esc(h) + "</th>";
  s += "</tr></thead><tbody>\n";
  for (const auto& row : table.rows) {
    s += "<tr>";
    for (const auto& c : row) s += "<td>" + TextHtml(c) + "</td>";
    s += "</tr>\n";
  }
  s += "</tbody></table>\n";
  if (table.folded.empty()) return s;
  return "<details><summary>" + Esc(table.folded) + "</summary>" + s + "</details>\n";
}

namespace {

std::string ReplaceAll(std::string s, const std::string& from, const std::string& to) {
  for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) {
    s.replace(p, from.size(), to);
  }
  return s;
}

// The <svg> element of an SVG file, its ids (and the references to them) prefixed.
std::string InlineSvg(const fs::path& file, const std::string& prefix) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  const size_t start = text.find("<svg");
  if (start == std::string::npos) return "";
  text = text.substr(start);
  for (const char* quote : {"\"", "'"}) {
    text = ReplaceAll(text, std::string("id=") + quote, "id=" + (quote + prefix));
    text = ReplaceAll(text, std::string("href=") + quote + "#", "href=" + (quote + ("#" + prefix)));
  }
  return ReplaceAll(text, "url(#", "url(#" + prefix);
}

}  // namespace

FigureDrawer::FigureDrawer() {
  // A new directory of our own (mkdtemp): nothing that exists under the temp dir is touched.
  tmp_ = util::MakeUniqueDirectory(fs::temp_directory_path(), "fotune-report-");
}

FigureDrawer::~FigureDrawer() {
  std::error_code ec;
  fs::remove_all(tmp_, ec);
}

std::string FigureDrawer::Draw(const fs::path& data_dir, const studies::GnuplotFigures& png,
                               const std::vector<std::string>& captions) {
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
    const std::string text = InlineSvg(dir / svg.files[k], fmt::format("f{}_{}_", count_, k));
    if (text.empty()) continue;
    const std::string caption = k < captions.size() ? captions[k] : svg.files[k];
    html += "<figure>" + text + "<figcaption>" + Esc(caption) + "</figcaption></figure>\n";
    ++drawn_;
  }
  return html;
}

std::string SectionHtml(const studies::ReportSection& section, const fs::path& dir,
                        FigureDrawer& figures) {
  std::string html;
  for (const ReportBlock& b : section.blocks) {
    switch (b.kind) {
      case ReportBlock::Kind::kHeading:
        html += "<h3>" + TextHtml(b.text) + "</h3>";
        break;
      case ReportBlock::Kind::kParagraph:
        html += "<p>" + TextHtml(b.text) + "</p>\n";
        break;
      case ReportBlock::Kind::kTable:
        html += TableHtml(b.table);
        break;
      case ReportBlock::Kind::kFigures:
        html += figures.Draw(dir, b.figures.figures, b.figures.captions);
        break;
      case ReportBlock::Kind::kPreformatted:
        html += "<pre>" + TextHtml(b.text) + "</pre>\n";
        break;
    }
  }
  return html;
}

namespace {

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

}  // namespace

std::string PageHtml(const std::string& title, const std::string& heading,
                     const std::string& body) {
  std::string page = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n";
  page += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  page += "<title>fotune report: " + Esc(title) + "</title>\n";
  page += std::string("<style>") + kStyle + "</style>\n" + kCheckScript + "</head><body>\n";
  page += "<h1>fotune report: " + Esc(heading) + "</h1>\n";
  return page + body + "</body></html>\n";
}

}  // namespace fotune::cli
