// Runs the built `fotune check` (FOTUNE_BINARY) on the shipped gain and space files.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "sim/io/gain_file.h"
#include "tests/cli/fotune_runner.h"
#include "tuning/conditions.h"

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing_cli::Outcome;
using testing_cli::Quote;
using testing_cli::ReadFile;

class CheckCommandTest : public testing_cli::FotuneTest {
 protected:
  std::string Paper() const { return Quote(source_ / "studies/gains/paper.json"); }
  std::string Core() const { return Quote(source_ / "studies/spaces/paper_core.json"); }
};

TEST_F(CheckCommandTest, PaperGainsFailWithExitCode1) {
  const Outcome r = Fotune("check --gains " + Paper());
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  for (const char* want : {"H > 0", "FAIL", "ab1 > 0", "bb3 > 0", "cannot all hold"}) {
    EXPECT_NE(r.out.find(want), std::string::npos) << want << " in\n" << r.out;
  }
}

TEST_F(CheckCommandTest, JsonHasEveryKey) {
  const Outcome r = Fotune("check --gains " + Paper() + " --json");
  ASSERT_EQ(r.code, 1) << r.err;
  const json j = json::parse(r.out);
  for (const char* key : {"norm_P", "lambda_min_Q", "hurwitz", "eig_A", "lyapunov_residual", "H0",
                          "H1", "H", "ab", "bb", "H_upper_bound", "all_hold"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j.size(), 12u);
  EXPECT_LT(j["H"].get<double>(), 0.0);
  EXPECT_LT(j["H"].get<double>(), j["H_upper_bound"].get<double>());
  EXPECT_TRUE(j["hurwitz"].get<bool>());
  EXPECT_FALSE(j["all_hold"].get<bool>());
  EXPECT_EQ(j["ab"].size(), 3u);
  for (const auto& v : j["ab"]) EXPECT_GT(v.get<double>(), 0.0);
  for (const auto& v : j["bb"]) EXPECT_LT(v.get<double>(), 0.0);
}

TEST_F(CheckCommandTest, QOverridesTheGainFile) {
  const Outcome a = Fotune("check --gains " + Paper() + " --json --Q diag:2,2,2");
  ASSERT_EQ(a.code, 1) << a.err;
  EXPECT_DOUBLE_EQ(json::parse(a.out)["lambda_min_Q"].get<double>(), 2.0);
  const Outcome b = Fotune("check --gains " + Paper() + " --json --Q identity");
  EXPECT_DOUBLE_EQ(json::parse(b.out)["lambda_min_Q"].get<double>(), 1.0);
}

TEST_F(CheckCommandTest, BadInputExits2NamingIt) {
  const Outcome q = Fotune("check --gains " + Paper() + " --Q diag:1,x,2");
  EXPECT_EQ(q.code, 2);
  EXPECT_NE(q.err.find("--Q diag: entry 2 ('x') is not a number"), std::string::npos) << q.err;
  const Outcome q2 = Fotune("check --gains " + Paper() + " --Q nosuchfile.json");
  EXPECT_EQ(q2.code, 2);
  EXPECT_NE(q2.err.find("--Q"), std::string::npos) << q2.err;
  const Outcome g = Fotune("check --gains /nonexistent.json");
  EXPECT_EQ(g.code, 2);
  EXPECT_NE(g.err.find("/nonexistent.json"), std::string::npos) << g.err;
  const Outcome o = Fotune("check --gains " + Paper() + " --out '" + tmp_.string() + "'");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("--out: only with --search"), std::string::npos) << o.err;
  const Outcome c =
      Fotune("check --search --gains " + Paper() + " --space " + Core() + " --conditions ab,xy");
  EXPECT_EQ(c.code, 2);
  EXPECT_NE(c.err.find("--conditions: unknown condition 'xy'"), std::string::npos) << c.err;
  const Outcome s = Fotune("check --search --gains " + Paper());
  EXPECT_EQ(s.code, 2);
  EXPECT_NE(s.err.find("--space"), std::string::npos) << s.err;

  std::ofstream(tmp_ / "bad_space.json")
      << R"({"parameters": [{"name": "c", "lower": 3, "upper": 2}]})";
  const Outcome b = Fotune("check --search --gains " + Paper() + " --space '" +
                           (tmp_ / "bad_space.json").string() + "'");
  EXPECT_EQ(b.code, 2);
  EXPECT_NE(b.err.find("space.parameters[0].lower: must be < upper"), std::string::npos) << b.err;
  EXPECT_FALSE(fs::exists(tmp_ / "search.json"));
}

TEST_F(CheckCommandTest, HelpDocumentsExitCodes) {
  const Outcome r = Fotune("check --help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("Exit codes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--search"), std::string::npos);
}

TEST_F(CheckCommandTest, SearchAllIsInfeasible) {
  const fs::path out = tmp_ / "all";
  const Outcome r = Fotune("check --search --gains " + Paper() + " --space " + Core() +
                           " --conditions all --max-evals 3000 --out '" + out.string() + "'");
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("infeasible (proved"), std::string::npos) << r.out;
  const json s = json::parse(ReadFile(out / "search.json"));
  EXPECT_EQ(s["verdict"], "infeasible");
  EXPECT_TRUE(s["proved_infeasible"].get<bool>());
  const double H = s["check"]["H"].get<double>();
  EXPECT_LT(H, 0.0);
  EXPECT_LE(H, s["check"]["H_upper_bound"].get<double>());
  EXPECT_EQ(s["evaluations"].get<int>(),
            s["global"]["evaluations"].get<int>() + s["local"]["evaluations"].get<int>());
  // The least-violating point is written too, marked as such.
  const json g = json::parse(ReadFile(out / "best_gains.json"));
  EXPECT_EQ(g["provenance"]["verdict"], "infeasible");
}

TEST_F(CheckCommandTest, SearchAbBbIsFeasibleAndItsGainFileRechecks) {
  const fs::path out = tmp_ / "abbb";
  const Outcome r = Fotune("check --search --gains " + Paper() + " --space " + Core() +
                           " --conditions ab,bb --max-evals 3000 --out '" + out.string() + "'");
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  const json s = json::parse(ReadFile(out / "search.json"));
  EXPECT_EQ(s["verdict"], "feasible");
  const model::GainSet g = io::LoadGainFile((out / "best_gains.json").string());
  const tuning::ConditionReport rep = tuning::CheckConditions(g);
  for (double v : rep.ab) EXPECT_GT(v, 0.0);
  for (double v : rep.bb) EXPECT_GT(v, 0.0);
  // And `fotune check` on it agrees: only H fails.
  const Outcome c = Fotune("check --json --gains '" + (out / "best_gains.json").string() + "'");
  EXPECT_EQ(c.code, 1);
  const json j = json::parse(c.out);
  for (const auto& v : j["bb"]) EXPECT_GT(v.get<double>(), 0.0);
  EXPECT_LT(j["H"].get<double>(), 0.0);
}

TEST_F(CheckCommandTest, SearchJsonIsDeterministic) {
  const std::string args = "check --search --json --gains " + Paper() + " --space " + Core() +
                           " --conditions all --max-evals 1000 --seed 3";
  json a = json::parse(Fotune(args).out), b = json::parse(Fotune(args).out);
  a.erase("wall_time_s");
  b.erase("wall_time_s");
  EXPECT_EQ(a, b);
  EXPECT_EQ(a["seed"], 3);
}

}  // namespace
}  // namespace fotune
