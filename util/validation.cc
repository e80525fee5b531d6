#include "util/validation.h"

#include <stdexcept>

namespace fotune::util {

std::string JoinProblems(const std::string& problems) {
  std::string out;
  size_t start = 0;
  while (start < problems.size()) {
    size_t end = problems.find('\n', start);
    if (end == std::string::npos) end = problems.size();
    if (end > start) {
      if (!out.empty()) out += "; ";
      out.append(problems, start, end - start);
    }
    start = end + 1;
  }
  return out;
}

void ThrowIfProblems(const std::string& problems, const std::string& context) {
  if (problems.empty()) return;
  const std::string joined = JoinProblems(problems);
  throw std::invalid_argument(context.empty() ? joined : context + ": " + joined);
}

}  // namespace fotune::util
