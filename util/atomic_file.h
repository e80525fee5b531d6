// Atomic file output, shared by the study engine (journal rewrites, summary.json, trials.csv),
// the study kinds (grids, envelopes, best gains) and the CLI (traces, metrics, reports).
#pragma once

#include <filesystem>
#include <string>

namespace fotune::util {

// Writes `content` to `path` through a temporary file (`path` + ".partial") renamed over it, so a
// reader never sees half a file; creates the parent directory. Throws std::runtime_error naming
// the file on failure (the temporary file is removed). Safe to call from several threads for
// different paths; two writers of one path race (the last rename wins).
void WriteFileAtomically(const std::filesystem::path& path, const std::string& content);

}  // namespace fotune::util
