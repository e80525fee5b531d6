// Small helpers shared by the subcommands: atomic file output and the exit-code convention.
#pragma once

#include <filesystem>
#include <functional>
#include <ostream>
#include <stdexcept>
#include <string>

namespace fotune::cli {

// Exit codes of every subcommand; kExitCodes says what each means, and `fotune --help` prints
// that table (ExitCodesHelp). The README quotes it.
enum ExitCode : int {
  kExitOk = 0,
  kExitResultFail = 1,
  kExitBadInput = 2,
  kExitInternal = 3,
};
struct ExitCodeInfo {
  ExitCode code;
  const char* meaning;
};
inline constexpr ExitCodeInfo kExitCodes[] = {
    {kExitOk, "done (check: all conditions hold)"},
    {kExitResultFail,
     "a run diverged or failed (check: a condition fails; tune: the verdict is infeasible, "
     "failed or step_unresolved; study: trials failed)"},
    {kExitBadInput, "bad input: a command line, file or value (nothing written)"},
    {kExitInternal, "internal error (a bug in fotune)"},
};
// "Exit codes: 0 done (...), 1 ..., 2 ..., 3 ...", wrapped at 100 columns.
std::string ExitCodesHelp();

// Bad input from the user: the message names the field and what is allowed.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Ends the command with `code`, printing nothing: an MPI worker rank whose error rank 0 reports
// (or has reported itself), so that a job of K ranks prints one message, not K.
class QuietExit : public std::exception {
 public:
  explicit QuietExit(int code) : code_(code) {}
  int code() const { return code_; }
  const char* what() const noexcept override { return "quiet exit"; }

 private:
  int code_;
};

// The command line of this process (set once by main), for the output marker below.
void SetCommandLine(int argc, char** argv);

// Creates `dir` (and its parents) for outputs; refuses (UsageError naming --out) an empty path,
// a path that is a file and a directory that cannot be created.
void CreateOutputDir(const std::filesystem::path& dir);

// Makes `dir` ready to receive the outputs of this command: creates it, and refuses (UsageError
// naming --out) an empty path, a path that is a file, a directory that cannot be created or
// written, and, unless `force`, a directory that already holds files written by another command
// line or by something else (files of different runs must not mix). Subdirectories are other
// runs' business and do not count. A marker file, .fotune-out.json, records the command line
// that owns the directory; running the same command line again reuses it.
void ClaimOutputDir(const std::filesystem::path& dir, bool force);

// Writes `path` atomically (util::WriteFileAtomically: a temporary file renamed over it) with
// what `write` produces; if `write` throws, nothing is written. A file that cannot be written is
// a UsageError naming it.
void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write);
// The same with the file's whole content given (no copy through a stream).
void WriteFileAtomically(const std::filesystem::path& path, const std::string& content);

}  // namespace fotune::cli
