// The case file's list form of "alpha" (one order per plant state) through the case reader,
// model::Simulate, the free plant and the batch planner.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "sim/fde/multi_order.h"
#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "sim/model/batch_plan.h"
#include "sim/model/batch_simulation.h"
#include "sim/model/closed_loop.h"
#include "sim/model/simulation.h"
#include "tests/source_path.h"

namespace fotune::model {
namespace {

using fotune::test_support::Source;

nlohmann::json PaperCase(const nlohmann::json& alpha, double T = 1.0) {
  nlohmann::json j = io::ReadJsonFile(Source("studies/cases/paper_chua.json"), "case");
  j["alpha"] = alpha;
  j["horizon_s"] = T;
  return j;
}

// metrics.json's content without the wall time.
std::string MetricsText(const SimulationResult& r) {
  nlohmann::json m = r.metrics.ToJson();
  m.erase("wall_time_s");
  return m.dump();
}

SimulationResult RunCase(const io::CaseSpec& spec, fde::Method method) {
  const ClosedLoop loop(spec.plant, io::LoadGainFile(Source("studies/gains/paper.json")),
                        spec.reference, spec.alpha, FilterKind::kNonlinear);
  fde::FdeOptions solver = spec.solver;
  solver.method = method;
  return Simulate(loop, spec.x0, solver, SimulationOptions{});
}

// "alpha": [a, a, a] is "alpha": a, bit for bit, with every method.
TEST(MultiOrderCase, EqualOrdersGiveTheScalarCasesMetricsBitwise) {
  const io::CaseSpec scalar = io::CaseSpecFromJson(PaperCase(0.97));
  const io::CaseSpec list = io::CaseSpecFromJson(PaperCase({0.97, 0.97, 0.97}));
  EXPECT_TRUE(scalar.plant.orders().empty());
  EXPECT_EQ(list.plant.orders(), (std::vector<double>{0.97, 0.97, 0.97}));
  EXPECT_EQ(list.alpha, 0.97);
  for (const fde::MethodInfo& m : fde::Methods()) {
    SCOPED_TRACE(m.name);
    const SimulationResult a = RunCase(scalar, m.method);
    const SimulationResult b = RunCase(list, m.method);
    ASSERT_TRUE(a.solve.ok()) << a.solve.BriefReport();
    EXPECT_EQ(MetricsText(a), MetricsText(b));
    EXPECT_EQ(a.series.s1, b.series.s1);
    EXPECT_EQ(a.series.u, b.series.u);
  }
}

// The plant's states take the list, the controller's the design order alpha[0]; the run is the
// solver's multi-order run of the loop's system.
TEST(MultiOrderCase, PlantStatesTakeTheListAndTheControllerTheDesignOrder) {
  const io::CaseSpec spec = io::CaseSpecFromJson(PaperCase({0.97, 0.95, 0.9}));
  EXPECT_EQ(spec.alpha, 0.97);
  const ClosedLoop loop(spec.plant, io::LoadGainFile(Source("studies/gains/paper.json")),
                        spec.reference, spec.alpha, FilterKind::kNonlinear);
  const std::vector<double> orders = loop.StateOrders();
  ASSERT_EQ(orders.size(), static_cast<size_t>(loop.dim()));
  const Layout& L = loop.layout();
  for (int c = 0; c < L.dim; ++c) {
    const double expected = c >= L.x && c < L.x + L.n ? spec.plant.orders()[c - L.x] : 0.97;
    EXPECT_EQ(orders[static_cast<size_t>(c)], expected) << c;
  }
  const fde::FdeOptions options = LoopSolverOptions(loop, spec.solver);
  EXPECT_EQ(options.component_alpha, orders);

  const SimulationResult multi = RunCase(spec, fde::Method::kPece);
  const SimulationResult single =
      RunCase(io::CaseSpecFromJson(PaperCase(0.97)), fde::Method::kPece);
  ASSERT_TRUE(multi.solve.ok()) << multi.solve.BriefReport();
  EXPECT_NE(multi.series.s1, single.series.s1);

  // The same run by hand: the solver on the loop's system with the loop's state orders.
  fde::FdeSolver solver(options, loop.dim());
  std::vector<double> s1;
  loop.UseGrid(options.step_s, options.NumSteps());
  solver.Solve(
      loop.AsSystem(), loop.InitialState(spec.x0),
      [&](int, double t, const Eigen::VectorXd& X) { s1.push_back(loop.EvaluateStep(t, X).s1); });
  EXPECT_EQ(s1, multi.series.s1);

  fde::FdeOptions other = spec.solver;
  other.component_alpha = std::vector<double>(orders.size(), 0.5);
  EXPECT_THROW(LoopSolverOptions(loop, other), std::invalid_argument);
}

// The free plant (Figure 1) runs at the plant's orders.
TEST(MultiOrderCase, TheFreePlantRunsAtThePlantsOrders) {
  const io::CaseSpec spec = io::CaseSpecFromJson(PaperCase({0.97, 0.95, 0.9}));
  SimulationOptions so;
  so.record_trace = true;
  so.sample_dt_s = spec.solver.step_s;
  const SimulationResult r = SimulateFree(spec.plant, spec.x0, spec.solver, so);
  ASSERT_TRUE(r.solve.ok()) << r.solve.BriefReport();
  fde::FdeOptions options = spec.solver;
  options.component_alpha = spec.plant.orders();
  fde::FdeSolver solver(options, 3);
  std::vector<std::vector<double>> rows;
  solver.Solve(FreePlantSystem(spec.plant), spec.x0, [&](int, double t, const Eigen::VectorXd& x) {
    rows.push_back({t, x[0], x[1], x[2]});
  });
  EXPECT_EQ(rows, r.trace);
}

// A multi-order plant is not batched (a lane has one order): PlanBatches runs it alone.
TEST(MultiOrderCase, BatchesRefuseMultiOrderPlants) {
  const io::CaseSpec spec = io::CaseSpecFromJson(PaperCase({0.97, 0.95, 0.9}));
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<ClosedLoop> loops;
  for (int k = 0; k < 4; ++k) {
    loops.emplace_back(spec.plant, gains, spec.reference, spec.alpha, FilterKind::kNonlinear);
  }
  std::vector<const ClosedLoop*> pointers;
  for (const ClosedLoop& l : loops) pointers.push_back(&l);
  const std::string refusal = BatchRefusal(pointers, spec.solver);
  EXPECT_NE(refusal.find("multi-order"), std::string::npos) << refusal;
  const BatchPlan plan = PlanBatches(pointers, std::vector<fde::FdeOptions>(4, spec.solver), 8, 2);
  EXPECT_TRUE(plan.passes.empty());
  EXPECT_EQ(plan.singles, (std::vector<size_t>{0, 1, 2, 3}));
  fde::FdeOptions with_list = spec.solver;
  with_list.component_alpha = loops[0].StateOrders();
  EXPECT_NE(BatchRefusal(pointers, with_list), "");
}

void ExpectCaseError(const nlohmann::json& alpha, const std::string& fragment) {
  try {
    io::CaseSpecFromJson(PaperCase(alpha));
    FAIL() << "accepted " << alpha.dump() << "; expected an error containing: " << fragment;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(MultiOrderCase, BadListsAreRefusedNamingThePath) {
  ExpectCaseError({0.97, 0.95, 1.2}, "case.alpha[2]: 1.2 is outside the allowed range (0, 1]");
  ExpectCaseError({0.0, 0.95, 0.9}, "case.alpha[0]: 0 is outside the allowed range (0, 1]");
  ExpectCaseError({0.97, 0.95},
                  "case.alpha: has 2 entries, must be a number or have one order per plant state "
                  "(n = 3)");
  ExpectCaseError({0.97, 0.95, 0.9, 0.9}, "case.alpha: has 4 entries");
  ExpectCaseError(nlohmann::json::array(), "case.alpha: has 0 entries");
  ExpectCaseError({0.97, "x", 0.9}, "case.alpha[1]: must be a finite number");
  ExpectCaseError({0.97, nullptr, 0.9}, "case.alpha[1]: must be a finite number");
  ExpectCaseError("0.9", "case.alpha: must be a finite number");
  ExpectCaseError(1.5, "case.alpha: 1.5 is outside the allowed range (0, 1]");
}

}  // namespace
}  // namespace fotune::model
