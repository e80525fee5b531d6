// `fotune report` end to end: a small results tree made here by short runs (the paper's case
// over 2 s at h = 0.01: simulate with --compare-with, a tuning, a Monte Carlo study, a
// multistart, a Pareto and a sweep study; a few seconds in all), reported, and the page opened in
// headless Chromium (skipped with a message when `chromium` is not installed).
#include <gtest/gtest.h>

#include <cctype>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "tests/cli/fotune_runner.h"

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing_cli::Outcome;
using testing_cli::Quote;
using testing_cli::ReadFile;

// A description with markup, to see that every string from a file is escaped.
constexpr const char* kHostile = "<img src=x onerror=alert(1)> & \"quoted\"";

size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

// Whether an attribute `name` (preceded by white space, followed by '=') appears inside any tag
// of `html`. Scanned by hand: std::regex recurses once per character and overflows the stack
// on the long path data of inline SVG.
bool AnyTagHasAttribute(const std::string& html, const std::string& name) {
  for (size_t open = html.find('<'); open != std::string::npos; open = html.find('<', open + 1)) {
    const size_t close = html.find('>', open);
    const std::string tag = html.substr(open, close == std::string::npos ? close : close - open);
    for (size_t at = tag.find(name + "="); at != std::string::npos;
         at = tag.find(name + "=", at + 1)) {
      if (at > 0 && std::isspace(static_cast<unsigned char>(tag[at - 1]))) return true;
    }
    if (close == std::string::npos) break;
    open = close;
  }
  return false;
}

// The values of every attribute `name`="..." or '...' preceded by white space.
std::vector<std::string> AttributeValues(const std::string& html, const std::string& name) {
  std::vector<std::string> out;
  const std::string key = name + "=";
  for (size_t at = html.find(key); at != std::string::npos; at = html.find(key, at + 1)) {
    if (at == 0 || !std::isspace(static_cast<unsigned char>(html[at - 1]))) continue;
    const size_t quote_at = at + key.size();
    if (quote_at >= html.size() || (html[quote_at] != '"' && html[quote_at] != '\'')) continue;
    const size_t end = html.find(html[quote_at], quote_at + 1);
    if (end == std::string::npos) break;
    if (end > quote_at + 1) out.push_back(html.substr(quote_at + 1, end - quote_at - 1));
  }
  return out;
}

