// Small helpers shared by the subcommands: atomic file output and the exit-code convention.
#pragma once

#include <filesystem>
#include <functional>
#include <ostream>
#include <stdexcept>
#include <string>

namespace fotune::cli {

// Exit codes of every subcommand (documented in `fotune --help` and the README).
enum ExitCode : int {
  kExitOk = 0,          // done; for `check`: every condition holds
  kExitResultFail = 1,  // a run diverged or failed, or (check) a condition fails
  kExitBadInput = 2,    // bad command line, file or value; nothing was written
  kExitInternal = 3,    // an unexpected exception: a bug in fotune
};

// Bad input from the user: the message names the field and what is allowed.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Writes `path` atomically (util::WriteFileAtomically: a temporary file renamed over it) with
// what `write` produces; if `write` throws, nothing is written. A file that cannot be written is
// a UsageError naming it.
void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write);

}  // namespace fotune::cli
