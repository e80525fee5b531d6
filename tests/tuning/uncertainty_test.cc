// Per-parameter plant uncertainty (tuning/plant_draws.h through tuning/uncertainty.h): the old
// scalar form's pinned draws, the distributions' bounds and spread, the draw order, refusals.
#include "tuning/uncertainty.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/io/case_file.h"
#include "tests/source_path.h"
#include "tuning/objective.h"
#include "tuning/plant_draws.h"
#include "tuning/robust.h"
#include "util/seed.h"

namespace fotune::tuning {
namespace {

using fotune::test_support::Source;
using nlohmann::json;

const char* const kPaper = "studies/cases/paper_chua.json";
const char* const kChain = "studies/cases/chain_expression.json";

// ReadUncertainty of {"uncertainty": u} at "study.montecarlo", checked against `case_file`.
Uncertainty Read(const json& u, const std::string& case_file = kPaper) {
  const json parent = {{"uncertainty", u}};
  const Uncertainty out = ReadUncertainty(io::JsonReader(parent, "study.montecarlo"));
  CheckUncertaintyApplies(out, io::LoadCaseFile(Source(case_file)), "study.montecarlo.uncertainty");
  return out;
}

std::string ErrorOf(const json& u, const std::string& case_file = kPaper) {
  try {
    Read(u, case_file);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(accepted)";
}

// The draw `index` of seed 7 (the montecarlo trial seeds) of `base`, its description in *desc.
io::CaseSpec Draw(const io::CaseSpec& base, const Uncertainty& u, int index, json* desc) {
  return Perturb(base, u, util::SplitMix64Seed(7, index), *desc);
}

// The sample of trial 0 of a montecarlo study with seed 7 on paper_chua and this uncertainty,
// written by the binary built before plant_parameters existed (trials.jsonl): old files keep
// their draws byte for byte.
TEST(PlantUncertainty, ScalarFormKeepsItsPinnedDraws) {
  const Uncertainty u = Read({{"plant_parameters_pct", 10},
                              {"x0_abs", 0.2},
                              {"alpha", {0.95, 1.0}},
                              {"disturbance_amplitude_pct", 20}});
  json desc;
  Draw(io::LoadCaseFile(Source(kPaper)), u, 0, &desc);
  EXPECT_EQ(desc.dump(),
            R"({"alpha":0.9525135738619009,"disturbances":{"amplitude":[1.1368619219256615,)"
            R"(1.1325540276856785,1.0721235401424225],"frequency_rad_s":[1.0,0.5,2.0],)"
            R"("phase_rad":[0.0,0.0,0.0]},"plant_parameters":[1.3163041881326922,)"
            R"(9.93883668737108,1.0386124482005215,12.99636698207252],"reference":)"
            R"({"amplitude":1.0,"frequency_rad_s":2.0},"x0":[0.7799830207410531,)"
            R"(-1.9250766688062266,1.1163418878632265]})");
}

// pct on every parameter by name is the scalar form bit for bit; naming some parameters leaves
// the others nominal and moves none of the later draws (x0, alpha, the disturbances).
TEST(PlantUncertainty, NamedPctIsTheScalarFormAndOtherDrawsDoNotMove) {
  const json rest = {{"x0_abs", 0.2}, {"alpha", {0.95, 1.0}}, {"disturbance_amplitude_pct", 20}};
  json scalar = rest, named = rest, some = rest;
  scalar["plant_parameters_pct"] = 10;
  named["plant_parameters"] = {
      {"p0", {{"pct", 10}}}, {"p1", {{"pct", 10}}}, {"p2", {{"pct", 10}}}, {"p3", {{"pct", 10}}}};
  some["plant_parameters"] = {{"p1", {{"range", {9, 11}}}}, {"p3", {{"normal", {{"sd_pct", 5}}}}}};
  const io::CaseSpec nominal = io::LoadCaseFile(Source(kPaper));
  for (int i = 0; i < 8; ++i) {
    json a, b, c;
    Draw(nominal, Read(scalar), i, &a);
    Draw(nominal, Read(named), i, &b);
    const io::CaseSpec s = Draw(nominal, Read(some), i, &c);
    EXPECT_EQ(a.dump(), b.dump()) << i;
    for (const char* key : {"x0", "alpha", "disturbances", "reference"}) {
      EXPECT_EQ(a[key].dump(), c[key].dump()) << key << " " << i;
    }
    EXPECT_EQ(s.plant.parameters()[0], nominal.plant.parameters()[0]) << i;
    EXPECT_EQ(s.plant.parameters()[2], nominal.plant.parameters()[2]) << i;
    EXPECT_NE(s.plant.parameters()[1], nominal.plant.parameters()[1]) << i;
    EXPECT_NE(s.plant.parameters()[3], nominal.plant.parameters()[3]) << i;
    EXPECT_EQ(c["plant_parameters"][1].get<double>(), s.plant.parameters()[1]) << i;
  }
}

TEST(PlantUncertainty, TruncatedNormalQuantileIsTheInverseCdf) {
  EXPECT_NEAR(TruncatedNormalQuantile(0.0), -3.0, 1e-13);
  EXPECT_NEAR(TruncatedNormalQuantile(1.0), 3.0, 1e-13);
  EXPECT_GE(TruncatedNormalQuantile(0.0), -3.0);  // clamped: never beyond 3 sd
  EXPECT_LE(TruncatedNormalQuantile(1.0), 3.0);
  EXPECT_EQ(TruncatedNormalQuantile(0.5), 0.0);
  const auto phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  const double tail = phi(-3);
  for (const double q : {1e-6, 0.01, 0.1, 0.25, 0.4, 0.6, 0.75, 0.9, 0.99, 0.999999}) {
    const double z = TruncatedNormalQuantile(q);
    EXPECT_NEAR((phi(z) - tail) / (1 - 2 * tail), q, 1e-13) << q;
  }
  // Odd about 1/2, exactly where 1 - q is exact.
  for (const double q : {0.0, 1.0 / 1024, 1.0 / 64, 0.125, 0.25, 0.375}) {
    EXPECT_EQ(TruncatedNormalQuantile(1 - q), -TruncatedNormalQuantile(q)) << q;
    EXPECT_LT(TruncatedNormalQuantile(q), TruncatedNormalQuantile(q + 1.0 / 2048)) << q;
  }
}

// 20000 draws of p1 (nominal 10) with sd 5% (0.5): every draw within 3 sd, both tails reached,
// and mean and sd of z = (p1 - 10) / 0.5 those of the standard normal truncated at 3 sd:
// mean 0, sd sqrt(1 - 6 phi(3) / (2 Phi(3) - 1)) = 0.98658. Over n = 20000 the standard errors
// are 0.0070 (mean) and about 0.0045 (sd, ~sd / sqrt(2n)); the tolerances are 4 of them.
TEST(PlantUncertainty, NormalDrawIsTruncatedAtThreeSdWithTheRightSpread) {
  const Uncertainty u = Read({{"plant_parameters", {{"p1", {{"normal", {{"sd_pct", 5}}}}}}}});
  const int n = 20000;
  double sum = 0, sum2 = 0, lo = 0, hi = 0;
  const io::CaseSpec base = io::LoadCaseFile(Source(kPaper));
  for (int i = 0; i < n; ++i) {
    json desc;
    const double z =
        (Perturb(base, u, util::SplitMix64Seed(11, i), desc).plant.parameters()[1] - 10) / 0.5;
    ASSERT_LE(std::abs(z), 3.0 + 1e-12) << i;
    sum += z;
    sum2 += z * z;
    lo = std::min(lo, z);
    hi = std::max(hi, z);
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  const double phi3 = std::exp(-4.5) / std::sqrt(2 * M_PI);
  const double expected_sd = std::sqrt(1 - 6 * phi3 / (1 - std::erfc(3 / std::sqrt(2.0))));
  EXPECT_NEAR(expected_sd, 0.98658, 1e-5);
  EXPECT_NEAR(mean, 0, 0.028);
  EXPECT_NEAR(sd, expected_sd, 0.018);
  EXPECT_LT(lo, -2.8);  // P(|z| > 2.8) = 0.0024: about 24 draws in each tail
  EXPECT_GT(hi, 2.8);
}

// log_uniform [2, 50] on the expression plant's c: within bounds, log c uniform on
// [log 2, log 50] (mean (log 2 + log 50) / 2, quartiles at 2 * 25^(1/4) and 10); range [0.8, 1.3]
// on a likewise; b (not named) stays 0.5. 8000 draws: the quartile counts' standard error is
// sqrt(8000 * 0.25 * 0.75) = 39, the tolerance 4 of them.
TEST(PlantUncertainty, RangeAndLogUniformDrawsStayInBoundsAndSpreadUniformly) {
  const Uncertainty u = Read(
      {{"plant_parameters", {{"a", {{"range", {0.8, 1.3}}}}, {"c", {{"log_uniform", {2, 50}}}}}}},
      kChain);
  const int n = 8000;
  int below_q1 = 0, below_median = 0, a_below_mid = 0;
  const io::CaseSpec base = io::LoadCaseFile(Source(kChain));
  for (int i = 0; i < n; ++i) {
    json desc;
    const io::CaseSpec s = Draw(base, u, i, &desc);
    const double a = desc["plant_parameters"]["a"], b = desc["plant_parameters"]["b"],
                 c = desc["plant_parameters"]["c"];
    ASSERT_EQ(s.plant.parameters(), (std::vector<double>{a, b, c})) << i;
    ASSERT_TRUE(a >= 0.8 && a <= 1.3) << a;
    ASSERT_TRUE(c >= 2 && c <= 50) << c;
    ASSERT_EQ(b, 0.5);
    below_q1 += c < 2 * std::pow(25.0, 0.25);
    below_median += c < 10;
    a_below_mid += a < 1.05;
  }
  EXPECT_NEAR(below_q1, n / 4, 156);
  EXPECT_NEAR(below_median, n / 2, 179);  // sqrt(8000 / 4) = 45
  EXPECT_NEAR(a_below_mid, n / 2, 179);
}

// The widest finite bounds give finite draws within them (no overflow of hi - lo); u = -1 gives lo.
TEST(PlantUncertainty, ExtremeBoundsGiveFiniteDrawsWithinThem) {
  const ParameterDraw range{"p1", DrawKind::kRange, -1e308, 1e308};
  const ParameterDraw log{"p1", DrawKind::kLogUniform, 1e-300, 1e300};
  for (const double u : {-1.0, -0.5, 0.0, 0.5, 0.9999999999999999}) {
    for (const ParameterDraw& d : {range, log}) {
      const double v = DrawParameter(d, 10, u);
      EXPECT_TRUE(std::isfinite(v) && v >= d.a && v <= d.b) << u << " " << v;
    }
  }
  EXPECT_EQ(DrawParameter(range, 10, -1.0), -1e308);
  EXPECT_EQ(DrawParameter(log, 10, -1.0), 1e-300);
}

// Every bad entry is refused with its JSON path and what is allowed.
TEST(PlantUncertainty, BadEntriesAreRefusedWithTheirJsonPath) {
  const std::string at = "study.montecarlo.uncertainty.plant_parameters";
  struct Bad {
    json plant_parameters;
    std::string message;
    const char* case_file = kPaper;
  };
  const std::vector<Bad> bad = {
      {{{"p1", {{"range", {1.4, 1.0}}}}},
       at + ".p1.range: must be [lo, hi] with lo <= hi, got [1.4, 1]"},
      {{{"p1", {{"range", {1.0}}}}}, at + ".p1.range: has 1 entries, must have 2"},
      {{{"p1", {{"normal", {{"sd_pct", 0}}}}}}, at + ".p1.normal.sd_pct: must be > 0"},
      {{{"p1", {{"normal", {{"sd_pct", -2}}}}}}, at + ".p1.normal.sd_pct: must be > 0"},
      {{{"p1", {{"normal", {{"sd", 2}}}}}}, at + ".p1.normal.sd_pct: is required"},
      {{{"p1", {{"pct", -1}}}}, at + ".p1.pct: must be >= 0, got -1"},
      {{{"p1", {{"log_uniform", {0, 2}}}}},
       at + ".p1.log_uniform: must be [lo, hi] with 0 < lo <= hi, got [0, 2]"},
      {{{"p1", {{"log_uniform", {3, 2}}}}}, at + ".p1.log_uniform: must be [lo, hi] with 0 < lo"},
      {{{"p1", 10}}, at + ".p1: must be an object with one of pct, range, normal, log_uniform"},
      {{{"p1", {{"pct", 5}, {"range", {1, 2}}}}},
       at + ".p1: must have exactly one distribution (pct, range, normal, log_uniform), got pct, "
            "range"},
      {{{"p1", json::object()}}, at + ".p1: must have exactly one distribution"},
      {{{"p1", {{"beta", {1, 2}}}}},
       at + ".p1.beta: unknown key (allowed: log_uniform, normal, pct, range)"},
      {{{"p1", {{"pct", 5}, {"seed", 1}}}}, at + ".p1.seed: unknown key"},
      {json::object(), at + ": names no parameter"},
      {json::array({1}), at + ": must be an object of parameter names"},
      {{{"k3", {{"pct", 5}}}}, at + ".k3: unknown plant parameter (allowed: p0, p1, p2, p3)"},
      {{{"p0", {{"pct", 5}}}}, at + ".p0: unknown plant parameter (allowed: a, b, c)", kChain},
      {{{"p1", {{"pct", 0}}}}, at + ".p1.pct: 0 would change nothing"},
      {{{"p1", {{"range", {10, 10}}}}}, at + ".p1.range: [10, 10] would change nothing"},
  };
  for (const Bad& b : bad) {
    EXPECT_NE(ErrorOf({{"plant_parameters", b.plant_parameters}}, b.case_file).find(b.message),
              std::string::npos)
        << ErrorOf({{"plant_parameters", b.plant_parameters}}, b.case_file) << "\nwanted "
        << b.message;
  }
  EXPECT_NE(ErrorOf({{"plant_parameters_pct", 10}, {"plant_parameters", {{"p1", {{"pct", 5}}}}}})
                .find("study.montecarlo.uncertainty.plant_parameters: give either "
                      "plant_parameters_pct (every parameter alike) or plant_parameters"),
            std::string::npos);
  // A range [v, v] off the nominal value sets the parameter: accepted.
  EXPECT_EQ(ErrorOf({{"plant_parameters", {{"p1", {{"range", {11, 11}}}}}}}), "(accepted)");
}

// A relative draw of a parameter whose nominal value is 0 is refused (pct and normal).
TEST(PlantUncertainty, RelativeDrawOfAZeroParameterIsRefused) {
  io::CaseSpec base = io::LoadCaseFile(Source(kPaper));
  base.plant.SetParameters({10.0 / 7, 0, 1, 100.0 / 7});
  const std::string at = "objective.robust.uncertainty.plant_parameters.p1";
  for (const auto& [entry, message] : std::vector<std::pair<json, std::string>>{
           {{{"pct", 10}}, at + ".pct: 10 would change nothing: its nominal value is 0"},
           {{{"normal", {{"sd_pct", 5}}}},
            at + ".normal.sd_pct: 5 would change nothing: its nominal value is 0"}}) {
    const json parent = {{"uncertainty", {{"plant_parameters", {{"p1", entry}}}}}};
    const Uncertainty u = ReadUncertainty(io::JsonReader(parent, "objective.robust"));
    try {
      CheckUncertaintyApplies(u, base, "objective.robust.uncertainty");
      ADD_FAILURE() << "accepted " << entry.dump();
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  }
  const json parent = {{"uncertainty", {{"plant_parameters", {{"p1", {{"range", {-1, 1}}}}}}}}};
  EXPECT_NO_THROW(CheckUncertaintyApplies(
      ReadUncertainty(io::JsonReader(parent, "objective.robust")), base, "x"));
}

// A robust objective's definition (written to exported gain files and re-read by the pareto
// kind) gives plant_parameters back in the form read, without plant_parameters_pct.
TEST(PlantUncertainty, RobustObjectiveDefinitionRoundTrips) {
  const json j = {{"terms", {{{"metric", "ise"}}}},
                  {"robust",
                   {{"samples", 2},
                    {"uncertainty",
                     {{"plant_parameters",
                       {{"p0", {{"pct", 20}}},
                        {"p1", {{"range", {9, 11}}}},
                        {"p2", {{"normal", {{"sd_pct", 5}}}}},
                        {"p3", {{"log_uniform", {10, 20}}}}}}}}}}};
  const json once = Objective::FromJson(j).ToJson();
  EXPECT_FALSE(once["robust"]["uncertainty"].contains("plant_parameters_pct"));
  EXPECT_EQ(once["robust"]["uncertainty"]["plant_parameters"],
            j["robust"]["uncertainty"]["plant_parameters"]);
  EXPECT_EQ(Objective::FromJson(once).ToJson().dump(), once.dump());
  // The scalar form keeps its definition.
  const json scalar = Objective::FromJson({{"terms", {{{"metric", "ise"}}}},
                                           {"robust", {{"uncertainty", {{"x0_abs", 0.1}}}}}})
                          .ToJson();
  EXPECT_EQ(scalar["robust"]["uncertainty"]["plant_parameters_pct"], 0.0);
  EXPECT_FALSE(scalar["robust"]["uncertainty"].contains("plant_parameters"));
}

}  // namespace
}  // namespace fotune::tuning
