#include "cli/output.h"

#include <sstream>

#include "util/atomic_file.h"

namespace fotune::cli {

void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write) {
  std::ostringstream content;
  write(content);  // throws before anything is written
  try {
    util::WriteFileAtomically(path, content.str());
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
}

}  // namespace fotune::cli
