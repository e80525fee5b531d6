// `fotune simulate` and `fotune tune` on a multi-order case ("alpha": one order per plant state).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "tests/cli/fotune_runner.h"

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class MultiOrderCommandTest : public testing_cli::FotuneTest {
 protected:
  // The paper's case with `alpha`, written into tmp_; its --case argument.
  std::string CaseWith(const json& alpha) const {
    json c = json::parse(testing_cli::ReadFile(source_ / "studies/cases/paper_chua.json"));
    c["alpha"] = alpha;
    std::ofstream(tmp_ / "case.json") << c.dump();
    return "--case " + testing_cli::Quote(tmp_ / "case.json");
  }
  std::string Gains() const {
    return "--gains " + testing_cli::Quote(source_ / "studies/gains/paper.json");
  }
};

TEST_F(MultiOrderCommandTest, SimulateRunsAMultiOrderCase) {
  const fs::path out = tmp_ / "run";
  const testing_cli::Outcome r = Fotune("simulate " + CaseWith({0.97, 0.95, 0.9}) + " " + Gains() +
                                        " --T 1 --no-trace --out " + testing_cli::Quote(out));
  ASSERT_EQ(r.code, 0) << r.err;
  const json metrics = json::parse(testing_cli::ReadFile(out / "metrics.json"));
  EXPECT_EQ(metrics["status"], "ok");
  const fs::path free = tmp_ / "free";
  const testing_cli::Outcome f = Fotune("simulate " + CaseWith({0.97, 0.95, 0.9}) +
                                        " --free --T 1 --out " + testing_cli::Quote(free));
  ASSERT_EQ(f.code, 0) << f.err;
}

// Bad lists: exit 2 naming the JSON path, nothing written.
TEST_F(MultiOrderCommandTest, SimulateRefusesBadListsNamingThePath) {
  const fs::path out = tmp_ / "run";
  for (const auto& [alpha, message] : std::vector<std::pair<json, std::string>>{
           {{0.97, 0.95, 1.2}, "case.alpha[2]: 1.2 is outside the allowed range (0, 1]"},
           {{0.97, 0.95}, "case.alpha: has 2 entries"},
           {{0.97, "a", 0.9}, "case.alpha[1]: must be a finite number"}}) {
    const testing_cli::Outcome r = Fotune("simulate " + CaseWith(alpha) + " " + Gains() +
                                          " --T 1 --out " + testing_cli::Quote(out));
    EXPECT_EQ(r.code, 2) << alpha.dump();
    EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out)) << alpha.dump();
  }
}

// Tuning runs a multi-order case (one point at a time) and its gain file records the orders;
// a one-order case's provenance has no alpha (its bytes are unchanged).
TEST_F(MultiOrderCommandTest, TuneRecordsTheOrdersInTheProvenance) {
  const std::string space =
      " --space " + testing_cli::Quote(source_ / "studies/spaces/paper_core.json");
  for (const json& alpha : {json{0.97, 0.95, 0.9}, json(0.97)}) {
    const fs::path out = tmp_ / (alpha.is_array() ? "multi" : "one");
    const testing_cli::Outcome r = Fotune("tune " + CaseWith(alpha) + " " + Gains() + space +
                                          " --T 1 --max-evals 4 --out " + testing_cli::Quote(out));
    ASSERT_EQ(r.code, 0) << r.err;
    const json gains = json::parse(testing_cli::ReadFile(out / "best_gains.json"));
    const json& c = gains["provenance"]["case"];
    if (alpha.is_array()) {
      EXPECT_EQ(c["alpha"], alpha);
    } else {
      EXPECT_FALSE(c.contains("alpha")) << c.dump();
    }
  }
}

// `fotune verify --alphas`: each component's order at T is its own order's relaxation rate.
TEST_F(MultiOrderCommandTest, VerifyPrintsTheOrderOfEachComponent) {
  const testing_cli::Outcome r = Fotune(
      "verify --alphas 0.5,0.8 --T 1 --h 0.001953125 --refine 1 --method pece --history soe");
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream lines(r.out);
  std::string line, last;
  while (std::getline(lines, line)) {
    if (line.find("0.000976562") != std::string::npos) last = line;
  }
  std::istringstream row(last);
  double h = 0, e1 = 0, o1 = 0, e2 = 0, o2 = 0;
  ASSERT_TRUE(row >> h >> e1 >> o1 >> e2 >> o2) << r.out;
  EXPECT_NEAR(o1, 1.5, 0.15) << r.out;
  EXPECT_NEAR(o2, 1.8, 0.15) << r.out;
  const testing_cli::Outcome bad = Fotune("verify --alphas 0.5,1.2");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--alphas[1]: 1.2 is outside the allowed range (0, 1]"), std::string::npos)
      << bad.err;
}

// A robust objective's alpha draw has no one alpha to change on a multi-order case: refused.
TEST_F(MultiOrderCommandTest, TuneRefusesAnAlphaDrawOnAMultiOrderCase) {
  std::ofstream(tmp_ / "objective.json")
      << R"({"terms": [{"metric": "ise"}], "robust": {"uncertainty": {"alpha": [0.9, 1.0]}}})";
  const fs::path out = tmp_ / "tune";
  const testing_cli::Outcome r =
      Fotune("tune " + CaseWith({0.97, 0.95, 0.9}) + " " + Gains() + " --space " +
             testing_cli::Quote(source_ / "studies/spaces/paper_core.json") + " --objective " +
             testing_cli::Quote(tmp_ / "objective.json") + " --T 1 --max-evals 3 --out " +
             testing_cli::Quote(out));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("objective.robust.uncertainty.alpha: a multi-order case"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace fotune