class ReportCommandTest : public testing_cli::FotuneTest {
 protected:
  // tmp_/results: the fixture tree; returns false (with a failure) when a run does not finish.
  void MakeResults() {
    json c = json::parse(ReadFile(source_ / "studies/cases/paper_chua.json"));
    c["horizon_s"] = 2.0;
    c["step_s"] = 0.01;
    std::ofstream(tmp_ / "case.json") << c.dump(2);
    const std::string kase = Quote(tmp_ / "case.json");
    const std::string gains = Quote(source_ / "studies/gains/paper.json");
    const std::string space = Quote(source_ / "studies/spaces/paper_core.json");
    const std::string effort = Quote(source_ / "studies/objectives/ise_effort.json");
    Outcome r = Fotune("simulate --case " + kase + " --gains " + gains +
                       " --out results/paper --filter both");
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    r = Fotune("tune --case " + kase + " --gains " + gains + " --space " + space + " --objective " +
               effort +
               " --optimizer nlopt:LN_COBYLA --conditions ab --max-evals 12 --out "
               "results/paper/tune_nlopt");
    // Exit 1 exactly when the verdict is not plainly feasible (at this case's coarse step the
    // short tuning's best may be step_unresolved).
    const std::string verdict =
        nlohmann::json::parse(ReadFile(tmp_ / "results/paper/tune_nlopt/summary.json"))["verdict"];
    ASSERT_EQ(r.code, verdict == "feasible" ? 0 : 1) << verdict << r.out << r.err;
    r = Fotune("simulate --case " + kase +
               " --gains results/paper/tune_nlopt/best_gains.json --compare-with " + gains +
               " --out results/paper/tuned_nlopt");
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    fs::create_directories(tmp_ / "results/verify");
    r = Fotune(
        "verify --problem relaxation --alpha 0.5 --lambda 1 --T 1 --h 0.01 --method pece "
        "--refine 2 --csv results/verify/relaxation_pece.csv");
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    std::ofstream(tmp_ / "results/verify/relaxation_pece.txt") << r.out;  // as the main job
    const json base = {{"seed", 3},
                       {"case", (tmp_ / "case.json").string()},
                       {"gains", (source_ / "studies/gains/paper.json").string()}};
    json mc = base;
    mc.update({{"name", "mc"},
               {"kind", "montecarlo"},
               {"description", kHostile},
               {"montecarlo",
                {{"samples", 6},
                 {"uncertainty", {{"x0_abs", 0.1}, {"plant_parameters_pct", 5}}},
                 {"pass", {{"max_abs_s1_tail", 0.3}, {"max_abs_u", 150}}},
                 {"envelope_dt_s", 0.05}}}});
    json ms = base;
    ms.update({{"name", "ms"},
               {"kind", "multistart"},
               {"space", (source_ / "studies/spaces/paper_core.json").string()},
               {"objective", (source_ / "studies/objectives/ise_effort.json").string()},
               {"multistart",
                {{"starts", 2},
                 {"optimizers", {"nlopt:LN_COBYLA"}},
                 {"max_evals", 12},
                 {"conditions", "ab"},
                 {"constraint_mode", "hard"},
                 {"base_start", true}}}});
    json po = base;
    po.update({{"name", "po"},
               {"kind", "pareto"},
               {"space", (source_ / "studies/spaces/paper_core.json").string()},
               {"pareto",
                {{"objectives", {"ise", "max_abs_u"}},
                 {"method", "nsga2"},
                 {"conditions", "ab"},
                 {"reference", {1.0, 500}},
                 {"nsga2", {{"population", 8}, {"generations", 3}}}}}});
    json sw = base;
    sw.update({{"name", "sw"},
               {"kind", "sweep"},
               {"space", (source_ / "studies/spaces/paper_core.json").string()},
               {"sweep",
                {{"axes",
                  {{{"coordinate", "observer_poles.real[0]"}, {"points", 2}},
                   {{"coordinate", "c[0]"}, {"points", 2}}}}}}});
    for (const json* study : {&mc, &ms, &po, &sw}) {
      const std::string name = (*study)["name"];
      std::ofstream(tmp_ / (name + ".json")) << study->dump(2);
      r = Fotune("study " + Quote(tmp_ / (name + ".json")) + " --quiet --threads 2 --out results/" +
                 name);
      ASSERT_EQ(r.code, 0) << name << ": " << r.out << r.err;
    }
  }
};

