#include "studies/kinds/gnuplot_script.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <regex>
#include <utility>

namespace fotune::studies {

std::string GnuplotQuoted(const std::string& text) {
  std::string quoted = "'";
  for (const char c : text) {
    if (c == '\'') quoted += '\'';  // gnuplot's only escape inside single quotes: ''
    if (c == '\n' || c == '\r') {
      quoted += ' ';
      continue;
    }
    quoted += c;
  }
  return quoted + "'";
}

int TrialsCsvColumn(const std::filesystem::path& out_dir, const std::string& name) {
  std::ifstream in(out_dir / "trials.csv");
  std::string header;
  std::getline(in, header);
  int index = 1;
  size_t start = 0;
  while (true) {
    const size_t comma = header.find(',', start);
    if (header.substr(start, comma - start) == name) return index;
    if (comma == std::string::npos) return 0;
    start = comma + 1;
    ++index;
  }
}

void AddTrialsHistogram(const std::filesystem::path& out_dir, const std::string& column_name,
                        GnuplotFigures& figures, bool log_x, const std::string& split_by) {
  const int column = TrialsCsvColumn(out_dir, column_name);
  if (column <= 0) return;
  const int split = split_by.empty() ? 0 : TrialsCsvColumn(out_dir, split_by);
  const std::string value = log_x ? fmt::format("lg(${})", column) : fmt::format("${}", column);
  std::string title = fmt::format("Distribution of {} over the trials", column_name);
  if (log_x) title += " (log axis; values <= 0 left out)";
  figures.script += fmt::format(
      "set output 'cost_distribution.png'\nset title {} noenhanced\nset xlabel {} "
      "noenhanced\nset ylabel 'trials'\n",
      GnuplotQuoted(title), GnuplotQuoted(column_name));
  if (log_x) figures.script += "lg(v) = v > 0 ? log10(v) : 1/0\n";
  // Bins of equal width (in log10 of the value with log_x), counted into datablocks (one per
  // class when split), drawn as boxes from the bin's lower to its upper edge.
  figures.script += fmt::format(
      "stats 'trials.csv' every ::1 using ({0}) nooutput\n"
      "bw = (STATS_max - STATS_min) / 20.0 + {1}\n"
      "bin(v) = bw * floor(v / bw) + bw / 2\n",
      value, log_x ? "1e-3" : "1e-300");
  struct Series {
    std::string block, weight, colour, title;
  };
  std::vector<Series> series;
  if (split > 0) {
    const std::string is_true = fmt::format("strcol({}) eq 'true'", split);
    series.push_back({"$bins_true", fmt::format("({} ? 1.0 : 0.0)", is_true), "#3060c0",
                      GnuplotQuoted(fmt::format("{} = true", split_by))});
    series.push_back({"$bins_false", fmt::format("({} ? 0.0 : 1.0)", is_true), "#d03030",
                      GnuplotQuoted(fmt::format("{} = false", split_by))});
  } else {
    series.push_back({"$bins", "(1.0)", "#3060c0", "notitle"});
  }
  for (const Series& s : series) {
    figures.script += fmt::format(
        "set table {}\nplot 'trials.csv' every ::1 using (bin({})):{} smooth frequency with "
        "boxes\nunset table\n",
        s.block, value, s.weight);
  }
  const std::string x = log_x ? "(10**$1)" : "1";
  const std::string lo = log_x ? "(10**($1 - bw / 2))" : "($1 - bw / 2)";
  const std::string hi = log_x ? "(10**($1 + bw / 2))" : "($1 + bw / 2)";
  figures.script += "set datafile separator whitespace\n";
  if (log_x) figures.script += "set logscale x\n";
  figures.script += "set style fill transparent solid 0.45\nset yrange [0:*]\nset key top right\n";
  std::string plot;
  for (const Series& s : series) {
    plot += fmt::format("{}{} using {}:2:{}:{}:(0):2 with boxxyerror lc rgb '{}' {}",
                        plot.empty() ? "plot " : ", ", s.block, x, lo, hi, s.colour,
                        s.title == "notitle" ? s.title : "title " + s.title + " noenhanced");
  }
  figures.script += plot +
                    "\nset datafile separator ','\nunset logscale x\nset style fill solid 0.5\n"
                    "set yrange [*:*]\n";
  figures.files.push_back("cost_distribution.png");
}

void AddConvergenceFigure(const ConvergenceData& data, GnuplotFigures& figures) {
  const std::string file = GnuplotQuoted(data.file);
  const int e = data.evaluation, c = data.cost, f = data.feasible;
  figures.script += fmt::format(
      "set output 'convergence.png'\nset title {0} noenhanced\nset xlabel 'evaluation'\n"
      "set ylabel 'cost'\nset key top right\nunset logscale y\n"
      "stats {1} skip 1 using {3} nooutput\nif (STATS_min > 0) {{ set logscale y }}\n"
      "best = 1e300\n"
      "plot {1} skip 1 using {2}:(${4} == 1 ? ${3} : 1/0) with points pt 7 ps 0.5 lc rgb '#909090' "
      "title 'feasible evaluation', \\\n"
      "  {1} skip 1 using {2}:(${4} == 1 ? 1/0 : ${3}) with points pt 2 ps 0.8 lc rgb '#d03030' "
      "title 'infeasible evaluation', \\\n"
      "  {1} skip 1 using {2}:(best = (${2} == 1 ? 1e300 : best), "
      "best = (${4} == 1 && ${3} < best ? ${3} : best), best < 1e300 ? best : 1/0) "
      "with lines lw 2 lc rgb '#203060' title 'best feasible so far'\nunset logscale y\n",
      GnuplotQuoted(data.title), file, e, c, f);
  figures.files.push_back("convergence.png");
}

void AddOverlayFigure(const std::vector<OverlayCurve>& curves, const std::string& title,
                      GnuplotFigures& figures) {
  std::string s = fmt::format(
      "set output 'overlay.png'\nset terminal pngcairo size 900,800\nunset title\n"
      "unset logscale\nset key top right\n"
      "set multiplot layout 2,1 title {} noenhanced\nset xlabel 't [s]'\n",
      GnuplotQuoted(title));
  for (const auto& [label, pick] : {std::pair{"S_1 = y - y_d", &OverlayCurve::s1_column},
                                    std::pair{"u", &OverlayCurve::u_column}}) {
    s += fmt::format("set ylabel '{}' noenhanced\nplot ", label);
    for (size_t k = 0; k < curves.size(); ++k) {
      s += fmt::format("{}{} skip 1 using 1:{} with lines lw 1.5 title {} noenhanced",
                       k ? ", " : "", GnuplotQuoted(curves[k].file), curves[k].*pick,
                       GnuplotQuoted(curves[k].title));
    }
    s += "\n";
  }
  figures.script += s + "unset multiplot\nset terminal pngcairo size 900,600\n";
  figures.files.push_back("overlay.png");
}

void AddParallelCoordinates(const std::vector<std::string>& axis_names,
                            const std::vector<std::vector<double>>& rows,
                            const std::vector<double>& colour, const std::string& colour_name,
                            const std::string& title, const std::string& output,
                            GnuplotFigures& figures) {
  if (rows.empty() || axis_names.empty()) return;
  const size_t n = axis_names.size();
  std::vector<double> lo(n, INFINITY), hi(n, -INFINITY);
  for (const auto& row : rows) {
    for (size_t a = 0; a < n && a < row.size(); ++a) {
      if (!std::isfinite(row[a])) continue;
      lo[a] = std::min(lo[a], row[a]);
      hi[a] = std::max(hi[a], row[a]);
    }
  }
  std::string data = "$pc << EOD\n";
  for (size_t r = 0; r < rows.size(); ++r) {
    const double c = r < colour.size() && std::isfinite(colour[r]) ? colour[r] : NAN;
    for (size_t a = 0; a < n && a < rows[r].size(); ++a) {
      const double v = rows[r][a];
      const double scaled = !std::isfinite(v) ? NAN
                            : hi[a] > lo[a]   ? (v - lo[a]) / (hi[a] - lo[a])
                                              : 0.5;
      data += fmt::format("{} {:.6g} {:.10g}\n", a + 1, scaled, c);
    }
    data += "\n";
  }
  data += "EOD\n";
  std::string tics;
  for (size_t a = 0; a < n; ++a) {
    tics += fmt::format("{}{} {}", a ? ", " : "", GnuplotQuoted(axis_names[a]), a + 1);
  }
  figures.script += fmt::format(
      "set output {0}\nset terminal pngcairo size 1100,600\nset title {1} noenhanced\n"
      "set datafile separator whitespace\n{2}unset logscale\nset xrange [0.8:{3}]\n"
      "set yrange [-0.05:1.05]\nset xtics ({4}) rotate by 45 right noenhanced\nunset xlabel\n"
      "set ylabel 'scaled to [min, max] over the points'\nset cblabel {5} noenhanced\n"
      "set palette rgbformulae 33,13,10\nset key off\n"
      "plot $pc using 1:2:3 with lines lw 1.2 lc palette notitle\n"
      "set datafile separator ','\nset xrange [*:*]\nset yrange [*:*]\nset xtics auto "
      "norotate\nunset cblabel\nset key on\nset terminal pngcairo size 900,600\n",
      GnuplotQuoted(output), GnuplotQuoted(title), data, n + 0.2, tics, GnuplotQuoted(colour_name));
  figures.files.push_back(output);
}

void AddTradeOffFigure(const std::string& x_name, const std::string& y_name,
                       const std::vector<std::vector<double>>& points, const std::string& title,
                       const std::string& output, GnuplotFigures& figures) {
  std::string data = "$trade << EOD\n", log;
  double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
  for (const auto& p : points) {
    if (p.size() < 3 || !std::isfinite(p[0]) || !std::isfinite(p[1])) continue;
    data += fmt::format("{:.10g} {:.10g} {}\n", p[0], p[1], p[2] == 1 ? 1 : 0);
    for (int a = 0; a < 2; ++a) {
      lo[a] = std::min(lo[a], p[static_cast<size_t>(a)]);
      hi[a] = std::max(hi[a], p[static_cast<size_t>(a)]);
    }
  }
  if (!(lo[0] <= hi[0])) return;
  data += "EOD\n";
  for (int a = 0; a < 2; ++a) {
    if (lo[a] > 0 && hi[a] >= 3 * lo[a]) log += fmt::format("set logscale {}\n", a ? "y" : "x");
  }
  figures.script += fmt::format(
      "set output {0}\nset title {1} noenhanced\nset xlabel {2} noenhanced\n"
      "set ylabel {3} noenhanced\n{4}set datafile separator whitespace\n{5}set key top right\n"
      "plot $trade using 1:($3 == 1 ? $2 : 1/0) with points pt 7 ps 1 lc rgb '#203060' "
      "title 'feasible', $trade using 1:($3 == 1 ? 1/0 : $2) with points pt 2 ps 1 lc rgb "
      "'#d03030' title 'infeasible'\nset datafile separator ','\nunset logscale\n",
      GnuplotQuoted(output), GnuplotQuoted(title), GnuplotQuoted(x_name), GnuplotQuoted(y_name),
      data, log);
  figures.files.push_back(output);
}

namespace {

// `figures` with every `set output 'NAME.png'` writing `dir`/NAME.`extension` instead; the files
// become the new names (relative to dir).
GnuplotFigures OutputsIn(const GnuplotFigures& figures, const std::filesystem::path& dir,
                         const std::string& extension) {
  static const std::regex output(R"(set output '([A-Za-z0-9_.-]+)\.png')");
  GnuplotFigures moved;
  auto begin = std::sregex_iterator(figures.script.begin(), figures.script.end(), output);
  size_t last = 0;
  for (auto it = begin; it != std::sregex_iterator(); ++it) {
    moved.script += figures.script.substr(last, it->position() - last);
    moved.script += "set output " + GnuplotQuoted((dir / ((*it)[1].str() + extension)).string());
    last = it->position() + it->length();
  }
  moved.script += figures.script.substr(last);
  for (const auto& f : figures.files) {
    moved.files.push_back(std::filesystem::path(f).replace_extension(extension).string());
  }
  return moved;
}

}  // namespace

GnuplotFigures SvgFigures(const GnuplotFigures& png, const std::filesystem::path& svg_dir) {
  static const std::regex terminal(R"(set terminal pngcairo size (\d+),(\d+)[^\n]*)");
  GnuplotFigures svg = png;
  svg.script = std::regex_replace(
      png.script, terminal,
      "set terminal svg size $1,$2 enhanced font 'Sans,11' background rgb 'white'");
  return OutputsIn(svg, svg_dir, ".svg");
}

GnuplotFigures PngFiguresIn(const GnuplotFigures& png, const std::filesystem::path& dir) {
  return OutputsIn(png, dir, ".png");
}

}  // namespace fotune::studies
