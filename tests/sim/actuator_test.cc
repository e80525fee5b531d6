// The actuator in the loop (sim/model/actuator.h): the plant gets clamp(u, lo, hi), the observers
// the commanded or the applied input, the trace and metrics carry both, batch lanes keep the bits
// of their one-at-a-time runs, and the case file's "actuator" is validated naming its JSON path.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/json_reader.h"
#include "sim/model/batch_simulation.h"
#include "sim/model/simulation.h"
#include "tests/source_path.h"

namespace fotune::model {
namespace {

using fotune::test_support::Source;
using nlohmann::json;

json PaperJson(double T) {
  json j = io::ReadJsonFile(Source("studies/cases/paper_chua.json"), "case");
  j["horizon_s"] = T;
  return j;
}

SimulationResult RunCase(const json& case_json, bool trace = false) {
  const io::CaseSpec c = io::CaseSpecFromJson(case_json);
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const ClosedLoop loop(c.plant, gains, c.reference, c.alpha, FilterKind::kNonlinear);
  SimulationOptions options;
  options.record_trace = trace;
  return Simulate(loop, c.x0, c.solver, options);
}

bool SameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

// Bounds that the paper's run never reaches: the clamp is the identity, so every commanded
// signal and metric keeps its bits, and the applied input equals the commanded one.
TEST(Actuator, BoundsNeverReachedKeepEveryBit) {
  json j = PaperJson(2);
  const SimulationResult free = RunCase(j);
  j["actuator"] = {{"saturation", {-1e6, 1e6}}};
  const SimulationResult wide = RunCase(j);
  EXPECT_TRUE(SameBits(free.series.s1, wide.series.s1));
  EXPECT_TRUE(SameBits(free.series.u, wide.series.u));
  EXPECT_TRUE(SameBits(wide.series.u, wide.series.u_applied));
  for (const MetricInfo& m : MetricTable()) {
    const double a = free.metrics.*m.member, b = wide.metrics.*m.member;
    EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << m.name;
  }
  EXPECT_FALSE(free.metrics.actuator.has_value());
  ASSERT_TRUE(wide.metrics.actuator.has_value());
  EXPECT_EQ(wide.metrics.actuator->saturated_fraction, 0.0);
  EXPECT_EQ(wide.metrics.actuator->max_abs_u_applied, free.metrics.max_abs_u);
  EXPECT_EQ(wide.metrics.actuator->tv_u_applied, free.metrics.tv_u);
  EXPECT_FALSE(free.metrics.ToJson().contains("actuator"));
  EXPECT_TRUE(wide.metrics.ToJson().contains("actuator"));
}

TEST(Actuator, ThePlantGetsTheClampedInputAndTheRunChanges) {
  json j = PaperJson(2);
  const SimulationResult free = RunCase(j, true);
  j["actuator"] = {{"saturation", {-20, 15}}};
  const SimulationResult sat = RunCase(j, true);
  ASSERT_TRUE(sat.solve.ok());
  ASSERT_EQ(sat.series.u_applied.size(), sat.series.u.size());
  size_t clamped = 0;
  for (size_t k = 0; k < sat.series.u.size(); ++k) {
    const double u = sat.series.u[k], ua = sat.series.u_applied[k];
    ASSERT_GE(ua, -20.0);
    ASSERT_LE(ua, 15.0);
    EXPECT_EQ(ua, std::min(15.0, std::max(-20.0, u))) << k;
    clamped += ua != u;
  }
  EXPECT_GT(clamped, 0u);
  EXPECT_NE(sat.metrics.ise, free.metrics.ise);
  EXPECT_DOUBLE_EQ(sat.metrics.actuator->saturated_fraction,
                   static_cast<double>(clamped) / sat.series.u.size());
  EXPECT_LE(sat.metrics.actuator->max_abs_u_applied, 20.0);
  // The trace's last column is the applied input, within the bounds.
  ASSERT_EQ(sat.trace_columns.back(), "u_applied");
  EXPECT_EQ(sat.trace_columns.size(), free.trace_columns.size() + 1);
  for (const auto& row : sat.trace) {
    EXPECT_GE(row.back(), -20.0);
    EXPECT_LE(row.back(), 15.0);
  }
}

// With "applied" the observers see u_a: a different run from "commanded" whenever the actuator
// saturates, and the same bits when it never does.
TEST(Actuator, TheObserverInputIsAChoice) {
  json j = PaperJson(2);
  j["actuator"] = {{"saturation", {-20, 20}}};
  const SimulationResult commanded = RunCase(j);
  j["actuator"]["observer_input"] = "applied";
  const SimulationResult applied = RunCase(j);
  EXPECT_NE(commanded.metrics.ise, applied.metrics.ise);
  j["actuator"] = {{"saturation", {-1e6, 1e6}}, {"observer_input", "applied"}};
  const SimulationResult wide = RunCase(j);
  j.erase("actuator");
  EXPECT_TRUE(SameBits(RunCase(j).series.u, wide.series.u));
}

TEST(Actuator, BatchLanesHaveTheBitsOfTheirOneAtATimeRuns) {
  json j = PaperJson(2);
  j["actuator"] = {{"saturation", {-20, 20}}};
  const GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  std::vector<ClosedLoop> loops;
  std::vector<Eigen::VectorXd> x0;
  std::vector<io::CaseSpec> cases;
  for (int k = 0; k < 9; ++k) {
    j["x0"][0] = 0.8 + 0.05 * k;
    cases.push_back(io::CaseSpecFromJson(j));
  }
  loops.reserve(cases.size());
  for (const io::CaseSpec& c : cases) {
    loops.emplace_back(c.plant, gains, c.reference, c.alpha, FilterKind::kNonlinear);
    x0.push_back(c.x0);
  }
  std::vector<const ClosedLoop*> pointers;
  for (const ClosedLoop& loop : loops) pointers.push_back(&loop);
  BatchOptions exact;
  exact.vector_exp = false;
  exact.vector_trig = false;
  SimulationOptions options;
  options.record_trace = false;
  const std::vector<SimulationResult> runs =
      BatchSimulator(exact).Simulate(pointers, x0, cases[0].solver, options);
  for (size_t k = 0; k < cases.size(); ++k) {
    const SimulationResult single = Simulate(loops[k], x0[k], cases[k].solver, options);
    SCOPED_TRACE(k);
    EXPECT_TRUE(SameBits(runs[k].series.u, single.series.u));
    EXPECT_TRUE(SameBits(runs[k].series.u_applied, single.series.u_applied));
    EXPECT_TRUE(SameBits(runs[k].series.s1, single.series.s1));
    EXPECT_EQ(runs[k].metrics.actuator->saturated_fraction,
              single.metrics.actuator->saturated_fraction);
  }
}

void ExpectCaseError(const json& j, const std::string& text) {
  try {
    io::CaseSpecFromJson(j);
    ADD_FAILURE() << "accepted; expected: " << text;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

TEST(Actuator, BadActuatorsNameTheirJsonPath) {
  json j = PaperJson(2);
  j["actuator"] = {{"saturation", {20, -20}}};
  ExpectCaseError(j, "case.actuator.saturation: [20, -20] must have lo < hi");
  j["actuator"] = {{"saturation", {5, 5}}};
  ExpectCaseError(j, "case.actuator.saturation: [5, 5] must have lo < hi");
  j["actuator"] = {{"saturation", {-20}}};
  ExpectCaseError(j, "case.actuator.saturation");
  j["actuator"] = {{"saturation", {-20, "x"}}};
  ExpectCaseError(j, "case.actuator.saturation[1]");
  j["actuator"] = json::object();
  ExpectCaseError(j, "case.actuator.saturation: is required");
  j["actuator"] = {{"saturation", {-20, 20}}, {"observer_input", "measured"}};
  ExpectCaseError(j, "case.actuator.observer_input: unknown value 'measured'");
  j["actuator"] = {{"saturation", {-20, 20}}, {"rate_limit", 5}};
  ExpectCaseError(j, "case.actuator.rate_limit: unknown key");
  j["actuator"] = 5;
  ExpectCaseError(j, "case.actuator");
}

}  // namespace
}  // namespace fotune::model
