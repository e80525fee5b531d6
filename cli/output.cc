#include "cli/output.h"

#include <fstream>

#include <fmt/format.h>

namespace fotune::cli {

void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write) {
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  std::filesystem::path temporary = path;
  temporary += ".partial";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw UsageError(fmt::format("cannot write '{}'", path.string()));
    try {
      write(out);
    } catch (...) {
      out.close();
      std::filesystem::remove(temporary);
      throw;
    }
    out.flush();
    if (!out) {
      std::filesystem::remove(temporary);
      throw UsageError(fmt::format("writing '{}' failed", path.string()));
    }
  }
  std::filesystem::rename(temporary, path);
}

}  // namespace fotune::cli
