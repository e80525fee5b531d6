// Figures rendered with gnuplot (Debian gnuplot-nox, pngcairo terminal) from a run's trace.csv,
// one PNG per paper figure, so that a person can hold them next to the paper's.
//   fig1_free_attractor.png  (--free)  x1-x2 and x1-x3 of the free plant (of its case)
//   fig2_states.png          x_i with xh_i
//   fig3_xi_norms.png        ||xi_i||
//   fig4_bound_estimates.png Mh_k
//   fig5_tracking.png        y with y_d
//   fig6_control.png         u
// The gnuplot script is written beside the figures (plots.gp) so they can be restyled. Throws
// std::runtime_error when gnuplot is missing or fails; commands call them through
// DrawFiguresOrWarn, so that a figure never fails a run.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "studies/kinds/gnuplot_script.h"

namespace fotune::cli {

std::vector<std::string> PlotClosedLoop(const std::filesystem::path& dir, int n);
// The scripts behind them (to run in the run's directory, reading trace.csv), for the report.
studies::GnuplotFigures ClosedLoopFigures(int n);
// The free plant of order n: x_1 against x_2 .. x_min(n, 3), titled with the case's name.
studies::GnuplotFigures FreeAttractorFigures(const std::string& case_name, int n);
std::vector<std::string> PlotFreeAttractor(const std::filesystem::path& dir,
                                           const std::string& case_name, int n);

// Runs gnuplot on `script_name` with `dir` as its working directory, without a shell (an
// argument vector: no character of a path or name is interpreted); gnuplot's stderr goes to
// `log_file`, a new file (an existing file or link there fails the run). Throws
// std::runtime_error naming the script on failure.
void RunGnuplot(const std::filesystem::path& dir, const std::string& script_name,
                const std::filesystem::path& log_file);

// Draws `figures` (a PNG script reading data in `dir`): writes the script as dir/`script_name`
// for the user to restyle, runs gnuplot with its outputs redirected into a private directory
// (mkdtemp, inside `dir`) and renames each figure into `dir`, so gnuplot never writes through a
// path that already exists there (a planted link is replaced, its target untouched). On failure
// gnuplot's stderr is left as dir/gnuplot.log. Returns the figure paths; none for no figures.
std::vector<std::string> RenderFigures(const std::filesystem::path& dir,
                                       const studies::GnuplotFigures& figures,
                                       const std::string& script_name);

// Runs `draw` (which renders figures and returns their paths) and returns what it returns. A
// figure that cannot be drawn (gnuplot missing, or failing on degenerate data such as an empty
// histogram range) must not fail a run whose results are written: any exception of `draw` is
// reported as one line on stderr, "fotune <command>: warning: figures skipped: <why>", and no
// path is returned. The run's exit code stays its outcome's.
std::vector<std::string> DrawFiguresOrWarn(const std::string& command,
                                           const std::function<std::vector<std::string>()>& draw);

}  // namespace fotune::cli
