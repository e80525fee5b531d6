#include "cli/output.h"

#include <sstream>

#include "studies/engine/tables.h"

namespace fotune::cli {

void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write) {
  std::ostringstream content;
  write(content);  // throws before anything is written
  try {
    studies::WriteFileAtomically(path, content.str());
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
}

}  // namespace fotune::cli
