// `fotune report DIR`: one self-contained HTML page (DIR/report.html) of every fotune result
// found in DIR and its subdirectories (a simulate, tune, study or Pareto directory, or the main
// job's results/ as a whole). Figures are inline SVG drawn by gnuplot's svg terminal from the
// same scripts as the PNGs; no network access, no external script or style. docs/report.md.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace fotune::cli {

std::function<int()> AddReportCommand(CLI::App& app);

}  // namespace fotune::cli
