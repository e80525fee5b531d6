// `fotune check`: the paper's stability conditions (docs/model.md section 7) for one gain file, or,
// with --search, the best a parameter space can do on a chosen subset of them.
//
//   fotune check --gains FILE [--Q identity|diag:q1,...,qn|FILE] [--json]
//   fotune check --search --gains BASE --space FILE [--conditions all|ab,bb|LIST] [--out DIR]
//                [--seed N] [--max-evals N] [--global ALG] [--local ALG|none] [--Q ...] [--json]
//
// Exit codes: 0 every condition holds (search: the chosen ones hold at the best point, verdict
// "feasible"), 1 some fails (search: "infeasible"), 2 bad input. With --out DIR the search writes
// DIR/search.json (FeasibilityResult::ToJson) and DIR/best_gains.json (a gain file with a
// "provenance" object carrying the verdict), whatever the verdict.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace fotune::cli {

// Registers the subcommand on `app`; the returned callback runs it and gives the exit code, or
// -1 when the subcommand was not chosen.
std::function<int()> AddCheckCommand(CLI::App& app);

}  // namespace fotune::cli
