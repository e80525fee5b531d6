// Where the tests find the project's own files: ctest sets FOTUNE_SOURCE_DIR to the source tree
// (tests/CMakeLists.txt); run by hand, a test binary reads them relative to the working directory.
#pragma once

#include <cstdlib>
#include <string>

namespace fotune::test_support {

// FOTUNE_SOURCE_DIR/relative, or ./relative when the variable is unset.
inline std::string Source(const std::string& relative) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/" + relative;
}

}  // namespace fotune::test_support
