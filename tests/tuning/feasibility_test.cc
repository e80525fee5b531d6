#include "tuning/feasibility.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <nlopt.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/io/gain_file.h"
#include "sim/model/gains.h"
#include "tuning/conditions.h"
#include "tuning/space.h"

namespace fotune::tuning {
namespace {

using nlohmann::json;

// A space over which ab_i stay at the paper's (positive) values: H < bound < 0 everywhere.
Space TestSpace() {
  return Space::FromJson(json::parse(R"({"parameters": [
      {"name": "observer_poles",
       "real": [{"lower": -40, "upper": -1, "scale": "log"}],
       "pairs": [{"re": {"lower": -40, "upper": -1, "scale": "log"},
                  "im": {"lower": 0, "upper": 20}}]},
      {"name": "eta", "lower": 1e-5, "upper": 0.1, "scale": "log"},
      {"name": "etab", "lower": 0.1, "upper": 10, "scale": "log"},
      {"name": "b01", "lower": 1, "upper": 100, "scale": "log"}]})"),
                         model::PaperGains());
}

FeasibilityOptions SmallOptions(const std::string& conditions) {
  FeasibilityOptions o;
  o.conditions = ParseConditionList(conditions, 3);
  o.max_evaluations = 3000;
  return o;
}

TEST(ParseConditionList, Names) {
  EXPECT_EQ(ParseConditionList("all", 3),
            (std::vector<std::string>{"H", "ab1", "ab2", "ab3", "bb1", "bb2", "bb3"}));
  EXPECT_EQ(ParseConditionList("ab,bb", 3),
            (std::vector<std::string>{"ab1", "ab2", "ab3", "bb1", "bb2", "bb3"}));
  EXPECT_EQ(ParseConditionList(" bb3 , h,ab1,ab1", 3),
            (std::vector<std::string>{"H", "ab1", "bb3"}));
  EXPECT_EQ(ParseConditionList("ab", 2), (std::vector<std::string>{"ab1", "ab2"}));
  // Each bad list, its order, and the part of the message that names the bad entry.
  struct Bad {
    const char* list;
    int n;
    const char* message_part;
  };
  for (const Bad& bad :
       {Bad{"ab7", 3, "unknown condition 'ab7'"}, Bad{"", 3, "empty item in ''"},
        Bad{"ab,,bb", 3, "empty item in 'ab,,bb'"}, Bad{"xyz", 3, "unknown condition 'xyz'"},
        Bad{"ab0", 3, "unknown condition 'ab0'"}, Bad{"HH", 3, "unknown condition 'HH'"},
        Bad{"ab,ab7", 3, "unknown condition 'ab7'"},
        Bad{"bb1, bb9 ,H", 3, "unknown condition 'bb9'"},
        Bad{"ab3", 2, "unknown condition 'ab3'"}}) {
    try {
      ParseConditionList(bad.list, bad.n);
      ADD_FAILURE() << "accepted '" << bad.list << "' for n = " << bad.n;
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_TRUE(what.starts_with("--conditions: ")) << what;
      EXPECT_NE(what.find(bad.message_part), std::string::npos) << "'" << bad.list << "': " << what;
    }
  }
}

TEST(ProvablyInfeasible, NeedsHAndTheFirstAbs) {
  EXPECT_TRUE(ProvablyInfeasible(ParseConditionList("all", 3), 3));
  EXPECT_TRUE(ProvablyInfeasible(ParseConditionList("H,ab1,ab2", 3), 3));
  EXPECT_FALSE(ProvablyInfeasible(ParseConditionList("H,ab1", 3), 3));
  EXPECT_FALSE(ProvablyInfeasible(ParseConditionList("ab,bb", 3), 3));
  EXPECT_FALSE(ProvablyInfeasible(ParseConditionList("H", 3), 3));
}

