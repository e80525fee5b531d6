// A saturating actuator through the binary (FOTUNE_BINARY): simulate records the commanded and
// the applied input, a COBYLA tuning and a robust tuning run with the saturation in the loop, and
// the tuned set reproduces its cost under the same actuator.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "tests/cli/fotune_runner.h"

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing_cli::ReadFile;

class ActuatorCommandTest : public testing_cli::FotuneTest {
 protected:
  // The paper's case with "actuator": {"saturation": [-20, 20]}, written into tmp_.
  std::string SaturatedCase() const {
    json c = json::parse(ReadFile(source_ / "studies/cases/paper_chua.json"));
    c["actuator"] = {{"saturation", {-20, 20}}, {"observer_input", "applied"}};
    const fs::path path = tmp_ / "saturated.json";
    std::ofstream(path) << c.dump();
    return "--case '" + path.string() + "'";
  }
  std::string Gains() const {
    return "--gains '" + (source_ / "studies/gains/paper.json").string() + "'";
  }
  std::string Space() const {
    return "--space '" + (source_ / "studies/spaces/paper_core.json").string() + "'";
  }
};

TEST_F(ActuatorCommandTest, SimulateWritesTheAppliedInput) {
  ASSERT_EQ(Fotune("simulate " + SaturatedCase() + " " + Gains() + " --T 2 --out sim").code, 0);
  const json metrics = json::parse(ReadFile(tmp_ / "sim/metrics.json"));
  ASSERT_TRUE(metrics.contains("actuator"));
  EXPECT_EQ(metrics["actuator"]["max_abs_u_applied"].get<double>(), 20.0);
  EXPECT_GT(metrics["actuator"]["saturated_fraction"].get<double>(), 0.0);
  EXPECT_GT(metrics["max_abs_u"].get<double>(), 20.0);  // the commanded input
  const std::string trace = ReadFile(tmp_ / "sim/trace.csv");
  const std::string header = trace.substr(0, trace.find('\n'));
  EXPECT_EQ(header.substr(header.rfind(',') + 1), "u_applied");
}

TEST_F(ActuatorCommandTest, CobylaTunesWithTheSaturationInTheLoop) {
  ASSERT_EQ(Fotune("tune " + SaturatedCase() + " " + Gains() + " " + Space() +
                   " --optimizer nlopt:LN_COBYLA --conditions none --max-evals 12 --T 2 --out tune")
                .code,
            0)
      << ReadFile(tmp_ / "stderr.txt");
  const json best = json::parse(ReadFile(tmp_ / "tune/best_gains.json"));
  const double ise = best["provenance"]["objective"]["parts"]["ise"].get<double>();
  ASSERT_EQ(Fotune("simulate " + SaturatedCase() + " --gains '" +
                   (tmp_ / "tune/best_gains.json").string() + "' --T 2 --out again")
                .code,
            0);
  const json again = json::parse(ReadFile(tmp_ / "again/metrics.json"));
  EXPECT_NEAR(again["ise"].get<double>(), ise, 1e-9 * ise);
  EXPECT_LE(again["actuator"]["max_abs_u_applied"].get<double>(), 20.0);
}

TEST_F(ActuatorCommandTest, RobustTuningRunsEveryScenarioThroughTheActuator) {
  for (const char* simulation : {"single", "batch"}) {
    SCOPED_TRACE(simulation);
    const json objective = {{"terms", {{{"metric", "ise"}}}},
                            {"robust",
                             {{"samples", 4},
                              {"seed", 3},
                              {"simulation", simulation},
                              {"uncertainty", {{"plant_parameters_pct", 10}, {"x0_abs", 0.1}}}}}};
    std::ofstream(tmp_ / "robust.json") << objective.dump();
    const std::string out = std::string("robust_") + simulation;
    ASSERT_EQ(Fotune("tune " + SaturatedCase() + " " + Gains() + " " + Space() +
                     " --objective robust.json --optimizer nlopt:LN_COBYLA --conditions none "
                     "--max-evals 6 --T 2 --out " +
                     out)
                  .code,
              0)
        << ReadFile(tmp_ / "stderr.txt");
    const json best = json::parse(ReadFile(tmp_ / out / "best_gains.json"));
    EXPECT_EQ(best["provenance"]["robust"]["scenarios"].get<int>(), 5);
  }
}

}  // namespace
}  // namespace fotune
