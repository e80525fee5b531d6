// Per-parameter plant uncertainty through the built `fotune study` (FOTUNE_BINARY): a Monte Carlo
// study draws each named parameter within its distribution and leaves the others nominal
// (trials.csv), and bad entries exit 2 naming their JSON path with nothing written.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/cli/fotune_runner.h"

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing_cli::Outcome;
using testing_cli::Quote;
using testing_cli::ReadFile;

class UncertaintyCommandTest : public testing_cli::FotuneTest {
 protected:
  // A montecarlo study of `samples` trials over 0.3 s on `case_file` with this uncertainty,
  // written to tmp_/<name>.json; returns its quoted path.
  std::string WriteStudy(const std::string& name, const std::string& case_file,
                         const json& uncertainty, int samples = 12) const {
    const json study = {
        {"name", name},
        {"kind", "montecarlo"},
        {"seed", 21},
        {"case", (source_ / case_file).string()},
        {"gains", (source_ / "studies/gains/paper.json").string()},
        {"horizon_s", 0.3},
        {"montecarlo",
         {{"samples", samples}, {"uncertainty", uncertainty}, {"pass", {{"max_abs_u", 1e9}}}}}};
    std::ofstream(tmp_ / (name + ".json")) << study.dump(2);
    return Quote(tmp_ / (name + ".json"));
  }
  Outcome Study(const std::string& file, const std::string& out) const {
    return Fotune("study " + file + " --quiet --no-plot --threads 2 --out " + out);
  }
  // The sample.plant_parameters* and sample.x0* columns of trials.csv by header name.
  static std::map<std::string, std::vector<double>> Columns(const std::string& csv) {
    std::istringstream rows(csv);
    std::vector<std::string> header;
    std::map<std::string, std::vector<double>> out;
    for (std::string line; std::getline(rows, line);) {
      std::vector<std::string> cells;
      std::istringstream in(line);
      for (std::string cell; std::getline(in, cell, ',');) cells.push_back(cell);
      if (header.empty()) {
        header = cells;
        continue;
      }
      for (size_t c = 0; c < cells.size() && c < header.size(); ++c) {
        const std::string& h = header[c];
        if (h.starts_with("sample.plant_parameters") || h.starts_with("sample.x0")) {
          out[h].push_back(std::stod(cells[c]));
        }
      }
    }
    return out;
  }
};

// The expression plant: a uniform on [0.8, 1.3], c log-uniform on [1.5, 3]; b not named stays
// 0.5 in every row; the draws differ between rows.
TEST_F(UncertaintyCommandTest, MonteCarloDrawsNamedParametersWithinTheirRanges) {
  const json uncertainty = {
      {"plant_parameters", {{"a", {{"range", {0.8, 1.3}}}}, {"c", {{"log_uniform", {1.5, 3}}}}}}};
  const Outcome r =
      Study(WriteStudy("chain", "studies/cases/chain_expression.json", uncertainty), "chain");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const auto columns = Columns(ReadFile(tmp_ / "chain/trials.csv"));
  const auto& a = columns.at("sample.plant_parameters.a");
  const auto& b = columns.at("sample.plant_parameters.b");
  const auto& c = columns.at("sample.plant_parameters.c");
  ASSERT_EQ(a.size(), 12u);
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_TRUE(a[k] >= 0.8 && a[k] <= 1.3) << k << " " << a[k];
    EXPECT_TRUE(c[k] >= 1.5 && c[k] <= 3) << k << " " << c[k];
    EXPECT_EQ(b[k], 0.5) << k;
  }
  EXPECT_NE(*std::min_element(a.begin(), a.end()), *std::max_element(a.begin(), a.end()));
  EXPECT_NE(*std::min_element(c.begin(), c.end()), *std::max_element(c.begin(), c.end()));
  // The x0 draws are those of the same study without plant_parameters.
  const Outcome plain =
      Study(WriteStudy("plain", "studies/cases/chain_expression.json", {{"x0_abs", 0.1}}), "plain");
  json with_x0 = uncertainty;
  with_x0["x0_abs"] = 0.1;
  const Outcome both =
      Study(WriteStudy("both", "studies/cases/chain_expression.json", with_x0), "both");
  ASSERT_EQ(plain.code, 0) << plain.err;
  ASSERT_EQ(both.code, 0) << both.err;
  const auto plain_columns = Columns(ReadFile(tmp_ / "plain/trials.csv"));
  const auto both_columns = Columns(ReadFile(tmp_ / "both/trials.csv"));
  EXPECT_EQ(plain_columns.at("sample.x0[0]"), both_columns.at("sample.x0[0]"));
  EXPECT_EQ(both_columns.at("sample.plant_parameters.a"), a);
}