TEST(NormalisedMargins, PaperGains) {
  const model::GainSet g = model::PaperGains();
  const ConditionReport rep = CheckConditions(g);
  const std::vector<NormalisedMargin> m = NormalisedMargins(rep, g);
  ASSERT_EQ(m.size(), 7u);
  const auto margins = rep.Margins();
  for (size_t k = 0; k < m.size(); ++k) {
    EXPECT_EQ(m[k].name, margins[k].first);
    EXPECT_EQ(m[k].raw, margins[k].second);
    EXPECT_GT(m[k].normalised, -1.0);
    EXPECT_LT(m[k].normalised, 1.0);
    EXPECT_EQ(m[k].normalised > 0.0, m[k].raw > 0.0) << m[k].name;
  }
  // m / (2 G - m) with G = lambda_min(Q) = 1 for H, a_1 = 1 for ab1, etab/(2 eta) = 500 for bb1.
  EXPECT_NEAR(m[0].normalised, rep.H / (2.0 - rep.H), 1e-15);
  EXPECT_NEAR(m[1].normalised, rep.ab[0] / (2.0 - rep.ab[0]), 1e-15);
  EXPECT_NEAR(m[4].normalised, rep.bb[0] / (1000.0 - rep.bb[0]), 1e-15);
  // ab1 = 1 - (1/40 + 1/6 + 1/20 + 1/6) - 1/2 = 0.091666...
  EXPECT_NEAR(m[1].raw, 0.0916666666666667, 1e-14);
}

TEST(FeasibilityScore, SmallestChosenMarginAndNonHurwitzPenalty) {
  model::GainSet g = model::PaperGains();
  const ConditionReport rep = CheckConditions(g);
  const std::vector<NormalisedMargin> m = NormalisedMargins(rep, g);
  EXPECT_EQ(FeasibilityScore(rep, g, {"ab2", "ab3"}), std::min(m[2].normalised, m[3].normalised));
  EXPECT_EQ(FeasibilityScore(rep, g, ParseConditionList("all", 3)), m[0].normalised);
  EXPECT_THROW(FeasibilityScore(rep, g, {"ab9"}), std::invalid_argument);

  g.r = {-1.0, 1.0, 1.0};  // not Hurwitz
  const double a = FeasibilityScore(CheckConditions(g), g, {"ab1"});
  g.r = {-10.0, 1.0, 1.0};  // further from the Hurwitz region
  const double b = FeasibilityScore(CheckConditions(g), g, {"ab1"});
  EXPECT_LE(a, -2.0);
  EXPECT_TRUE(std::isfinite(b));
  EXPECT_LT(b, a);
}

// An exception type NLopt knows nothing about.
struct ObjectiveError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

TEST(OptimizeGuarded, AnExceptionInTheObjectiveSurfacesUnchanged) {
  for (const nlopt::algorithm alg : {nlopt::LN_SBPLX, nlopt::GN_ISRES, nlopt::LN_COBYLA}) {
    nlopt::opt opt(alg, 2);
    opt.set_lower_bounds({-1.0, -1.0});
    opt.set_upper_bounds({1.0, 1.0});
    opt.set_maxeval(200);
    int calls = 0, calls_after_throw = 0;
    const ScalarFunction f = [&](const std::vector<double>& x) -> double {
      ++calls;
      if (calls > 5) ++calls_after_throw;
      if (calls == 5) throw ObjectiveError("objective broke at call 5");
      return -(x[0] * x[0] + x[1] * x[1]);
    };
    try {
      OptimizeGuarded(opt, f, true, {0.5, 0.5});
      ADD_FAILURE() << "no exception";
    } catch (const ObjectiveError& e) {
      EXPECT_STREQ(e.what(), "objective broke at call 5");
    } catch (const std::exception& e) {
      ADD_FAILURE() << "wrong exception: " << e.what();
    }
    EXPECT_EQ(calls_after_throw, 0) << "the objective was called after it threw";
  }
}

