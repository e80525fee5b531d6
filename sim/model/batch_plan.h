// Which runs share a batched pass (batch_simulation.h) and which run one at a time: the one rule
// of every caller (tuning's points of one case, a robust objective's scenarios).
//
// Loops are grouped in index order among loops whose solver options are equal but for alpha
// (lanes of their own alpha share a pass). A group runs in passes of up to `max_lanes` loops, in
// index order; a group that BatchRefusal refuses (among others a multi-order plant, one order
// per state: model::Simulate runs it with its orders), a group smaller than `min_lanes`, and a last
// pass smaller than `min_lanes` (a pass costs about as much as several single runs) run one at a
// time. A run's result does not depend on the pass it lands in, so neither does anything
// computed from the results by index.
#pragma once

#include <cstddef>
#include <vector>

#include "sim/fde/solver.h"
#include "sim/model/closed_loop.h"

namespace fotune::model {

struct BatchPlan {
  std::vector<std::vector<size_t>> passes;  // loop indices, each pass in ascending order
  std::vector<size_t> singles;              // ascending
};

// `solver[k]` is loop k's solver options (solver[k].alpha its loop's alpha). max_lanes >= 1,
// min_lanes >= 1.
BatchPlan PlanBatches(const std::vector<const ClosedLoop*>& loops,
                      const std::vector<fde::FdeOptions>& solver, size_t max_lanes,
                      size_t min_lanes);

}  // namespace fotune::model
