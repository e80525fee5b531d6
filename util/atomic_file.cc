#include "util/atomic_file.h"

#include <fmt/format.h>

#include <fstream>
#include <stdexcept>

namespace fotune::util {

void WriteFileAtomically(const std::filesystem::path& path, const std::string& content) {
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  std::filesystem::path temporary = path;
  temporary += ".partial";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(fmt::format("cannot write '{}'", path.string()));
    out << content;
    out.flush();
    if (!out) {
      out.close();
      std::filesystem::remove(temporary);
      throw std::runtime_error(fmt::format("writing '{}' failed", path.string()));
    }
  }
  std::filesystem::rename(temporary, path);
}

}  // namespace fotune::util
