#include "util/validation.h"

#include <fmt/format.h>

#include <stdexcept>

namespace fotune::util {

std::string FormatProblem(const Problem& problem) {
  return problem.path.empty() ? problem.message : problem.path + ": " + problem.message;
}

void Problems::Add(std::string path, std::string message) {
  list_.push_back({std::move(path), std::move(message)});
}

void Problems::Append(const Problems& other, std::string_view prefix) {
  for (const Problem& p : other.list_) {
    std::string path(prefix);
    if (!path.empty() && !p.path.empty() && p.path.front() != '[') path += ".";
    path += p.path;
    list_.push_back({std::move(path), p.message});
  }
}

std::string Problems::Lines() const {
  std::string out;
  for (const Problem& p : list_) out += FormatProblem(p) + "\n";
  return out;
}

std::string Problems::OneLine() const {
  std::string out;
  for (const Problem& p : list_) {
    if (!out.empty()) out += "; ";
    out += FormatProblem(p);
  }
  return out;
}

void ThrowIfProblems(const Problems& problems, const std::string& context) {
  if (problems.empty()) return;
  const std::string joined = problems.OneLine();
  throw std::invalid_argument(context.empty() ? joined : context + ": " + joined);
}

void CheckThreads(Problems& problems, const std::string& path, int threads) {
  if (threads < 0 || threads > kMaxThreads) {
    problems.Add(path, fmt::format("{} must be in [0, {}] (0: all cores)", threads, kMaxThreads));
  }
}

}  // namespace fotune::util
