// Gnuplot scripts as data: what a study kind returns for its figures (LoadedStudy::figures), and
// the pieces the kinds share. Building a script runs nothing; the front end writes it beside the
// data and runs gnuplot there (cli/plots.h: RunGnuplot, without a shell).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace fotune::studies {

// A script to run with the study directory as gnuplot's working directory, and the figure files
// it makes there (names relative to that directory). No files: there is nothing to plot.
struct GnuplotFigures {
  std::string script;
  std::vector<std::string> files;
};

// `text` as a gnuplot single-quoted string literal: ' doubled (gnuplot's only escape there) and
// line breaks replaced by spaces, so a name from an input file cannot end the string and start a
// command (gnuplot's `system` would run one). Every string from an input file that enters a
// script goes through this.
std::string GnuplotQuoted(const std::string& text);

// The first lines of every study script: UTF-8, CSV input, 900x600 PNG (pngcairo), a grid.
inline constexpr const char* kStudyPlotPreamble =
    "set encoding utf8\nset datafile separator ','\nset terminal pngcairo size 900,600 "
    "enhanced font 'Sans,11'\nset grid\n";

// The 1-based column of `name` in the header line of out_dir/trials.csv (the header's cells split
// at commas); 0 when there is no such column or no file.
int TrialsCsvColumn(const std::filesystem::path& out_dir, const std::string& name);

// Appends to `figures` a histogram (20 bins) of trials.csv's column `column_name` over the
// trials, as cost_distribution.png; nothing when trials.csv has no such column. With `log_x` the
// bins are equal in log10 of the value and the x axis is logarithmic (values <= 0 are left out,
// and said in the title), for costs spread over decades. With `split_by`, the name of a column of
// true/false cells (a multistart's "feasible"), the trials of each class are counted apart on
// the same bins and drawn as two overlaid series (true first in the key), so that the costs of
// trials that end infeasible are not read as costs of usable gain sets; without that column the
// histogram is drawn unsplit.
void AddTrialsHistogram(const std::filesystem::path& out_dir, const std::string& column_name,
                        GnuplotFigures& figures, bool log_x = false,
                        const std::string& split_by = "");

// Where a convergence figure reads its data: a CSV file with one header line and one row per
// evaluation (1-based columns). Several runs may follow each other in the file, each starting
// at evaluation 1 and separated by a blank line (the multistart study's convergence.csv).
struct ConvergenceData {
  std::string file;    // relative to gnuplot's working directory; quoted with GnuplotQuoted
  int evaluation = 1;  // the evaluation's 1-based index within its run
  int cost = 2;        // the cost (always finite)
  int feasible = 4;    // 1 when the evaluation is feasible, 0 when not (or failed)
  std::string title;   // the figure's title, quoted
};

// Appends convergence.png: every evaluation's cost (feasible: grey dots, infeasible: red
// crosses) and the best feasible cost so far (a line per run, restarting at evaluation 1),
// against the evaluation; the y axis is logarithmic when every cost is > 0 (decided by
// gnuplot's `stats` on the data).
void AddConvergenceFigure(const ConvergenceData& data, GnuplotFigures& figures);

// One closed-loop run for an overlay: the file (t in column 1, a header line), the 1-based
// columns of S_1 = y - y_d and of u, and the curve's title (quoted).
struct OverlayCurve {
  std::string file;
  int s1_column = 0;
  int u_column = 0;
  std::string title;
};

// Appends overlay.png: S_1 (top) and u (bottom) against t of every curve, one colour per curve,
// so that a tuned run can be held against its base. `title` is the figure's title (quoted).
void AddOverlayFigure(const std::vector<OverlayCurve>& curves, const std::string& title,
                      GnuplotFigures& figures);

// One S_1 envelope of a sampling study: its CSV (t,min,q05,median,q95,max; a header line) and
// the name its curves carry.
struct EnvelopeCurve {
  std::string file;      // relative to gnuplot's working directory; quoted
  std::string name;      // quoted
  bool min_max = false;  // also draw the min-max band (under the 5-95% band)
};