TEST(OptimizeGuarded, InvalidArgumentKeepsItsMessage) {
  // NLopt's own wrapper turns std::invalid_argument into "nlopt invalid argument".
  nlopt::opt opt(nlopt::LN_SBPLX, 1);
  opt.set_lower_bounds({-1.0});
  opt.set_upper_bounds({1.0});
  opt.set_maxeval(50);
  const ScalarFunction f = [](const std::vector<double>&) -> double {
    throw std::invalid_argument("gains.c[0]: must be > 0");
  };
  try {
    OptimizeGuarded(opt, f, false, {0.0});
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "gains.c[0]: must be > 0");
  }
}

TEST(OptimizeGuarded, AnExceptionInAConstraintSurfacesUnchanged) {
  nlopt::opt opt(nlopt::LN_COBYLA, 2);
  opt.set_lower_bounds({-1.0, -1.0});
  opt.set_upper_bounds({1.0, 1.0});
  opt.set_maxeval(200);
  int calls = 0;
  const ScalarFunction f = [](const std::vector<double>& x) { return x[0] + x[1]; };
  const ScalarFunction c = [&](const std::vector<double>& x) -> double {
    if (++calls == 4) throw ObjectiveError("constraint broke");
    return x[0] * x[0] + x[1] * x[1] - 0.25;
  };
  EXPECT_THROW(
      {
        try {
          OptimizeGuarded(opt, f, false, {0.1, 0.1}, {c});
        } catch (const ObjectiveError& e) {
          EXPECT_STREQ(e.what(), "constraint broke");
          throw;
        }
      },
      ObjectiveError);
}

TEST(OptimizeGuarded, TracksTheBestPointItself) {
  // Nelder-Mead on a 1-D quadratic; compare with the best value the objective itself saw.
  nlopt::opt opt(nlopt::LN_NELDERMEAD, 1);
  opt.set_lower_bounds({-3.0});
  opt.set_upper_bounds({3.0});
  opt.set_maxeval(40);
  double best_seen = std::numeric_limits<double>::infinity();
  int calls = 0;
  const ScalarFunction f = [&](const std::vector<double>& x) {
    ++calls;
    const double v = (x[0] - 1.0) * (x[0] - 1.0);
    best_seen = std::min(best_seen, v);
    return v;
  };
  const GuardedResult r = OptimizeGuarded(opt, f, false, {-2.0});
  EXPECT_EQ(r.value, best_seen);
  EXPECT_EQ(r.evaluations, calls);
  EXPECT_NEAR(r.x[0], 1.0, 1e-3);
  EXPECT_TRUE(r.feasible);

  // COBYLA with a constraint: the best feasible point (x <= 0.5 for max x) is reported.
  nlopt::opt cob(nlopt::LN_COBYLA, 1);
  cob.set_lower_bounds({-3.0});
  cob.set_upper_bounds({3.0});
  cob.set_maxeval(100);
  const GuardedResult c = OptimizeGuarded(
      cob, [](const std::vector<double>& x) { return x[0]; }, true, {0.0},
      {[](const std::vector<double>& x) { return x[0] - 0.5; }}, 1e-9);
  EXPECT_TRUE(c.feasible);
  EXPECT_LE(c.x[0], 0.5 + 1e-9);
  EXPECT_NEAR(c.x[0], 0.5, 1e-4);
}

TEST(OptimizeGuarded, RejectsGradientAlgorithms) {
  nlopt::opt opt(nlopt::LD_MMA, 1);
  EXPECT_THROW(OptimizeGuarded(opt, [](const std::vector<double>&) { return 0.0; }, true, {0.0}),
               std::invalid_argument);
}

TEST(FeasibilityOptions, Validate) {
  FeasibilityOptions o = SmallOptions("ab");
  EXPECT_TRUE(o.Validate().empty());
  o.global_algorithm = "LN_SBPLX";
  o.local_algorithm = "GN_ISRES";
  o.max_evaluations = 3;
  o.local_fraction = 1.0;
  const std::string v = o.Validate().Lines();
  for (const char* want : {"global_algorithm: 'LN_SBPLX'", "local_algorithm: 'GN_ISRES'",
                           "max_evaluations: 3", "local_fraction: 1"}) {
    EXPECT_NE(v.find(want), std::string::npos) << want << " in\n" << v;
  }
  EXPECT_THROW(SearchFeasibility(TestSpace(), o), std::invalid_argument);
  FeasibilityOptions none;
  EXPECT_NE(none.Validate().Lines().find("conditions"), std::string::npos);
}

