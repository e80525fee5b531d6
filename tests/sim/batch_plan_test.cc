// model::PlanBatches: the one rule of what shares a batched pass.
#include "sim/model/batch_plan.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tests/source_path.h"

namespace fotune::model {
namespace {

using fotune::test_support::Source;

class PlanBatchesTest : public ::testing::Test {
 protected:
  // `count` loops of the paper's case; loop k at alphas[k] when given, with the linear filter
  // where linear[k].
  void Make(size_t count, std::vector<double> alphas = {}, std::vector<bool> linear = {}) {
    loops_.clear();
    solver_.clear();
    loops_.reserve(count);
    for (size_t k = 0; k < count; ++k) {
      const double alpha = alphas.empty() ? spec_.alpha : alphas[k];
      const FilterKind filter =
          !linear.empty() && linear[k] ? FilterKind::kLinear : FilterKind::kNonlinear;
      loops_.emplace_back(spec_.plant, gains_, spec_.reference, alpha, filter);
      fde::FdeOptions options = spec_.solver;
      options.alpha = alpha;
      solver_.push_back(options);
    }
    pointers_.clear();
    for (const ClosedLoop& loop : loops_) pointers_.push_back(&loop);
  }
  io::CaseSpec spec_ = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  GainSet gains_ = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<ClosedLoop> loops_;
  std::vector<const ClosedLoop*> pointers_;
  std::vector<fde::FdeOptions> solver_;
};

using Passes = std::vector<std::vector<size_t>>;
using Indices = std::vector<size_t>;

TEST_F(PlanBatchesTest, PassesOfAtMostMaxLanesAndASmallLastPassRunsAlone) {
  Make(19);
  BatchPlan plan = PlanBatches(pointers_, solver_, 8, 4);
  EXPECT_EQ(plan.passes, (Passes{{0, 1, 2, 3, 4, 5, 6, 7}, {8, 9, 10, 11, 12, 13, 14, 15}}));
  EXPECT_EQ(plan.singles, (Indices{16, 17, 18}));
  plan = PlanBatches(pointers_, solver_, 8, 2);
  ASSERT_EQ(plan.passes.size(), 3u);
  EXPECT_EQ(plan.passes[2], (Indices{16, 17, 18}));
  EXPECT_TRUE(plan.singles.empty());
  Make(3);
  plan = PlanBatches(pointers_, solver_, 8, 4);  // a group below min_lanes
  EXPECT_TRUE(plan.passes.empty());
  EXPECT_EQ(plan.singles, (Indices{0, 1, 2}));
}

TEST_F(PlanBatchesTest, LanesOfTheirOwnAlphaShareAPassButOtherSolverOptionsDoNot) {
  Make(6, {0.98, 0.95, 0.98, 0.9, 0.97, 0.96});
  solver_[2].step_s = spec_.solver.step_s / 2;  // another grid: a group of its own
  const BatchPlan plan = PlanBatches(pointers_, solver_, 8, 2);
  EXPECT_EQ(plan.passes, (Passes{{0, 1, 3, 4, 5}}));
  EXPECT_EQ(plan.singles, (Indices{2}));
}

TEST_F(PlanBatchesTest, AGroupThatBatchRefusalRefusesRunsOneAtATime) {
  Make(5, {}, {false, false, true, false, false});  // lane 2's filter differs from lane 0's
  BatchPlan plan = PlanBatches(pointers_, solver_, 8, 2);
  EXPECT_TRUE(plan.passes.empty());
  EXPECT_EQ(plan.singles, (Indices{0, 1, 2, 3, 4}));
  Make(4);
  for (fde::FdeOptions& o : solver_) o.history = fde::HistoryAlgorithm::kDirect;
  plan = PlanBatches(pointers_, solver_, 8, 2);
  EXPECT_TRUE(plan.passes.empty());
  EXPECT_EQ(plan.singles.size(), 4u);
  EXPECT_THROW(PlanBatches(pointers_, {}, 8, 2), std::invalid_argument);
}

}  // namespace
}  // namespace fotune::model
