// `fotune study FILE`: runs a study (multistart, sweep, montecarlo, compare) with the engine of
// studies/engine: parallel, deterministic, journalled, resumable, shardable.
#pragma once

#include <CLI/CLI.hpp>

namespace fotune::cli {

std::function<int()> AddStudyCommand(CLI::App& app);

}  // namespace fotune::cli
