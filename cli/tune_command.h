// `fotune tune`: search a space of gains for the case's best objective, with NLopt, Ceres or
// pagmo2.
#pragma once

#include <CLI/CLI.hpp>

namespace fotune::cli {

std::function<int()> AddTuneCommand(CLI::App& app);

}  // namespace fotune::cli
