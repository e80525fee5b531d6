#include "sim/fde/multi_order.h"

#include <cmath>
#include <stdexcept>
#include <utility>

namespace fotune::fde {

OrderGroups GroupByOrder(const std::vector<double>& component_alpha) {
  OrderGroups out;
  for (size_t i = 0; i < component_alpha.size(); ++i) {
    size_t g = 0;
    while (g < out.alphas.size() && out.alphas[g] != component_alpha[i]) ++g;
    if (g == out.alphas.size()) {
      out.alphas.push_back(component_alpha[i]);
      out.members.emplace_back();
    }
    out.group.push_back(static_cast<int>(g));
    out.members[g].push_back(static_cast<int>(i));
  }
  return out;
}

GroupedHistory::GroupedHistory(std::vector<std::unique_ptr<History>> groups,
                               std::vector<std::vector<int>> members, int num_steps, int dim)
    : History({}, num_steps, dim), groups_(std::move(groups)), members_(std::move(members)) {
  if (groups_.empty() || groups_.size() != members_.size()) {
    throw std::invalid_argument("GroupedHistory: one member list per group, at least one group");
  }
  std::vector<char> seen(static_cast<size_t>(dim), 0);
  size_t count = 0;
  for (size_t g = 0; g < groups_.size(); ++g) {
    if (!groups_[g] || groups_[g]->dim() != static_cast<int>(members_[g].size()) ||
        groups_[g]->num_kernels() != groups_.front()->num_kernels()) {
      throw std::invalid_argument("GroupedHistory: a group's history does not fit its members");
    }
    for (int c : members_[g]) {
      if (c < 0 || c >= dim || seen[static_cast<size_t>(c)]) {
        throw std::invalid_argument("GroupedHistory: the members do not partition 0..dim-1");
      }
      seen[static_cast<size_t>(c)] = 1;
      ++count;
    }
    scratch_.emplace_back(members_[g].size());
  }
  if (count != static_cast<size_t>(dim)) {
    throw std::invalid_argument("GroupedHistory: the members do not partition 0..dim-1");
  }
}

void GroupedHistory::Sum(int k, double* out) const {
  for (size_t g = 0; g < groups_.size(); ++g) {
    std::vector<double>& s = scratch_[g];
    groups_[g]->Sum(k, s.data());
    const std::vector<int>& m = members_[g];
    for (size_t i = 0; i < m.size(); ++i) out[m[i]] = s[i];
  }
}

void GroupedHistory::Append(int, const double* f) {
  for (size_t g = 0; g < groups_.size(); ++g) {
    std::vector<double>& s = scratch_[g];
    const std::vector<int>& m = members_[g];
    for (size_t i = 0; i < m.size(); ++i) s[i] = f[m[i]];
    groups_[g]->Push(s.data());
  }
}

void GroupedHistory::Clear() {
  for (const std::unique_ptr<History>& g : groups_) g->Reset();
}

MethodParts MakeMethodParts(const FdeOptions& options, int dim) {
  const OrderGroups groups = GroupByOrder(options.ComponentAlphas(dim));
  const int N = options.NumSteps();
  std::vector<MethodKernels> kernels;
  std::vector<const MethodKernels*> pointers;
  kernels.reserve(groups.alphas.size());
  for (double a : groups.alphas) {
    kernels.push_back(MakeMethodKernels(options.method, a, N));
    pointers.push_back(&kernels.back());
  }
  MethodParts parts;
  parts.stepper =
      MakeStepper(options.method, options,
                  MakeComponentWeights(pointers, groups.alphas, groups.group, options.step_s));
  if (kernels.size() == 1) {
    parts.history =
        MakeHistory(options.history, std::move(kernels[0].kernels), N, dim, &kernels[0].origin);
    return parts;
  }
  std::vector<std::unique_ptr<History>> histories;
  for (size_t g = 0; g < kernels.size(); ++g) {
    histories.push_back(MakeHistory(options.history, std::move(kernels[g].kernels), N,
                                    static_cast<int>(groups.members[g].size()),
                                    &kernels[g].origin));
  }
  parts.history = std::make_unique<GroupedHistory>(std::move(histories), groups.members, N, dim);
  return parts;
}

}  // namespace fotune::fde
