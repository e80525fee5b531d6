// Multi-order (non-commensurate) systems: D^{a_i} X_i(t) = F_i(t, X(t)), one order a_i in (0, 1]
// per component (FdeOptions::component_alpha; empty: FdeOptions::alpha for every component).
//
// The components are grouped by distinct order. Each group has the kernels of its order
// (MakeMethodKernels) and its own history of the chosen algorithm over its components; a
// GroupedHistory scatters every pushed f into the groups and gathers their sums. The stepper
// reads h^a, a_0 and the start correction per component (ComponentWeights, steppers.h). With
// one group (a single order, or a list whose entries are all equal) the plain history is used:
// the run is bitwise the one-order run.
//
// Each component keeps its method's order for its own a_i (TheoreticalOrder(method, a_i, m)):
// the rules are applied component by component, the coupling only through F.
#pragma once

#include <memory>
#include <vector>

#include "sim/fde/history.h"
#include "sim/fde/solver.h"
#include "sim/fde/steppers.h"

namespace fotune::fde {

// Components by order.
struct OrderGroups {
  std::vector<double> alphas;             // the distinct orders, in order of first appearance
  std::vector<int> group;                 // group of component i
  std::vector<std::vector<int>> members;  // the components of each group, ascending
};
OrderGroups GroupByOrder(const std::vector<double>& component_alpha);

// A History over groups of components, each with its own history (of the same kernel count).
// It holds no kernels itself: num_kernels() is 0, the groups' histories hold them.
class GroupedHistory final : public History {
 public:
  // groups[g] is a history over members[g].size() components; the members partition 0..dim-1.
  // Throws std::invalid_argument otherwise.
  GroupedHistory(std::vector<std::unique_ptr<History>> groups,
                 std::vector<std::vector<int>> members, int num_steps, int dim);

  void Sum(int k, double* out) const override;
  HistoryAlgorithm algorithm() const override { return groups_.front()->algorithm(); }

 private:
  void Append(int j, const double* f) override;
  void Clear() override;

  std::vector<std::unique_ptr<History>> groups_;
  std::vector<std::vector<int>> members_;
  mutable std::vector<std::vector<double>> scratch_;  // one per group
};

// What a solver runs: the stepper and the history it reads.
struct MethodParts {
  std::unique_ptr<Stepper> stepper;
  std::unique_ptr<History> history;
};
// The stepper and history of validated `options` for `dim` components
// (options.ComponentAlphas(dim)).
MethodParts MakeMethodParts(const FdeOptions& options, int dim);

}  // namespace fotune::fde
