// A limit's "tol": within it the evaluation is feasible and the optimiser's constraint holds,
// while the margin keeps its sign (the overshoot is still printed).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tests/source_path.h"
#include "tuning/export.h"
#include "tuning/nsga2.h"
#include "tuning/objective.h"
#include "tuning/problem.h"

namespace fotune::tuning {
namespace {

using fotune::test_support::Source;

struct Fixture {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  model::GainSet base = io::LoadGainFile(Source("studies/gains/paper.json"));
  Fixture() { spec.solver.final_time_s = 1.0; }
  Space space() const {
    return Space::FromJson(nlohmann::json::parse(R"({"parameters": [
        {"name": "c", "lower": 0.5, "upper": 20, "scale": "log"}]})"),
                           base);
  }
  Evaluation Evaluate(const std::string& limits, ConstraintMode mode = ConstraintMode::kHard) {
    const Objective objective = Objective::FromJson(
        nlohmann::json::parse(R"({"terms": [{"metric": "ise"}], "limits": )" + limits + "}"));
    ConstraintOptions constraints;
    constraints.mode = mode;
    const TuningProblem problem(spec, space(), objective, constraints);
    TuningProblem::Workspace w;
    return problem.Evaluate(space().FromGains(base), w);
  }
};

TEST(LimitTolerance, WithinTolIsFeasibleAndTheMarginKeepsItsSign) {
  Fixture f;
  const Evaluation free = f.Evaluate(R"([{"metric": "max_abs_u", "max": 1e6}])");
  double u = 0.0;
  for (const auto& [name, v] : free.metrics) {
    if (name == "max_abs_u") u = v;
  }
  ASSERT_GT(u, 1.0);
  // The bound 0.01 below the run's max|u|: infeasible as it is, feasible with tol 0.02.
  const std::string bound = std::to_string(u - 0.01);
  const Evaluation strict = f.Evaluate(R"([{"metric": "max_abs_u", "max": )" + bound + "}]");
  const Evaluation tolerant =
      f.Evaluate(R"([{"metric": "max_abs_u", "max": )" + bound + R"(, "tol": 0.02}])");
  EXPECT_FALSE(strict.feasible);
  EXPECT_TRUE(strict.margin_tolerances.empty());
  EXPECT_TRUE(tolerant.feasible);
  ASSERT_EQ(tolerant.margins.size(), 1u);
  EXPECT_LT(tolerant.margins[0].second, 0.0);                       // the overshoot, still shown
  EXPECT_EQ(tolerant.margins[0].second, strict.margins[0].second);  // the same margin
  EXPECT_DOUBLE_EQ(tolerant.margin_tolerances[0], 0.02 / std::stod(bound));
  ASSERT_EQ(tolerant.constraints.size(), 1u);
  EXPECT_LE(tolerant.constraints[0], 0.0);  // the optimiser's c = -(margin + tol/bound)
  EXPECT_GT(strict.constraints[0], 0.0);
  // A tol too small does not save it.
  EXPECT_FALSE(
      f.Evaluate(R"([{"metric": "max_abs_u", "max": )" + bound + R"(, "tol": 0.005}])").feasible);
  // Penalty mode: no penalty within tol.
  const Evaluation penalty =
      f.Evaluate(R"([{"metric": "max_abs_u", "max": )" + bound + R"(, "tol": 0.02}])",
                 ConstraintMode::kPenalty);
  EXPECT_EQ(penalty.cost, penalty.objective);
  // The tolerances travel with an evaluation (MPI answers, journals).
  const Evaluation back = EvaluationFromJson(EvaluationToJson(tolerant));
  EXPECT_EQ(back.margin_tolerances, tolerant.margin_tolerances);
  EXPECT_TRUE(back.Holds(0));
  EXPECT_FALSE(EvaluationToJson(strict).contains("margin_tolerances"));  // bytes kept without tol
}

TEST(LimitTolerance, IsReadRoundTripsAndBadValuesNameTheirPath) {
  const Objective o = Objective::FromJson(nlohmann::json::parse(
      R"({"terms": [{"metric": "ise"}], "limits": [{"metric": "tv_u", "max": 3000, "tol": 5}]})"));
  ASSERT_EQ(o.limits().size(), 1u);
  EXPECT_EQ(o.limits()[0].tol, 5.0);
  EXPECT_EQ(Objective::FromJson(o.ToJson()).limits()[0].tol, 5.0);
  try {
    Objective::FromJson(nlohmann::json::parse(
        R"({"terms": [{"metric": "ise"}], "limits": [{"metric": "tv_u", "max": 3000, "tol": -1}]})"));
    FAIL() << "a negative tol was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("limits[0].tol: -1 must be finite and >= 0"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace fotune::tuning
