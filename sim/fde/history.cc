#include "sim/fde/history.h"

#include <fmt/format.h>

#include <stdexcept>

#include "sim/fde/direct_history.h"
#include "sim/fde/fast_history.h"
#include "sim/fde/soe_history.h"

namespace fotune::fde {

namespace {

std::unique_ptr<History> MakeDirect(std::vector<std::vector<double>> kernels, int num_steps,
                                    int dim, const KernelOrigin*) {
  return std::make_unique<DirectHistory>(std::move(kernels), num_steps, dim);
}

std::unique_ptr<History> MakeFast(std::vector<std::vector<double>> kernels, int num_steps, int dim,
                                  const KernelOrigin*) {
  return std::make_unique<FastHistory>(std::move(kernels), num_steps, dim);
}

std::unique_ptr<History> MakeSoe(std::vector<std::vector<double>> kernels, int num_steps, int dim,
                                 const KernelOrigin* origin) {
  if (origin == nullptr) {
    throw std::invalid_argument(
        "history 'soe' needs the kernels' origin (alpha and one basis per kernel)");
  }
  return std::make_unique<SoeHistory>(std::move(kernels), num_steps, dim, *origin);
}

constexpr HistoryAlgorithmInfo kHistoryAlgorithms[] = {
    {"fast", HistoryAlgorithm::kFast, MakeFast},
    {"direct", HistoryAlgorithm::kDirect, MakeDirect},
    {"soe", HistoryAlgorithm::kSumOfExponentials, MakeSoe},
};

const HistoryAlgorithmInfo* InfoOf(HistoryAlgorithm algorithm) {
  for (const HistoryAlgorithmInfo& info : kHistoryAlgorithms) {
    if (info.algorithm == algorithm) return &info;
  }
  return nullptr;
}

}  // namespace

std::span<const HistoryAlgorithmInfo> HistoryAlgorithms() { return kHistoryAlgorithms; }

std::vector<std::string> HistoryAlgorithmNames() {
  std::vector<std::string> names;
  for (const HistoryAlgorithmInfo& info : kHistoryAlgorithms) names.emplace_back(info.name);
  return names;
}

HistoryAlgorithm HistoryAlgorithmFromName(const std::string& name) {
  for (const HistoryAlgorithmInfo& info : kHistoryAlgorithms) {
    if (name == info.name) return info.algorithm;
  }
  throw std::invalid_argument(fmt::format("history: unknown algorithm '{}' (valid: {})", name,
                                          fmt::join(HistoryAlgorithmNames(), ", ")));
}

const char* HistoryAlgorithmName(HistoryAlgorithm algorithm) {
  const HistoryAlgorithmInfo* info = InfoOf(algorithm);
  return info ? info->name : "?";
}

History::History(std::vector<std::vector<double>> kernels, int num_steps, int dim)
    : kernels_(std::move(kernels)), num_steps_(num_steps), dim_(dim) {
  if (num_steps < 1) throw std::invalid_argument("History: num_steps must be >= 1");
  if (dim < 1) throw std::invalid_argument("History: dim must be >= 1");
  for (const auto& w : kernels_) {
    if (w.size() < static_cast<size_t>(num_steps) + 1) {
      throw std::invalid_argument("History: a kernel is shorter than num_steps + 1");
    }
  }
}

History::~History() = default;

void History::Reset() {
  pushed_ = 0;
  Clear();
}

void History::Push(const double* f) {
  if (pushed_ > num_steps_) throw std::logic_error("History: pushed past num_steps");
  Append(pushed_, f);
  ++pushed_;
}

std::unique_ptr<History> MakeHistory(HistoryAlgorithm algorithm,
                                     std::vector<std::vector<double>> kernels, int num_steps,
                                     int dim, const KernelOrigin* origin) {
  const HistoryAlgorithmInfo* info = InfoOf(algorithm);
  if (info == nullptr) throw std::invalid_argument("history: an algorithm outside the table");
  return info->make(std::move(kernels), num_steps, dim, origin);
}

}  // namespace fotune::fde
