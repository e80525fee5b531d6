// `fotune study` on a pareto study through the binary: bad input exits 2 and writes nothing;
// every exported front/point_K.json, re-simulated with `fotune simulate --gains`, reproduces its
// row of pareto.csv exactly.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/cli/fotune_runner.h"

namespace fotune::testing_cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class ParetoCommand : public FotuneTest {
 protected:
  // The paper's case with T = 1 s (in the case file: simulate must run the same case).
  json Study() {
    json c = json::parse(ReadFile(source_ / "studies/cases/paper_chua.json"));
    c["horizon_s"] = 1.0;
    std::ofstream(tmp_ / "case.json") << c.dump(2);
    return {{"name", "pareto_cli"},
            {"kind", "pareto"},
            {"seed", 5},
            {"case", "case.json"},
            {"gains", (source_ / "studies/gains/paper.json").string()},
            {"space", (source_ / "studies/spaces/paper_core.json").string()},
            {"pareto",
             {{"objectives", {"ise", "max_abs_u"}},
              {"method", "nsga2"},
              {"conditions", "ab,bb"},
              {"nsga2", {{"population", 16}, {"generations", 3}}}}}};
  }
  void Write(const json& j) { std::ofstream(tmp_ / "study.json") << j.dump(2); }
};

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream s(line);
  for (std::string cell; std::getline(s, cell, ',');) cells.push_back(cell);
  return cells;
}

TEST_F(ParetoCommand, BadInputExitsTwoAndWritesNothing) {
  json j = Study();
  j["pareto"]["objectives"] = {"ise", "no_such_metric"};
  Write(j);
  Outcome r = Fotune("study study.json --out out");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("study.pareto.objectives[1]"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "out"));
  j = Study();
  j["pareto"]["limits"] = {{"max_abs_u", 85}};
  Write(j);
  r = Fotune("study study.json --out out");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("study.pareto.limits[0]: a limit on 'max_abs_u'"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "out"));
  j = Study();
  j["pareto"]["simulation"] = "batched";
  Write(j);
  r = Fotune("study study.json --out out");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("study.pareto.simulation: unknown value 'batched' (valid: single, batch)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "out"));
}

TEST_F(ParetoCommand, ResimulatingAnExportedPointReproducesItsRow) {
  Write(Study());
  const Outcome run = Fotune("study study.json --out out --threads 2 --quiet");
  ASSERT_EQ(run.code, 0) << run.out << run.err;
  std::stringstream csv(ReadFile(tmp_ / "out" / "pareto.csv"));
  std::string header, row;
  std::getline(csv, header);
  const std::vector<std::string> names = Split(header);
  int rows = 0;
  while (std::getline(csv, row)) {
    const std::vector<std::string> cells = Split(row);
    ASSERT_EQ(cells.size(), names.size());
    const std::string point = "out/front/point_" + cells[0] + ".json";
    ASSERT_TRUE(fs::exists(tmp_ / point)) << point;
    const json gains = json::parse(ReadFile(tmp_ / point));
    EXPECT_TRUE(gains["provenance"].contains("step_check"));
    EXPECT_EQ(gains["provenance"]["verdict"].get<std::string>().rfind("feasible", 0), 0u);
    const Outcome sim =
        Fotune("simulate --case case.json --gains " + point + " --out sim" + cells[0]);
    ASSERT_EQ(sim.code, 0) << sim.err;
    const json metrics = json::parse(ReadFile(tmp_ / ("sim" + cells[0]) / "metrics.json"));
    int compared = 0;
    for (size_t k = 2; k < names.size(); ++k) {
      if (!metrics.contains(names[k]) || names[k].rfind("margin.", 0) == 0) continue;
      EXPECT_EQ(std::stod(cells[k]), metrics[names[k]].get<double>())
          << names[k] << " of point " << cells[0];
      ++compared;
    }
    EXPECT_GE(compared, 15);
    ++rows;
  }
  EXPECT_GT(rows, 0) << "the front is empty: " << run.out;
}

}  // namespace
}  // namespace fotune::testing_cli
