// Atomic file output, shared by the study engine (journal rewrites, summary.json, trials.csv),
// the study kinds (grids, envelopes, best gains) and the CLI (traces, metrics, reports).
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

namespace fotune::util {

// A file or directory that cannot be read or written where the user pointed fotune (a directory,
// a link or a file in the way, no permission, a full disk): the message names the path. The
// front ends report it as bad input (the CLI's exit 2, Python's OSError), never as a bug.
class FileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Writes `content` to `path` through a temporary file renamed over it, so a reader never sees half
// a file; creates the parent directory. The temporary is a new file of a unique name beside
// `path` (`path` + ".partial-XXXXXX", created with O_CREAT | O_EXCL, which never opens an existing
// file or follows a link), so nothing is ever written through a path the program did not create;
// the rename replaces `path` itself (a link at `path` is replaced, its target left untouched).
// Throws FileError naming the file on failure, a directory at `path` included (the
// temporary is removed). Safe from several threads for different paths; two writers of one path
// race (the last rename wins).
void WriteFileAtomically(const std::filesystem::path& path, const std::string& content);

// A new, private directory `parent`/`prefix`XXXXXX (mkdtemp: mode 0700, a name no one else holds),
// created with `parent`. Throws FileError naming it on failure.
std::filesystem::path MakeUniqueDirectory(const std::filesystem::path& parent,
                                          const std::string& prefix);

}  // namespace fotune::util