// `output` (envelopes.png by default): every curve's S_1 envelope (5-95% band and median) with
// the pass bounds on S_1 drawn where they apply (max_abs_s1_tail on [T/2, T] of `horizon_s`,
// max_abs_s1_after from the default settle time); the other bounds of `pass` (metric, upper
// bound) are named in the title. The compare kind's figure (compare.cc), the montecarlo kind's
// envelope.png (one curve with its min-max band), and the report's for both kinds.
GnuplotFigures EnvelopesFigure(const std::vector<EnvelopeCurve>& curves,
                               const std::vector<std::pair<std::string, double>>& pass,
                               double horizon_s, const std::string& output = "envelopes.png");

// One axis of a sweep study's figures: the coordinate's label, whether it has a log scale, and
// whether its range is negative (then drawn as -value on the log axis: an observer pole).
struct SweepAxis {
  std::string label;
  bool log = false;
  bool negative = false;
};

// The axes of a sweep study's summary "result" (its "axes": coordinate, points, scale, lower,
// upper); empty when `result` has none or more than two (a summary written before scale was
// recorded reads as linear axes).
std::vector<SweepAxis> SweepAxesOf(const nlohmann::json& result);

// A sweep study's figures from its sweep_grid.csv (coordinate columns, then cost and
// smallest_margin): heatmap_cost.png and heatmap_smallest_margin.png over two axes, sweep.png
// (cost and smallest margin against the coordinate) over one; nothing for other axis counts.
// The sweep kind's figures (sweep.cc) and the report's.
GnuplotFigures SweepFigures(const std::vector<SweepAxis>& axes);

// front.png of a pareto study's summary.json (its "result": front, objectives, base_gains),
// read from pareto.csv and base.csv; no files when the front is empty (pareto_front.cc).
GnuplotFigures ParetoFrontFigure(const nlohmann::json& summary);

// Appends `output` (a PNG name made by the caller, not from a file): parallel coordinates of
// `rows` (one polyline per row over the axes `axis_names`, each axis scaled to [0, 1] between
// its smallest and largest value over the rows; an axis where they are equal sits at 0.5),
// coloured by `colour` (one value per row, a colour bar titled `colour_name`). The numbers are
// written into the script as a datablock, so no file is read. Nothing when `rows` is empty.
void AddParallelCoordinates(const std::vector<std::string>& axis_names,
                            const std::vector<std::vector<double>>& rows,
                            const std::vector<double>& colour, const std::string& colour_name,
                            const std::string& title, const std::string& output,
                            GnuplotFigures& figures);

// Appends `output` (a PNG name made by the caller): the points (x, y, feasible: 1 or 0) as a
// scatter of y against x, feasible ones as filled circles, the others as red crosses, axes
// logarithmic where every value is > 0 and they span 3x or more. Written into the script as a
// datablock. Nothing when `points` is empty.
void AddTradeOffFigure(const std::string& x_name, const std::string& y_name,
                       const std::vector<std::vector<double>>& points, const std::string& title,
                       const std::string& output, GnuplotFigures& figures);

// The same figures as SVG (gnuplot's svg terminal, same sizes, white background), written into
// `svg_dir` instead of gnuplot's working directory: every `set terminal pngcairo size W,H ...`
// becomes the svg terminal at W x H and every `set output 'NAME.png'` becomes
// `set output 'SVG_DIR/NAME.svg'`. The files of the result are the SVG names (relative to
// svg_dir). For the report (one self-contained HTML file with the figures inline).
GnuplotFigures SvgFigures(const GnuplotFigures& png, const std::filesystem::path& svg_dir);

// The same PNG figures written into `dir` (every `set output 'NAME.png'` becomes
// `set output 'DIR/NAME.png'`): gnuplot writes into a private directory, never through a path
// of the output directory (cli/plots.h: RenderFigures moves them into place).
GnuplotFigures PngFiguresIn(const GnuplotFigures& png, const std::filesystem::path& dir);

}  // namespace fotune::studies
