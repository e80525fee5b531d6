// Gnuplot scripts as data: what a study kind returns for its figures (LoadedStudy::figures), and
// the pieces the kinds share. Building a script runs nothing; the front end writes it beside the
// data and runs gnuplot there (cli/plots.h: RunGnuplot, without a shell).
#pragma once

#include <filesystem>
#include <string>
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
// trials, as cost_distribution.png; nothing when trials.csv has no such column.
void AddTrialsHistogram(const std::filesystem::path& out_dir, const std::string& column_name,
                        GnuplotFigures& figures);

}  // namespace fotune::studies
