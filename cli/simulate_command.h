// `fotune simulate`: one closed-loop run of a case with a gain set: trace.csv (shortest
// round-trip numbers, sim/io/trace_file.h; not with --no-trace), metrics.json and, with --plot,
// the paper's figures.
#pragma once

#include <CLI/CLI.hpp>

namespace fotune::cli {

std::function<int()> AddSimulateCommand(CLI::App& app);

}  // namespace fotune::cli
