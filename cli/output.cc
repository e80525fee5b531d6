#include "cli/output.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>
#include <vector>

#include "util/atomic_file.h"

namespace fotune::cli {

namespace {

// The process's arguments after the program name, without --force: what owns an output dir.
std::vector<std::string>& CommandLine() {
  static std::vector<std::string> args;
  return args;
}

constexpr const char* kMarker = ".fotune-out.json";

}  // namespace

std::string ExitCodesHelp() {
  std::string text = "Exit codes:", line;
  for (const ExitCodeInfo& e : kExitCodes) {
    text +=
        fmt::format("{} {} {}", &e == kExitCodes ? "" : ",", static_cast<int>(e.code), e.meaning);
  }
  text += ".";
  // Wrapped at word boundaries.
  std::string out;
  std::istringstream words(text);
  for (std::string word; words >> word;) {
    if (!line.empty() && line.size() + 1 + word.size() > 100) {
      out += line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  return out + line;
}

void SetCommandLine(int argc, char** argv) {
  CommandLine().clear();
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) != "--force") CommandLine().emplace_back(argv[i]);
  }
}

void CreateOutputDir(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  if (dir.empty()) throw UsageError("--out: must not be empty");
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    throw UsageError(fmt::format("--out '{}': is a file, not a directory", dir.string()));
  }
  fs::create_directories(dir, ec);
  if (ec) {
    throw UsageError(fmt::format("--out '{}': cannot create it: {}", dir.string(), ec.message()));
  }
}

void ClaimOutputDir(const std::filesystem::path& dir, bool force) {
  namespace fs = std::filesystem;
  CreateOutputDir(dir);
  std::error_code ec;
  const nlohmann::json mine = {{"fotune_out", 1}, {"command_line", CommandLine()}};
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && entry.path().filename() != kMarker) {
      files.push_back(entry.path().filename().string());
    }
  }
  if (!files.empty() && !force) {
    nlohmann::json owner;
    if (std::ifstream in(dir / kMarker); in) {
      owner = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    }
    if (owner != mine) {
      // A marker of the wrong shape (edited, or not ours) reads as "not written by fotune".
      const bool readable = owner.is_object() && owner.contains("command_line") &&
                            owner["command_line"].is_array() &&
                            std::all_of(owner["command_line"].begin(), owner["command_line"].end(),
                                        [](const nlohmann::json& a) { return a.is_string(); });
      const std::string who =
          readable
              ? fmt::format("written by another command line (fotune {})",
                            fmt::join(owner["command_line"].get<std::vector<std::string>>(), " "))
              : "not written by fotune";
      throw UsageError(fmt::format(
          "--out '{}': holds files {} (for example {}): choose another directory, or pass "
          "--force to write over them",
          dir.string(), who, files.front()));
    }
  }
  try {
    util::WriteFileAtomically(dir / kMarker, mine.dump(2) + "\n");
  } catch (const std::runtime_error& e) {
    throw UsageError(fmt::format("--out '{}': cannot write there: {}", dir.string(), e.what()));
  }
}

void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write) {
  std::ostringstream content;
  write(content);  // throws before anything is written
  WriteFileAtomically(path, content.str());
}

void WriteFileAtomically(const std::filesystem::path& path, const std::string& content) {
  try {
    util::WriteFileAtomically(path, content);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
}

}  // namespace fotune::cli
