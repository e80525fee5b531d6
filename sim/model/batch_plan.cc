#include "sim/model/batch_plan.h"

#include <algorithm>
#include <stdexcept>

#include "sim/model/batch_simulation.h"

namespace fotune::model {

BatchPlan PlanBatches(const std::vector<const ClosedLoop*>& loops,
                      const std::vector<fde::FdeOptions>& solver, size_t max_lanes,
                      size_t min_lanes) {
  if (solver.size() != loops.size() || max_lanes < 1 || min_lanes < 1) {
    throw std::invalid_argument("PlanBatches: one solver per loop, max_lanes and min_lanes >= 1");
  }
  BatchPlan plan;
  const size_t count = loops.size();
  std::vector<char> grouped(count, 0);
  for (size_t s = 0; s < count; ++s) {
    if (grouped[s]) continue;
    std::vector<size_t> group;
    std::vector<const ClosedLoop*> members;
    for (size_t o = s; o < count; ++o) {
      fde::FdeOptions options = solver[o];
      options.alpha = solver[s].alpha;
      if (grouped[o] || !(options == solver[s])) continue;
      grouped[o] = 1;
      group.push_back(o);
      members.push_back(loops[o]);
    }
    if (group.size() < min_lanes || !BatchRefusal(members, solver[s]).empty()) {
      plan.singles.insert(plan.singles.end(), group.begin(), group.end());
      continue;
    }
    for (size_t first = 0; first < group.size(); first += max_lanes) {
      const size_t last = std::min(group.size(), first + max_lanes);
      if (last - first < min_lanes) {
        plan.singles.insert(plan.singles.end(), group.begin() + static_cast<std::ptrdiff_t>(first),
                            group.end());
        break;
      }
      plan.passes.emplace_back(group.begin() + static_cast<std::ptrdiff_t>(first),
                               group.begin() + static_cast<std::ptrdiff_t>(last));
    }
  }
  std::sort(plan.singles.begin(), plan.singles.end());
  return plan;
}

}  // namespace fotune::model
