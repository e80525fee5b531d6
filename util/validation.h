// The convention of every Validate() in fotune (Ceres' options style, with structured
// problems): a Validate() returns every problem it finds as a list of {path, message}, the path
// naming the field or JSON path ("gains.r[2]", "h", "step_check.tolerance") and the message the
// value and the allowed range ("must be finite, got nan", "0 must be >= 1"). Empty when valid.
// One formatter prints a problem as "path: message"; a caller that knows where the struct sits
// in a file puts its paths under that prefix (Append(problems, "case.solver")).
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace fotune::util {

struct Problem {
  std::string path;     // field or JSON path; empty for a problem of the whole object
  std::string message;  // what is wrong and what is allowed
};

// "path: message" ("message" alone when the path is empty).
std::string FormatProblem(const Problem& problem);

class Problems {
 public:
  void Add(std::string path, std::string message);
  // Every problem of `other`, its paths put under `prefix` ("case.solver" + "." + path; an
  // index path "[2]" joins without the dot); an empty prefix keeps them as they are.
  void Append(const Problems& other, std::string_view prefix = "");

  bool empty() const { return list_.empty(); }
  size_t size() const { return list_.size(); }
  const std::vector<Problem>& list() const { return list_; }
  // Every problem formatted, one per line (each ending in '\n'); "" when empty.
  std::string Lines() const;
  // Every problem formatted, joined by "; " (for the one line of an exception).
  std::string OneLine() const;

 private:
  std::vector<Problem> list_;
};

// The largest thread count any option accepts (threads, --threads, a study's threads): more is a
// mistake (a typo of the core count), refused before anything is allocated.
inline constexpr int kMaxThreads = 1024;
// Adds "<path>: N must be in [0, 1024] (0: all cores)" unless 0 <= threads <= kMaxThreads.
void CheckThreads(Problems& problems, const std::string& path, int threads);

// Throws std::invalid_argument("<context>: <problems.OneLine()>") unless `problems` is empty;
// without context the message is the joined problems alone.
void ThrowIfProblems(const Problems& problems, const std::string& context = "");

}  // namespace fotune::util