TEST(SearchFeasibility, AllConditionsEndInfeasibleBelowTheBound) {
  const FeasibilityResult r = SearchFeasibility(TestSpace(), SmallOptions("all"));
  EXPECT_EQ(r.verdict(), "infeasible");
  EXPECT_FALSE(r.feasible);
  EXPECT_TRUE(r.proved_infeasible);
  EXPECT_TRUE(r.report.hurwitz);
  EXPECT_TRUE(r.report.BoundApplies());
  EXPECT_LT(r.report.H, 0.0);
  EXPECT_LE(r.report.H, r.report.H_upper_bound);
  // Better than the paper's own gains, and the local phase never loses ground.
  EXPECT_GT(r.objective, r.base_objective);
  EXPECT_GE(r.local.best, r.global.best);
  EXPECT_EQ(r.evaluations, r.global.evaluations + r.local.evaluations);
  EXPECT_LE(r.evaluations, 3000);
  EXPECT_GT(r.global.evaluations, 0);
  EXPECT_NE(r.BriefReport().find("infeasible (proved"), std::string::npos) << r.BriefReport();
  EXPECT_NE(r.FullReport().find("Verdict: infeasible"), std::string::npos);
  const json j = r.ToJson();
  EXPECT_EQ(j["verdict"], "infeasible");
  EXPECT_TRUE(j["margins"]["H"]["chosen"].get<bool>());
  EXPECT_FALSE(j["margins"]["H"]["holds"].get<bool>());
  EXPECT_LT(j["check"]["H"].get<double>(), 0.0);
}

TEST(SearchFeasibility, AbBbIsFeasibleAndTheGainFileRechecks) {
  const FeasibilityResult r = SearchFeasibility(TestSpace(), SmallOptions("ab,bb"));
  EXPECT_EQ(r.verdict(), "feasible") << r.FullReport();
  EXPECT_FALSE(r.proved_infeasible);
  EXPECT_GT(r.objective, 0.0);
  // Through the gain-file format and back, the conditions still hold.
  const model::GainSet g = io::GainSetFromJson(json::parse(io::GainSetToJson(r.gains).dump()));
  const ConditionReport rep = CheckConditions(g);
  for (double v : rep.ab) EXPECT_GT(v, 0.0);
  for (double v : rep.bb) EXPECT_GT(v, 0.0);
  EXPECT_LT(rep.H, 0.0);  // not chosen, and impossible anyway
}

TEST(SearchFeasibility, DeterministicForASeed) {
  FeasibilityOptions o = SmallOptions("all");
  o.max_evaluations = 1500;
  const FeasibilityResult a = SearchFeasibility(TestSpace(), o);
  const FeasibilityResult b = SearchFeasibility(TestSpace(), o);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.objective, b.objective);
  o.seed = 2;
  const FeasibilityResult c = SearchFeasibility(TestSpace(), o);
  EXPECT_NE(a.x, c.x);
}

TEST(SearchFeasibility, NonHurwitzPointsArePushedBack) {
  // r free on a box that is mostly not Hurwitz: the search still ends at a Hurwitz point.
  const Space space = Space::FromJson(json::parse(R"({"parameters": [
      {"name": "r", "lower": -50, "upper": 2}]})"),
                                      model::PaperGains());
  FeasibilityOptions o = SmallOptions("ab");
  o.max_evaluations = 2000;
  const FeasibilityResult r = SearchFeasibility(space, o);
  EXPECT_TRUE(r.report.hurwitz);
  EXPECT_TRUE(r.feasible);
}

}  // namespace
}  // namespace fotune::tuning
