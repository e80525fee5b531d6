#include "studies/kinds/gnuplot_script.h"

#include <fmt/format.h>

#include <fstream>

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
                        GnuplotFigures& figures) {
  const int column = TrialsCsvColumn(out_dir, column_name);
  if (column <= 0) return;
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
}

}  // namespace fotune::studies
