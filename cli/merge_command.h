// `fotune merge`: joins the journals of a study's shards (or any directories of one study) into
// one study directory (docs/studies.md).
//
//   fotune merge --out DIR SHARD_DIR...
//
// Writes DIR/trials.jsonl (all trials, by index, as an unsharded study), DIR/summary.json (the
// engine's part: counts and failures) and DIR/trials.csv. Every input must hold a journal of the
// same study (same fingerprint); a trial found in two inputs must have the same record; DIR may
// hold a journal only if it is one of the inputs. Resume DIR with the study command to run
// missing trials and write the study kind's own outputs.
//
// Exit codes: 0 every trial is present, 1 merged but some trials are missing (listed), 2 bad
// input (different studies, conflicting records, no journal; nothing written).
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace fotune::cli {

// Registers the subcommand on `app`; the returned callback runs it and gives the exit code, or
// -1 when the subcommand was not chosen.
std::function<int()> AddMergeCommand(CLI::App& app);

}  // namespace fotune::cli
