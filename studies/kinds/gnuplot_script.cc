#include "studies/kinds/gnuplot_script.h"

#include <fmt/format.h>

#include <fstream>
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
                        GnuplotFigures& figures, bool log_x) {
  const int column = TrialsCsvColumn(out_dir, column_name);
  if (column <= 0) return;
  if (!log_x) {
    figures.script += fmt::format(
        "set output 'cost_distribution.png'\nset title {2} "
        "noenhanced\nset xlabel {0} noenhanced\nset ylabel 'trials'\nstats 'trials.csv' every "
        "::1 using {1} nooutput\n"
        "bw = (STATS_max - STATS_min) / 20.0 + 1e-300\n"
        "bin(x) = bw * floor(x / bw) + bw / 2\nset boxwidth bw\nset style fill solid 0.5\n"
        "plot 'trials.csv' every ::1 using (bin(${1})):(1.0) smooth frequency with boxes "
        "notitle\n",
        GnuplotQuoted(column_name), column,
        GnuplotQuoted(fmt::format("Distribution of {} over the trials", column_name)));
    figures.files.push_back("cost_distribution.png");
    return;
  }
  // Bins of equal width in log10(value), counted into a datablock, drawn as boxes from the bin's
  // lower to its upper edge on a logarithmic x axis.
  figures.script += fmt::format(
      "set output 'cost_distribution.png'\nset title {2} noenhanced\nset xlabel {0} "
      "noenhanced\nset ylabel 'trials'\n"
      "lg(v) = v > 0 ? log10(v) : 1/0\n"
      "stats 'trials.csv' every ::1 using (lg(${1})) nooutput\n"
      "bw = (STATS_max - STATS_min) / 20.0 + 1e-3\n"
      "bin(v) = bw * floor(v / bw) + bw / 2\n"
      "set table $bins\n"
      "plot 'trials.csv' every ::1 using (bin(lg(${1}))):(1.0) smooth frequency with boxes\n"
      "unset table\nset datafile separator whitespace\nset logscale x\nset style fill solid 0.5\n"
      "set yrange [0:*]\n"
      "plot $bins using (10**$1):2:(10**($1 - bw / 2)):(10**($1 + bw / 2)):(0):2 "
      "with boxxyerror notitle\nset datafile separator ','\nunset logscale x\n"
      "set yrange [*:*]\n",
      GnuplotQuoted(column_name), column,
      GnuplotQuoted(fmt::format(
          "Distribution of {} over the trials (log axis; values <= 0 left out)", column_name)));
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

}  // namespace fotune::studies