TEST_F(ReportCommandTest, ReportsEveryResultOfATreeEscaped) {
  ASSERT_NO_FATAL_FAILURE(MakeResults());
  const Outcome r = Fotune("report results");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const std::string html = ReadFile(tmp_ / "results/report.html");
  // A section per result: the filter comparison and both runs, the tuning, the tuned run, the
  // three studies.
  for (const char* section :
       {">paper <span class=\"kind\">filter comparison", ">paper/nonlinear <span",
        ">paper/linear <span", ">paper/tune_nlopt <span class=\"kind\">tune",
        ">paper/tuned_nlopt <span class=\"kind\">simulate",
        ">mc <span class=\"kind\">study: montecarlo", ">ms <span class=\"kind\">study: multistart",
        ">po <span class=\"kind\">study: pareto", ">sw <span class=\"kind\">study: sweep",
        "id=\"tuned\"", ">verify <span class=\"kind\">solver verification",
        "<h3>relaxation_pece.txt</h3><pre>problem relaxation"}) {
    EXPECT_NE(html.find(section), std::string::npos) << section;
  }
  // The figures are inline SVG, one per <figure>: 5 per closed-loop run (3 runs), the tuned
  // run's overlay, the tuning's convergence and overlay, the envelope and histogram, the
  // multistart's convergence, ISE against max |u| and parallel coordinates, the front and its
  // parallel coordinates, the sweep's two heatmaps.
  EXPECT_EQ(Count(html, "<figure><svg"), 5u * 3 + 1 + 2 + 2 + 3 + 2 + 2);
  // The sweep's heatmaps carry the axes its summary records: a negative log-scaled pole as
  // -value on a log axis.
  EXPECT_NE(html.find("<figcaption>Cost over the grid</figcaption>"), std::string::npos);
  EXPECT_NE(html.find("-observer_poles.real[0] (log axis)"), std::string::npos);
  EXPECT_EQ(Count(html, "<figure>"), Count(html, "<figure><svg"));
  EXPECT_EQ(html.find("Figures not drawn"), std::string::npos);
  // The envelope carries the pass line; the tuned table holds effort next to the cost.
  EXPECT_NE(html.find("pass: |S_1| &lt;= 0.3"), std::string::npos);
  const size_t tuned = html.find("id=\"tuned\"");
  ASSERT_NE(tuned, std::string::npos);
  const std::string table = html.substr(tuned, html.find("</section>", tuned) - tuned);
  EXPECT_NE(table.find("max |u|"), std::string::npos);
  EXPECT_NE(table.find("TV(u)"), std::string::npos);
  EXPECT_NE(table.find(">paper/tune_nlopt<"), std::string::npos);
  // The multistart's best trial with its tracking and effort as its trial recorded them: no
  // metric of its row is missing.
  const size_t ms_row = table.find("<tr><td>ms (best trial)</td>");
  ASSERT_NE(ms_row, std::string::npos);
  const std::string ms = table.substr(ms_row, table.find("</tr>", ms_row) - ms_row);
  EXPECT_EQ(ms.find("<span class=\"note\">-</span>"), std::string::npos) << ms;
  EXPECT_NE(table.find("step check"), std::string::npos);
  // Escaped, and nothing loaded from elsewhere.
  EXPECT_EQ(html.find("<img"), std::string::npos);
  EXPECT_NE(html.find("&lt;img src=x onerror=alert(1)&gt; &amp; &quot;quoted&quot;"),
            std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_FALSE(AnyTagHasAttribute(html, "src")) << "a tag loads something (src=)";
  EXPECT_EQ(Count(html, "<script"), 1u);  // the page's own check (docs/report.md)
  // Element ids are unique over the page (gnuplot names the same ids in every SVG).
  {
    std::set<std::string> seen;
    const std::vector<std::string> all = AttributeValues(html, "id");
    for (const std::string& value : all) {
      EXPECT_TRUE(seen.insert(value).second) << "duplicate id " << value;
      if (HasFailure()) break;
    }
    const size_t ids = all.size();
    EXPECT_GT(ids, 100u);
  }
  // The same tree again gives the same bytes (no clock on the page).
  ASSERT_EQ(Fotune("report results").code, 0);
  EXPECT_EQ(ReadFile(tmp_ / "results/report.html"), html);

  // A subdirectory alone: the tuning's report.
  const Outcome one = Fotune("report results/paper/tune_nlopt");
  ASSERT_EQ(one.code, 0) << one.out << one.err;
  const std::string tune_html = ReadFile(tmp_ / "results/paper/tune_nlopt/report.html");
  EXPECT_EQ(Count(tune_html, "<figure><svg"), 2u);
  EXPECT_NE(tune_html.find("Margins"), std::string::npos);

  // In a real browser: the DOM as Chromium built it, its console, and a screenshot.
  if (std::system("command -v chromium >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "chromium is not installed (apt-get install chromium): browser check skipped";
  }
  const fs::path page = tmp_ / "results/report.html";
  const std::string chrome =
      "timeout 120 chromium --headless --no-sandbox --disable-gpu "
      "--user-data-dir=" +
      Quote(tmp_ / "chromium") + " --window-size=1280,2000 ";
  const std::string url = Quote("file://" + page.string());
  const std::string dump = "cd " + Quote(tmp_) + " && " + chrome +
                           "--enable-logging=stderr --v=0 --dump-dom " + url + " >dom.html 2>" +
                           "console.log";
  ASSERT_EQ(std::system(dump.c_str()), 0) << ReadFile(tmp_ / "console.log");
  const std::string dom = ReadFile(tmp_ / "dom.html");
  const std::string console = ReadFile(tmp_ / "console.log");
  // The page's script writes data-rendered="svg:N tables:N sections:N" on <html>.
  const size_t rendered = dom.find("data-rendered=\"svg:");
  ASSERT_NE(rendered, std::string::npos) << "the page's script did not run: " << dom.substr(0, 300);
  unsigned long svgs = 0, tables = 0, sections = 0;
  ASSERT_EQ(std::sscanf(dom.c_str() + rendered, "data-rendered=\"svg:%lu tables:%lu sections:%lu\"",
                        &svgs, &tables, &sections),
            3)
      << dom.substr(rendered, 80);
  EXPECT_EQ(svgs, Count(html, "<figure><svg"));
  EXPECT_EQ(tables, Count(html, "<table"));
  EXPECT_EQ(sections, Count(html, "<section"));
  const size_t html_tag = dom.find("<html");
  ASSERT_NE(html_tag, std::string::npos);
  EXPECT_EQ(dom.substr(html_tag, dom.find('>', html_tag) - html_tag).find("data-error="),
            std::string::npos)
      << "a script error on the page: " << dom.substr(0, 300);
  EXPECT_EQ(console.find(":CONSOLE"), std::string::npos) << "console output:\n" << console;
  const std::string shot = "cd " + Quote(tmp_) + " && " + chrome +
                           "--screenshot=" + Quote(tmp_ / "shot.png") + " " + url +
                           " >/dev/null 2>&1";
  ASSERT_EQ(std::system(shot.c_str()), 0);
  const std::string png = ReadFile(tmp_ / "shot.png");
  ASSERT_GT(png.size(), 24u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  const auto be32 = [&](size_t at) {
    return (uint32_t(uint8_t(png[at])) << 24) | (uint32_t(uint8_t(png[at + 1])) << 16) |
           (uint32_t(uint8_t(png[at + 2])) << 8) | uint32_t(uint8_t(png[at + 3]));
  };
  EXPECT_EQ(be32(16), 1280u);  // IHDR width and height
  EXPECT_EQ(be32(20), 2000u);
}

TEST_F(ReportCommandTest, ADirectoryWithoutResultsIsRefusedAndNothingIsWritten) {
  fs::create_directories(tmp_ / "empty/sub");
  std::ofstream(tmp_ / "empty/notes.txt") << "not a result\n";
  Outcome r = Fotune("report empty");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("holds no fotune result"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "empty/report.html"));
  r = Fotune("report missing");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("is not a directory"), std::string::npos) << r.err;
  // A result file that is not JSON: named, exit 2, nothing written.
  fs::create_directories(tmp_ / "bad");
  std::ofstream(tmp_ / "bad/metrics.json") << "{not json";
  r = Fotune("report bad");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("metrics.json: not valid JSON"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "bad/report.html"));
  // JSON, but not what fotune writes there (a tuning's summary that is an array).
  fs::create_directories(tmp_ / "odd");
  std::ofstream(tmp_ / "odd/summary.json") << "[1, 2]";
  std::ofstream(tmp_ / "odd/history.csv") << "evaluation,cost\n1,0.5\n";
  r = Fotune("report odd");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("odd/summary.json: (root): must be a JSON object, got array"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "odd/report.html"));
}

