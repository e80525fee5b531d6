// The convention of every Validate() in fotune (Ceres' options style): a Validate() returns
// every problem, one per line, each naming its field or JSON path and the allowed range
// ("gains.r[2]: must be finite, got nan", "max_evaluations: 0 must be >= 1"); empty when valid.
// These helpers turn such a list into the one-line message of an exception.
#pragma once

#include <string>

namespace fotune::util {

// The problems joined into one line ("a; b"), without trailing newlines.
std::string JoinProblems(const std::string& problems);

// Throws std::invalid_argument("<context>: <JoinProblems(problems)>") unless `problems` is
// empty; without context the message is the joined problems alone.
void ThrowIfProblems(const std::string& problems, const std::string& context = "");

}  // namespace fotune::util
