// `fotune study FILE`: runs a study file of any registered kind (studies/kinds/kind.h) with the
// engine of studies/engine: parallel, deterministic, journalled, resumable, shardable. After a
// complete run it writes the kind's files and figures and prints the kind's summary lines, all
// given by the kind (LoadedStudy): this command knows no kind by name.
#pragma once

#include <CLI/CLI.hpp>

namespace fotune::cli {

std::function<int()> AddStudyCommand(CLI::App& app);

}  // namespace fotune::cli
