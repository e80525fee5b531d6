// `fotune verify`: the FDE solvers against exact solutions (relaxation, Diethelm's problem).
#pragma once

#include <CLI/CLI.hpp>

namespace fotune::cli {

// Registers the subcommand on `app`; the returned callback runs it and gives the exit code.
std::function<int()> AddVerifyCommand(CLI::App& app);

}  // namespace fotune::cli