// A study directory whose files are not what its kind writes: every kind's report either writes
// the page (what it can read) or refuses with exit 2 naming the directory; it never crashes.
TEST_F(ReportCommandTest, AStudyOfMalformedFilesIsReportedOrRefusedNeverACrash) {
  const std::vector<json> summaries = {
      json::array({1, 2}),
      {{"result", 5}},
      {{"result",
        {{"best", 3},
         {"front", {1}},
         {"objectives", 7},
         {"axes", "x"},
         {"hypervolume", 2},
         {"yield", "y"},
         {"yield_ci95", {1}},
         {"v", {{"yield", 1}, {"metrics", 4}}}}}},
      {{"result", {{"front", {{{"objectives", 1}}}}, {"objectives", {"ise", "max_abs_u"}}}}}};
  const std::vector<json> definitions = {
      json::array(),
      {{"study", 3}},
      {{"study", {{"compare", {{"variants", "v"}}}}}, {"inputs", 1}}};
  int k = 0;
  for (const char* kind : {"multistart", "sweep", "montecarlo", "compare", "pareto", "other"}) {
    for (const json& summary : summaries) {
      for (json definition : definitions) {
        const fs::path dir = tmp_ / ("m" + std::to_string(k++));
        fs::create_directories(dir);
        if (definition.is_object() && definition["study"].is_object()) {
          definition["study"]["kind"] = kind;
        }
        std::ofstream(dir / "trials.jsonl")
            << json({{"fotune_journal", 1}, {"definition", definition}}).dump() << "\n";
        std::ofstream(dir / "summary.json") << summary.dump();
        std::ofstream(dir / "trials.csv") << "trial,ok,cost,metrics.ise\n0,true,x,\"1\n";
        std::ofstream(dir / "best_gains.json") << "[1]";
        std::ofstream(dir / "pareto.csv") << "point,ise,margin.a\n../x,1,2\n";
        const Outcome r = Fotune("report " + Quote(dir));
        EXPECT_TRUE(r.code == 0 || r.code == 2)
            << kind << " " << summary << " " << definition << ": exit " << r.code << "\n"
            << r.err;
        if (r.code == 2) EXPECT_NE(r.err.find(dir.filename().string()), std::string::npos) << r.err;
      }
    }
  }
}

}  // namespace
}  // namespace fotune