// The built-in plant names its coefficients p0..p3: p1 normal (10, sd 0.5) within 3 sd, p0, p2
// and p3 nominal.
TEST_F(UncertaintyCommandTest, BuiltInPlantCoefficientsAreNamedP0ToP3) {
  const Outcome r =
      Study(WriteStudy("paper", "studies/cases/paper_chua.json",
                       {{"plant_parameters", {{"p1", {{"normal", {{"sd_pct", 5}}}}}}}}),
            "paper");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const auto columns = Columns(ReadFile(tmp_ / "paper/trials.csv"));
  const auto& p1 = columns.at("sample.plant_parameters[1]");
  for (size_t k = 0; k < p1.size(); ++k) {
    EXPECT_LE(std::abs(p1[k] - 10), 1.5 + 1e-12) << k;
    EXPECT_NE(p1[k], 10) << k;
    EXPECT_EQ(columns.at("sample.plant_parameters[0]")[k], 10.0 / 7) << k;
    EXPECT_EQ(columns.at("sample.plant_parameters[2]")[k], 1) << k;
    EXPECT_EQ(columns.at("sample.plant_parameters[3]")[k], 100.0 / 7) << k;
  }
}

TEST_F(UncertaintyCommandTest, BadEntriesExitWithCode2AndTheirJsonPath) {
  const std::string at = "study.montecarlo.uncertainty.plant_parameters";
  struct Bad {
    json uncertainty;
    std::string message;
  };
  const std::vector<Bad> bad = {
      {{{"plant_parameters", {{"k3", {{"range", {1.0, 1.4}}}}}}},
       at + ".k3: unknown plant parameter (allowed: a, b, c)"},
      {{{"plant_parameters", {{"a", {{"range", {1.4, 1.0}}}}}}},
       at + ".a.range: must be [lo, hi] with lo <= hi, got [1.4, 1]"},
      {{{"plant_parameters", {{"b", {{"normal", {{"sd_pct", 0}}}}}}}},
       at + ".b.normal.sd_pct: must be > 0"},
      {{{"plant_parameters", {{"c", {{"pct", 0}}}}}}, at + ".c.pct: 0 would change nothing"},
      {{{"plant_parameters_pct", 5}, {"plant_parameters", {{"a", {{"pct", 5}}}}}},
       at + ": give either plant_parameters_pct"},
  };
  int k = 0;
  for (const Bad& b : bad) {
    const std::string name = "bad" + std::to_string(k++);
    const Outcome r =
        Study(WriteStudy(name, "studies/cases/chain_expression.json", b.uncertainty), name);
    EXPECT_EQ(r.code, 2) << b.message << "\n" << r.out << r.err;
    EXPECT_NE(r.err.find(b.message), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(tmp_ / name)) << name;
  }
}

// A robust objective checks its plant_parameters against the case before any trial.
TEST_F(UncertaintyCommandTest, RobustObjectiveWithAnUnknownParameterExitsWithCode2) {
  const json objective = {
      {"terms", {{{"metric", "ise"}}}},
      {"robust",
       {{"samples", 2}, {"uncertainty", {{"plant_parameters", {{"k3", {{"pct", 10}}}}}}}}}};
  std::ofstream(tmp_ / "objective.json") << objective.dump(2);
  const json study = {{"name", "robust"},
                      {"kind", "multistart"},
                      {"case", (source_ / "studies/cases/paper_chua.json").string()},
                      {"gains", (source_ / "studies/gains/paper.json").string()},
                      {"space", (source_ / "studies/spaces/paper_core.json").string()},
                      {"objective", (tmp_ / "objective.json").string()},
                      {"horizon_s", 0.3},
                      {"multistart", {{"starts", 1}, {"max_evals", 2}}}};
  std::ofstream(tmp_ / "robust.json") << study.dump(2);
  const Outcome r = Study(Quote(tmp_ / "robust.json"), "robust");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("objective.robust.uncertainty.plant_parameters.k3: unknown plant parameter "
                       "(allowed: p0, p1, p2, p3)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "robust"));
}

}  // namespace
}  // namespace fotune
