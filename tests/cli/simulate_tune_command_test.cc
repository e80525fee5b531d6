// Runs the built `fotune simulate` and `fotune tune` (FOTUNE_BINARY) end to end.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "tests/cli/fotune_runner.h"

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing_cli::ReadFile;

class CommandTest : public testing_cli::FotuneTest {
 protected:
  // The exit code; stderr into *err when given.
  int Fotune(const std::string& args, std::string* err = nullptr) const {
    const testing_cli::Outcome r = FotuneTest::Fotune(args);
    if (err) *err = r.err;
    return r.code;
  }
  std::string Case() const {
    return "--case '" + (source_ / "studies/cases/paper_chua.json").string() + "'";
  }
  std::string Gains() const {
    return "--gains '" + (source_ / "studies/gains/paper.json").string() + "'";
  }
};

TEST_F(CommandTest, SimulateWritesTheTraceHeaderAndMetrics) {
  const fs::path out = tmp_ / "run";
  ASSERT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 2 --out '" + out.string() + "'"),
            0);
  std::ifstream trace(out / "trace.csv");
  std::string header;
  std::getline(trace, header);
  EXPECT_EQ(header,
            "t,x1,x2,x3,xh1,xh2,xh3,y_d,u,S1,S2,S3,theta1,theta2,Mh1,Mh2,Dh1,Dh2,Dh3,xi_norm1,"
            "xi_norm2,xi_norm3");
  int rows = 0;
  for (std::string line; std::getline(trace, line);) ++rows;
  EXPECT_EQ(rows, 201);  // t = 0, 0.01, ..., 2
  const json m = json::parse(ReadFile(out / "metrics.json"));
  for (const char* key :
       {"ise", "iae", "itae", "rms_s1_tail", "max_abs_s1_tail", "max_abs_u", "rms_u_tail",
        "max_obs_err_tail", "diverged", "diverged_at", "wall_time_s", "steps", "rhs_evals"}) {
    EXPECT_TRUE(m.contains(key)) << key;
  }
  EXPECT_EQ(m["steps"].get<int>(), 2000);
  EXPECT_FALSE(m["diverged"].get<bool>());
  EXPECT_EQ(m["max_obs_err_tail"].size(), 3u);
}

// --no-trace: no trace.csv, and the same metrics as the run that writes one (wall time aside).
TEST_F(CommandTest, SimulateWithoutTraceWritesTheSameMetrics) {
  const fs::path with = tmp_ / "with", without = tmp_ / "without";
  ASSERT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 1 --out '" + with.string() + "'"),
            0);
  ASSERT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 1 --no-trace --out '" +
                   without.string() + "'"),
            0);
  EXPECT_TRUE(fs::exists(with / "trace.csv"));
  EXPECT_FALSE(fs::exists(without / "trace.csv"));
  json a = json::parse(ReadFile(with / "metrics.json"));
  json b = json::parse(ReadFile(without / "metrics.json"));
  ASSERT_TRUE(a.contains("ise"));
  a.erase("wall_time_s");
  b.erase("wall_time_s");
  EXPECT_EQ(a, b);
  EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 1 --no-trace --plot --out '" +
                   (tmp_ / "refused").string() + "'"),
            2);
}

TEST_F(CommandTest, SimulateReportsDivergenceWithExitCodeOne) {
  json g = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  g["r"] = {-5, 30, 60};  // A not Hurwitz
  std::ofstream(tmp_ / "bad_gains.json") << g.dump();
  const fs::path out = tmp_ / "run";
  std::string err;
  EXPECT_EQ(Fotune("simulate " + Case() + " --gains '" + (tmp_ / "bad_gains.json").string() +
                       "' --out '" + out.string() + "'",
                   &err),
            1);
  EXPECT_NE(err.find("diverged at t = "), std::string::npos) << err;
  const json m = json::parse(ReadFile(out / "metrics.json"));
  EXPECT_TRUE(m["diverged"].get<bool>());
  EXPECT_GT(m["diverged_at"].get<double>(), 0.0);
  EXPECT_TRUE(fs::exists(out / "trace.csv"));
}

// gnuplot is started without a shell: an --out path made of shell syntax is only a name.
TEST_F(CommandTest, PlotRunsNoCommandFromTheOutputPath) {
  const fs::path out = tmp_ / "x'; touch INJECTED; echo '";
  ASSERT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 --plot --out " +
                   testing_cli::Quote(out)),
            0);
  EXPECT_TRUE(fs::exists(out / "fig6_control.png"));
  for (const auto& entry : fs::recursive_directory_iterator(tmp_)) {
    EXPECT_NE(entry.path().filename(), "INJECTED") << entry.path();
  }
}

// The Ceres-tuned gain set of 900131d (tests/data/ceres_tuned_900131d.json: observer gains up to
// 26, a filter with zeta_1 = 0.005 and Mh_2 growing past 80, so that the nonlinear filter's
// Mh^2 v / sqrt(Mh^2 v^2 + omega^2) is a sign function of width 1e-3 in v). pi2-implicit ended
// solver_failed at t = 0.59 s at every h (simplified Newton with a stale Jacobian did not
// converge); the damped retry with a fresh Jacobian carried it past that, but at h = 1e-3 the
// damped iteration stalled at t = 3.108 s (|G|_2 = 8.8e-5, the line search shrinking the step to
// 7e-9 at the switch) although a root exists; the watchdog's full Newton step crosses it. The run
// to T = 4 s needs it once. It must then agree with pece within the methods' error at h = 1e-3:
// to T = 20 s both are within 1.7e-4 of the h = 1e-4 solution in y = x_1 and their ISE differ by
// 4.1e-4 relative, so 1e-3 in y and 1e-3 relative in ISE. (u is not compared: on these gains
// pece's u chatters, its control energy at h = 1e-3 is 3.8 times pi2-implicit's.)
TEST_F(CommandTest, Pi2ImplicitRunsPastTheNewtonFailuresOfTheCeresGainsAndAgreesWithPece) {
  const std::string gains =
      "--gains '" + (source_ / "tests/data/ceres_tuned_900131d.json").string() + "'";
  const fs::path pi2 = tmp_ / "pi2", pece = tmp_ / "pece";
  const testing_cli::Outcome implicit =
      FotuneTest::Fotune("simulate " + Case() + " " + gains +
                         " --T 4 --method pi2-implicit --out '" + pi2.string() + "'");
  ASSERT_EQ(implicit.code, 0) << implicit.err;
  // The brief report counts the steps that needed the watchdog: one (t = 3.108 s).
  EXPECT_NE(implicit.out.find("(1 with watchdog steps)"), std::string::npos) << implicit.out;
  ASSERT_EQ(Fotune("simulate " + Case() + " " + gains + " --T 4 --method pece --out '" +
                   pece.string() + "'"),
            0);
  const json a = json::parse(ReadFile(pi2 / "metrics.json"));
  const json b = json::parse(ReadFile(pece / "metrics.json"));
  EXPECT_FALSE(a["diverged"].get<bool>());
  EXPECT_NEAR(a["ise"].get<double>(), b["ise"].get<double>(), 1e-3 * b["ise"].get<double>());
  std::istringstream ta(ReadFile(pi2 / "trace.csv")), tb(ReadFile(pece / "trace.csv"));
  std::string la, lb;
  int rows = 0;
  double last_t = 0.0;
  std::getline(ta, la);
  std::getline(tb, lb);
  while (std::getline(ta, la) && std::getline(tb, lb)) {
    double t1, y1, t2, y2;
    char comma;
    std::istringstream(la) >> t1 >> comma >> y1;
    std::istringstream(lb) >> t2 >> comma >> y2;
    ASSERT_EQ(t1, t2);
    EXPECT_NEAR(y1, y2, 1e-3) << "x1 at t = " << t1;
    last_t = t1;
    ++rows;
  }
  EXPECT_EQ(last_t, 4.0);
  EXPECT_GT(rows, 300);
}

// Without gnuplot the run is still done: its results are written, one warning line says why
// the figures are missing, and the exit code is the run's (0).
TEST_F(CommandTest, MissingGnuplotSkipsTheFiguresWithAWarning) {
  const fs::path empty = tmp_ / "no_programs", out = tmp_ / "run";
  fs::create_directories(empty);
  const std::string path = std::getenv("PATH") ? std::getenv("PATH") : "";
  ::setenv("PATH", empty.c_str(), 1);
  std::string err;
  const int code = Fotune(
      "simulate " + Case() + " " + Gains() + " --T 0.5 --plot --out " + testing_cli::Quote(out),
      &err);
  ::setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(code, 0) << err;
  EXPECT_NE(err.find("fotune simulate: warning: figures skipped: cannot start gnuplot"),
            std::string::npos)
      << err;
  EXPECT_TRUE(fs::exists(out / "metrics.json"));
  EXPECT_TRUE(fs::exists(out / "trace.csv"));
  EXPECT_FALSE(fs::exists(out / "fig6_control.png"));
}

// --help states every exit code, from the one table (cli/output.h: kExitCodes).
TEST_F(CommandTest, HelpListsEveryExitCode) {
  const testing_cli::Outcome r = FotuneTest::Fotune("--help");
  EXPECT_EQ(r.code, 0);
  std::string flat = r.out;
  std::replace(flat.begin(), flat.end(), '\n', ' ');
  for (const char* code : {"0 done (check: all conditions hold)", "1 a run diverged or failed",
                           "2 bad input:", "3 internal error (a bug in fotune)"}) {
    EXPECT_NE(flat.find(code), std::string::npos) << code << "\n" << r.out;
  }
}

// Inputs too large for their kind are refused before they are read whole: a device that never
// ends, a file above the 64 MiB limit, a thread count of a billion.
TEST_F(CommandTest, UnboundedInputsAndThreadCountsAreRefusedWithExitTwo) {
  std::string err;
  EXPECT_EQ(Fotune("simulate --case /dev/zero " + Gains() + " --out never", &err), 2);
  EXPECT_NE(err.find("case file '/dev/zero': larger than the limit of 64 MiB"), std::string::npos)
      << err;
  const fs::path big = tmp_ / "big.json";
  std::ofstream(big) << "{}";
  fs::resize_file(big, (size_t{64} << 20) + 1);  // sparse: nothing is written to the disk
  EXPECT_EQ(
      Fotune("simulate --case " + testing_cli::Quote(big) + " " + Gains() + " --out never", &err),
      2);
  EXPECT_NE(err.find("larger than the limit of 64 MiB"), std::string::npos) << err;
  EXPECT_EQ(Fotune("study " + testing_cli::Quote(source_ / "studies/robustness_mc.json") +
                       " --threads 1000000000 --out never",
                   &err),
            2);
  EXPECT_NE(err.find("--threads: Value 1000000000 not in range 0 to 1024"), std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(tmp_ / "never"));
}

// Mistakes that used to end in exit 3 (an internal error): --Q naming a directory, an output
// directory whose marker has the wrong shape, a limit of a denormal size.
TEST_F(CommandTest, FormerInternalErrorsAreBadInputNamingThePath) {
  std::string err;
  fs::create_directories(tmp_ / "qdir");
  EXPECT_EQ(Fotune("check " + Gains() + " --Q " + testing_cli::Quote(tmp_ / "qdir"), &err), 2);
  EXPECT_NE(err.find("qdir: is a directory"), std::string::npos) << err;

  fs::create_directories(tmp_ / "marked");
  std::ofstream(tmp_ / "marked/.fotune-out.json") << R"({"fotune_out": 1, "command_line": 7})";
  std::ofstream(tmp_ / "marked/theirs.txt") << "x";
  EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.1 --out marked", &err), 2);
  EXPECT_NE(err.find("holds files not written by fotune"), std::string::npos) << err;

  std::ofstream(tmp_ / "tiny.json")
      << R"({"terms": [{"metric": "ise", "weight": 1}], "limits": [{"metric": "max_abs_u", "max": 1e-320}]})";
  EXPECT_EQ(
      Fotune("tune " + Case() + " " + Gains() + " --space " +
                 testing_cli::Quote(source_ / "studies/spaces/paper_core.json") + " --objective " +
                 testing_cli::Quote(tmp_ / "tiny.json") + " --max-evals 2 --out never",
             &err),
      2);
  EXPECT_NE(err.find("at least 2.22507e-308 (the smallest normal double), got 1e-320"),
            std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(tmp_ / "never"));
}

TEST_F(CommandTest, BadInputExitsTwoAndWritesNothing) {
  json g = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  g["r"][2] = "sixty";
  std::ofstream(tmp_ / "bad.json") << g.dump();
  const fs::path out = tmp_ / "never";
  std::string err;
  EXPECT_EQ(Fotune("simulate " + Case() + " --gains '" + (tmp_ / "bad.json").string() +
                       "' --out '" + out.string() + "'",
                   &err),
            2);
  EXPECT_NE(err.find("gains.r[2]: must be a finite number"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(
      Fotune("simulate " + Case() + " " + Gains() + " --h 0 --out '" + out.string() + "'", &err),
      2);
  EXPECT_NE(err.find("h: 0 must be finite and > 0"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(CommandTest, TunedGainsReproduceTheirReportedCost) {
  const fs::path out = tmp_ / "tune";
  const std::string space = (source_ / "studies/spaces/paper_core.json").string();
  ASSERT_EQ(Fotune("tune " + Case() + " " + Gains() + " --space '" + space +
                   "' --optimizer nlopt:LN_COBYLA --conditions ab,bb --max-evals 25 --T 3 --out '" +
                   out.string() + "'"),
            0);
  const json best = json::parse(ReadFile(out / "best_gains.json"));
  const double ise = best["provenance"]["objective"]["parts"]["ise"].get<double>();
  // The step check of the exported gains: ISE at h is the reported one; the verdict and the
  // printed line follow the record.
  const json& step = best["provenance"]["step_check"];
  EXPECT_EQ(step["h"].get<double>(), 1e-3);
  EXPECT_EQ(step["h_half"].get<double>(), 5e-4);
  EXPECT_EQ(step["tolerance"].get<double>(), 0.01);
  EXPECT_EQ(step["metrics"]["ise"][0].get<double>(), ise);
  const bool resolved = step["resolved"].get<bool>();
  EXPECT_EQ(best["provenance"]["verdict"], resolved ? "feasible" : "feasible, step_unresolved");
  EXPECT_NE(ReadFile(tmp_ / "stdout.txt")
                .find(resolved ? "step check (h = 0.001 against h/2 = 0.0005): resolved"
                               : "STEP UNRESOLVED (h = 0.001 against h/2 = 0.0005)"),
            std::string::npos);
  // The exported file is a gain file that simulate and check accept as is.
  const fs::path again = tmp_ / "again";
  ASSERT_EQ(Fotune("simulate " + Case() + " --gains '" + (out / "best_gains.json").string() +
                   "' --T 3 --out '" + again.string() + "'"),
            0);
  const double rerun = json::parse(ReadFile(again / "metrics.json"))["ise"].get<double>();
  EXPECT_NEAR(rerun, ise, 1e-9 * ise);
  EXPECT_EQ(Fotune("check --gains '" + (out / "best_gains.json").string() + "'"), 1);  // H fails
  const json summary = json::parse(ReadFile(out / "summary.json"));
  // The paper's gains (the start) fail bb, so the best feasible point may cost more than the start.
  EXPECT_EQ(summary["verdict"], best["provenance"]["verdict"]);
  EXPECT_DOUBLE_EQ(summary["best_cost"].get<double>(), ise);
  for (const auto& [name, margin] : best["provenance"]["margins"].items()) {
    EXPECT_GT(margin.get<double>(), 0.0) << name;
  }
  std::ifstream history(out / "history.csv");
  std::string header;
  std::getline(history, header);
  EXPECT_EQ(header.rfind("evaluation,cost,objective,feasible,failed,margin_ab1", 0), 0u) << header;
}

TEST_F(CommandTest, AllConditionsHardEndsInfeasible) {
  const fs::path out = tmp_ / "tune_all";
  const std::string space = (source_ / "studies/spaces/paper_core.json").string();
  std::string err;
  EXPECT_EQ(
      Fotune("tune " + Case() + " " + Gains() + " --space '" + space +
                 "' --optimizer nlopt:LN_COBYLA --conditions all --max-evals 15 --T 1 --out '" +
                 out.string() + "'",
             &err),
      1);
  const json summary = json::parse(ReadFile(out / "summary.json"));
  EXPECT_EQ(summary["verdict"], "infeasible");
  EXPECT_TRUE(summary["proved_infeasible"].get<bool>());
  EXPECT_LT(summary["provenance"]["margins"]["H"].get<double>(), 0.0);
  EXPECT_NE(ReadFile(tmp_ / "stdout.txt").find("INFEASIBLE"), std::string::npos);
}

// Every point diverges (r_1 < 0 is outside the tuned space): the tuning failed, exit 1, and the
// verdict says so in the summary and in the exported file's provenance.
TEST_F(CommandTest, TuningWhoseBestPointDivergedFails) {
  json g = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  g["r"] = {-5, 30, 60};
  std::ofstream(tmp_ / "bad_gains.json") << g.dump();
  std::ofstream(tmp_ / "space.json")
      << R"({"parameters": [{"name": "c", "lower": 0.5, "upper": 20, "scale": "log"}]})";

  for (const char* optimizer : {"nlopt:LN_BOBYQA", "nlopt:LN_COBYLA"}) {
    const fs::path out = tmp_ / optimizer;
    EXPECT_EQ(Fotune("tune " + Case() + " --gains " + testing_cli::Quote(tmp_ / "bad_gains.json") +
                     " --space " + testing_cli::Quote(tmp_ / "space.json") + " --optimizer " +
                     optimizer + " --max-evals 4 --out " + testing_cli::Quote(out)),
              1)
        << optimizer;
    const json summary = json::parse(ReadFile(out / "summary.json"));
    EXPECT_EQ(summary["verdict"], "failed") << optimizer;
    const json best = json::parse(ReadFile(out / "best_gains.json"));
    EXPECT_EQ(best["provenance"]["verdict"], "failed");
    EXPECT_NE(ReadFile(tmp_ / "stdout.txt").find("FAILED: no evaluated point ran to T"),
              std::string::npos);
  }
}

// Base gains outside the space's bounds are not clamped silently: tune says which coordinate
// started where, and the summary and the exported provenance list them; inside the box, nothing.
TEST_F(CommandTest, TuneReportsBaseGainsClampedIntoTheSpace) {
  std::ofstream(tmp_ / "space.json")
      << R"({"parameters": [{"name": "c", "lower": 3, "upper": 20, "scale": "log"}]})";
  const fs::path out = tmp_ / "clamped";
  ASSERT_EQ(
      Fotune("tune " + Case() + " " + Gains() + " --space " +
             testing_cli::Quote(tmp_ / "space.json") +
             " --optimizer nlopt:LN_BOBYQA --max-evals 2 --T 1 --out " + testing_cli::Quote(out)),
      0);
  const std::string stdout_text = ReadFile(tmp_ / "stdout.txt");
  for (const char* label : {"c[0]", "c[1]", "c[2]"}) {
    EXPECT_NE(stdout_text.find("note: the base gains lie outside the space: " + std::string(label) +
                               " = 2 starts at its bound 3"),
              std::string::npos)
        << stdout_text;
  }
  const json clamped =
      json::parse(ReadFile(out / "best_gains.json"))["provenance"]["start_clamped"];
  ASSERT_EQ(clamped.size(), 3u);
  EXPECT_EQ(clamped[0]["coordinate"], "c[0]");
  EXPECT_NEAR(clamped[0]["given"].get<double>(), 2.0, 1e-12);
  EXPECT_NEAR(clamped[0]["used"].get<double>(), 3.0, 1e-12);

  std::ofstream(tmp_ / "wide.json")
      << R"({"parameters": [{"name": "c", "lower": 1, "upper": 20, "scale": "log"}]})";
  const fs::path inside = tmp_ / "inside";
  ASSERT_EQ(Fotune("tune " + Case() + " " + Gains() + " --space " +
                   testing_cli::Quote(tmp_ / "wide.json") +
                   " --optimizer nlopt:LN_BOBYQA --max-evals 2 --T 1 --out " +
                   testing_cli::Quote(inside)),
            0);
  EXPECT_EQ(ReadFile(tmp_ / "stdout.txt").find("note: the base gains"), std::string::npos);
  EXPECT_FALSE(
      json::parse(ReadFile(inside / "best_gains.json"))["provenance"].contains("start_clamped"));
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream in(line);
  for (std::string cell; std::getline(in, cell, ',');) cells.push_back(cell);
  return cells;
}

// history.csv: cost, feasibility, margins and coordinates, then one column per metric of the
// table for every evaluation (over the objective's window); a limit's margin column agrees with
// its metric's column, and a diverged evaluation has failed = 1 and nan metrics.
TEST_F(CommandTest, HistoryHasEveryMetricOfEveryEvaluation) {
  const std::vector<std::string> metrics = {"ise",
                                            "iae",
                                            "itae",
                                            "itse",
                                            "control_energy",
                                            "observer_error_ise",
                                            "max_abs_u",
                                            "tv_u",
                                            "max_abs_du_dt",
                                            "overshoot",
                                            "max_abs_s1_after",
                                            "settling_time_s",
                                            "rms_s1_tail",
                                            "max_abs_s1_tail",
                                            "rms_u_tail"};
  std::ofstream(tmp_ / "objective.json") << R"({"terms": [{"metric": "ise"}],
      "limits": [{"metric": "max_abs_u", "max": 150}, {"metric": "tv_u", "max": 5000}],
      "metric_options": {"settle_time_s": 1}})";
  std::ofstream(tmp_ / "space.json") << R"({"parameters": [
      {"name": "r", "index": 0, "lower": -50, "upper": 50},
      {"name": "c", "shared": true, "lower": 0.5, "upper": 20, "scale": "log"}]})";
  const fs::path out = tmp_ / "tune";
  ASSERT_EQ(
      Fotune("tune " + Case() + " " + Gains() + " --space " +
             testing_cli::Quote(tmp_ / "space.json") + " --objective " +
             testing_cli::Quote(tmp_ / "objective.json") +
             " --optimizer nlopt:LN_COBYLA --max-evals 6 --T 2 --out " + testing_cli::Quote(out)),
      0);
  std::ifstream history(out / "history.csv");
  std::string line;
  std::getline(history, line);
  std::vector<std::string> header = {"evaluation",  "cost",   "objective",
                                     "feasible",    "failed", "margin_max_abs_u",
                                     "margin_tv_u", "r[0]",   "c[*]"};
  header.insert(header.end(), metrics.begin(), metrics.end());
  ASSERT_EQ(SplitCsv(line), header) << line;
  int rows = 0, ran = 0;
  for (; std::getline(history, line); ++rows) {
    const std::vector<std::string> cells = SplitCsv(line);
    ASSERT_EQ(cells.size(), header.size()) << line;
    if (cells[4] == "1") {  // COBYLA's first steps in r_1 reach r_1 < 0: diverged
      EXPECT_EQ(cells[3], "0") << line;
      for (size_t k = 9; k < cells.size(); ++k) EXPECT_EQ(cells[k], "nan") << header[k];
      continue;
    }
    ++ran;
    const double objective = std::stod(cells[2]), ise = std::stod(cells[9]);
    EXPECT_EQ(ise, objective) << line;
    const double max_u = std::stod(cells[9 + 6]), tv = std::stod(cells[9 + 7]);
    EXPECT_NEAR(std::stod(cells[5]), (150 - max_u) / 150, 1e-9) << line;
    EXPECT_NEAR(std::stod(cells[6]), (5000 - tv) / 5000, 1e-9) << line;
    EXPECT_EQ(cells[3], max_u < 150 && tv < 5000 ? "1" : "0") << line;
    for (size_t k = 9; k < cells.size(); ++k) EXPECT_TRUE(std::isfinite(std::stod(cells[k])));
  }
  EXPECT_GE(ran, 1);  // the start (the paper's gains) runs to T
  EXPECT_EQ(rows, json::parse(ReadFile(out / "summary.json"))["evaluations"].get<int>());
  EXPECT_GE(rows, 6);

  // A start that diverges (r_1 = -5, before the case's T = 20 s): its row is failed, its
  // metrics nan.
  json g = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  g["r"] = {-5, 30, 60};
  std::ofstream(tmp_ / "bad_gains.json") << g.dump();
  const fs::path bad = tmp_ / "tune_bad";
  Fotune("tune " + Case() + " --gains " + testing_cli::Quote(tmp_ / "bad_gains.json") +
         " --space " + testing_cli::Quote(tmp_ / "space.json") + " --objective " +
         testing_cli::Quote(tmp_ / "objective.json") +
         " --optimizer nlopt:LN_COBYLA --max-evals 2 --out " + testing_cli::Quote(bad));
  std::ifstream failed(bad / "history.csv");
  std::getline(failed, line);
  ASSERT_EQ(SplitCsv(line), header);
  ASSERT_TRUE(std::getline(failed, line));
  const std::vector<std::string> cells = SplitCsv(line);
  ASSERT_EQ(cells.size(), header.size()) << line;
  EXPECT_EQ(cells[4], "1") << line;
  for (size_t k = 9; k < cells.size(); ++k) EXPECT_EQ(cells[k], "nan") << header[k];
}

// An objective window beyond the case's horizon (was: cost 0 and "feasible") and a limit on a
// metric that does not exist are refused: exit 2 naming the JSON path, nothing written.
TEST_F(CommandTest, TuneRefusesAWindowBeyondTAndUnknownLimits) {
  const std::string space =
      " --space " + testing_cli::Quote(source_ / "studies/spaces/paper_core.json");
  const fs::path out = tmp_ / "tune";
  for (const auto& [objective, T, message] :
       std::vector<std::tuple<std::string, std::string, std::string>>{
           {R"({"window": {"begin_s": 5, "end_s": 30}, "terms": [{"metric": "ise"}]})", "3",
            "objective.window.begin_s: 5 must be < T = 3 s"},
           {R"({"window": {"end_s": 30}, "terms": [{"metric": "ise"}]})", "3",
            "objective.window.end_s: 30 must be <= T = 3 s"},
           {R"({"window": {"end_s": 21}, "terms": [{"metric": "ise"}]})", "20",
            "objective.window.end_s: 21 must be <= T = 20 s"},
           {R"({"terms": [{"metric": "ise"}], "limits": [{"metric": "chatter", "max": 3}]})", "3",
            "objective.limits[0].metric: unknown metric 'chatter' (valid: ise, iae"},
           {R"({"terms": [{"metric": "ise"}], "robust": {"uncertainty": {"x0_abs": 0.1},
                "simulation": "batched"}})",
            "3",
            "objective.robust.simulation: unknown simulation 'batched' (valid: single, batch)"}}) {
    std::ofstream(tmp_ / "objective.json") << objective;
    std::string err;
    EXPECT_EQ(Fotune("tune " + Case() + " " + Gains() + space + " --objective " +
                         testing_cli::Quote(tmp_ / "objective.json") + " --T " + T +
                         " --max-evals 3 --out " + testing_cli::Quote(out),
                     &err),
              2)
        << objective;
    EXPECT_NE(err.find(message), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(out)) << objective;
  }
}

// A flag the chosen optimiser does not use is refused, not ignored; nothing is written.
TEST_F(CommandTest, TuneRefusesSettingsTheOptimizerDoesNotUse) {
  const std::string space =
      " --space " + testing_cli::Quote(source_ / "studies/spaces/paper_core.json");
  const fs::path out = tmp_ / "tune";
  for (const auto& [flags, message] : std::vector<std::pair<std::string, std::string>>{
           {"--optimizer ceres --seed 3", "--seed: ceres does not use it"},
           {"--optimizer ceres",
            "max_evaluations: 3 is below the 39 simulations of the first Jacobian"},
           {"--optimizer ceres --max-time 5", "--max-time: ceres does not use it"},
           {"--optimizer nlopt:LN_COBYLA --seed 2", "--seed: nlopt:LN_COBYLA does not use it"},
           {"--optimizer nlopt:LN_COBYLA --constraint-mode hard --penalty-weight 5",
            "--penalty-weight: only with --constraint-mode penalty"},
           {"--threads 1000000000", "--threads: Value 1000000000 not in range 0 to 1024"},
           {"--optimizer nlopt:LN_COBYLA --local LN_SBPLX",
            "--local: nlopt:LN_COBYLA does not use it"},
           {"--step-check-tol 0",
            "--step-check-tol: step_check.tolerance: 0 must be finite and > 0"},
           {"--optimizer nlopt:LN_COBYLA --population 8",
            "--population: nlopt:LN_COBYLA does not use it"},
           {"--optimizer ceres --algorithm-option sigma0=0.3",
            "--algorithm-option: ceres does not use it"},
           {"--optimizer pagmo:sade --population 6",
            "--population: 6 must be in [7, 100000] (pagmo:sade needs >= 7)"},
           {"--optimizer pagmo:cmaes --population 5 --algorithm-option variant=2",
            "algorithm-option variant: pagmo:cmaes has no such option (allowed: sigma0, cc, "
            "cs, c1, cmu)"},
           {"--optimizer pagmo:cmaes --population 5 --algorithm-option sigma0",
            "--algorithm-option: 'sigma0' must be NAME=NUMBER"},
           {"--optimizer pagmo:xnes --population 4",
            "--max_evaluations: 1 generation(s) of 4 after a first population of 4 need 8 "
            "evaluations, max_evaluations is 3"},
           {"--optimizer pagmo:nsga2",
            "or pagmo:NAME with NAME one of cmaes, xnes, sade, "
            "pso_gen, gaco"}}) {
    std::string err;
    EXPECT_EQ(Fotune("tune " + Case() + " " + Gains() + space + " " + flags +
                         " --max-evals 3 --out " + testing_cli::Quote(out),
                     &err),
              2)
        << flags;
    EXPECT_NE(err.find(message), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(out)) << flags;
  }
}

// Sampling and size that cannot be honoured are refused before the run (exit 2, nothing
// written): a sample step that is not a multiple of h (was rounded silently), one beyond T
// (was SIGFPE), and a horizon whose history would not fit in memory (was run for hours).
TEST_F(CommandTest, SimulateRefusesSamplingAndSizesItCannotHonour) {
  const fs::path out = tmp_ / "run";
  for (const auto& [flags, message] : std::vector<std::pair<std::string, std::string>>{
           {"--sample-dt 0.0015",
            "sample_dt: 0.0015 is not a multiple of h = 0.001 (nearest: "
            "0.001 or 0.002)"},
           {"--T 2 --sample-dt 4294967.296", "sample_dt: 4294967.296 must be <= T = 2"},
           {"--T 100000", "T: a run of T/h = 100000000 steps of 28 states"}}) {
    std::string err;
    EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " " + flags + " --out " +
                         testing_cli::Quote(out),
                     &err),
              2)
        << flags;
    EXPECT_NE(err.find(message), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(out)) << flags;
  }
  EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 --sample-dt 0.003 --out " +
                   testing_cli::Quote(out)),
            0);
}

// --out never mixes the files of two runs: a directory holding another command line's files
// (or files fotune did not write) is refused unless --force; the same command line again reuses
// it; a path that is a file is refused.
TEST_F(CommandTest, OutputDirectoriesDoNotMixRuns) {
  const std::string out = testing_cli::Quote(tmp_ / "out");
  const std::string simulate = "simulate " + Case() + " " + Gains() + " --T 0.2 --out " + out;
  ASSERT_EQ(Fotune(simulate), 0);
  EXPECT_EQ(Fotune(simulate), 0);  // the same command line: the directory is its own
  std::string err;
  EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.3 --out " + out, &err), 2);
  EXPECT_NE(err.find("holds files written by another command line (fotune simulate"),
            std::string::npos)
      << err;
  EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.3 --force --out " + out), 0);
  fs::create_directories(tmp_ / "theirs");
  std::ofstream(tmp_ / "theirs" / "notes.txt") << "not fotune's";
  EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.2 --out " +
                       testing_cli::Quote(tmp_ / "theirs"),
                   &err),
            2);
  EXPECT_NE(err.find("not written by fotune"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(tmp_ / "theirs" / "trace.csv"));
  std::ofstream(tmp_ / "a_file") << "x";
  EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.2 --out " +
                       testing_cli::Quote(tmp_ / "a_file"),
                   &err),
            2);
  EXPECT_NE(err.find("is a file, not a directory"), std::string::npos) << err;
}

}  // namespace
}  // namespace fotune

namespace fotune {
namespace {

// simulate --compare-with runs a second gain set on the same case: its trace and metrics beside
// the first's and, with --plot, overlay.png of S1 and u from both files (columns of S1 and u).
TEST_F(CommandTest, SimulateCompareWithWritesBothRunsAndTheOverlay) {
  json other = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  other["c"] = {4, 4, 4};
  std::ofstream(tmp_ / "other.json") << other.dump();
  const fs::path out = tmp_ / "sim";
  ASSERT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 --plot --compare-with '" +
                   (tmp_ / "other.json").string() + "' --out '" + out.string() + "'"),
            0);
  const json first = json::parse(ReadFile(out / "metrics.json"));
  const json second = json::parse(ReadFile(out / "compare_metrics.json"));
  EXPECT_NE(first["ise"], second["ise"]);
  EXPECT_EQ(second["gains"], (tmp_ / "other.json").string());
  EXPECT_EQ(ReadFile(out / "trace.csv").substr(0, 40),
            ReadFile(out / "compare_trace.csv").substr(0, 40));
  // trace.csv of n = 3: t,x1..x3,xh1..xh3,y_d,u,S1: u is column 9, S1 column 10.
  const std::string script = ReadFile(out / "overlay.gp");
  EXPECT_NE(script.find("'trace.csv' skip 1 using 1:10 with lines"), std::string::npos) << script;
  EXPECT_NE(script.find("'compare_trace.csv' skip 1 using 1:10 with lines"), std::string::npos);
  EXPECT_NE(script.find("'compare_trace.csv' skip 1 using 1:9 with lines"), std::string::npos);
  EXPECT_TRUE(fs::exists(out / "overlay.png"));
  EXPECT_TRUE(fs::exists(out / "fig6_control.png"));
}

// A --compare-with that cannot run is bad input naming the flag, before anything is written.
TEST_F(CommandTest, SimulateRefusesACompareWithItCannotRun) {
  const std::string gains = (source_ / "studies/gains/paper.json").string();
  const std::vector<std::pair<std::string, std::string>> refused = {
      {"--compare-with '" + (tmp_ / "missing.json").string() + "'", "--compare-with: "},
      {"--compare-with '" + gains + "' --free", "--compare-with: not with --free"},
      {"--compare-with '" + gains + "' --filter both", "--compare-with: needs one filter"},
  };
  for (const auto& [flags, message] : refused) {
    std::string err;
    EXPECT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 " + flags + " --out '" +
                         (tmp_ / "never").string() + "'",
                     &err),
              2)
        << flags;
    EXPECT_NE(err.find(message), std::string::npos) << flags << ": " << err;
    EXPECT_FALSE(fs::exists(tmp_ / "never")) << flags;
  }
  std::string err;
  Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 --compare-with '" +
             (tmp_ / "missing.json").string() + "' --out never",
         &err);
  EXPECT_NE(err.find("missing.json"), std::string::npos) << err;
}

// tune draws by default: convergence.png from history.csv (cost column 2, feasible column 4) and
// overlay.png from overlay.csv (the base and the tuned run); --no-plot draws nothing.
TEST_F(CommandTest, TuneDrawsItsConvergenceAndTheOverlayUnlessNoPlot) {
  const std::string space = (source_ / "studies/spaces/paper_core.json").string();
  const std::string tune = "tune " + Case() + " " + Gains() + " --space '" + space +
                           "' --optimizer nlopt:LN_COBYLA --max-evals 6 --T 0.5";
  const fs::path out = tmp_ / "tune";
  ASSERT_EQ(Fotune(tune + " --out '" + out.string() + "'"), 0);
  const std::string script = ReadFile(out / "plots.gp");
  EXPECT_NE(script.find("stats 'history.csv' skip 1 using 2 nooutput"), std::string::npos)
      << script;
  EXPECT_NE(script.find("'history.csv' skip 1 using 1:($4 == 1 ? 1/0 : $2) with points"),
            std::string::npos)
      << script;
  EXPECT_NE(script.find("'overlay.csv' skip 1 using 1:2 with lines"), std::string::npos);
  EXPECT_NE(script.find("'overlay.csv' skip 1 using 1:5 with lines"), std::string::npos);
  for (const char* f : {"convergence.png", "overlay.png"}) EXPECT_TRUE(fs::exists(out / f)) << f;
  // overlay.csv: the base run is the paper's gains' run (its S1 at t = 0.5 is trace.csv's).
  std::ifstream overlay(out / "overlay.csv");
  std::string line, last;
  std::getline(overlay, line);
  EXPECT_EQ(line, "t,S1_base,u_base,S1_tuned,u_tuned");
  int rows = 0;
  while (std::getline(overlay, line)) {
    ++rows;
    last = line;
  }
  EXPECT_EQ(rows, 51);  // t = 0, 0.01, ..., 0.5
  const fs::path sim = tmp_ / "sim";
  ASSERT_EQ(Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 --out '" + sim.string() + "'"),
            0);
  std::ifstream trace(sim / "trace.csv");
  std::string trace_last;
  while (std::getline(trace, line)) trace_last = line;
  // Column 10 of trace.csv (S1) and column 2 of overlay.csv, both %.10g of the same run.
  const auto cell = [](const std::string& row, int column) {
    std::stringstream s(row);
    std::string c;
    for (int k = 0; k < column; ++k) std::getline(s, c, ',');
    return c;
  };
  EXPECT_EQ(cell(last, 2), cell(trace_last, 10));

  const fs::path quiet = tmp_ / "quiet";
  ASSERT_EQ(Fotune(tune + " --no-plot --out '" + quiet.string() + "'"), 0);
  for (const char* f : {"plots.gp", "overlay.csv", "convergence.png", "overlay.png"}) {
    EXPECT_FALSE(fs::exists(quiet / f)) << f;
  }
}

// Ceres takes limits as penalty residuals; when its best point still violates one, the verdict
// is infeasible (exit 1), the summary lists the failing limit and the output says why.
TEST_F(CommandTest, CeresVerdictSaysWhichPenalisedLimitFails) {
  std::ofstream(tmp_ / "objective.json")
      << R"({"terms": [{"metric": "ise"}], "limits": [{"metric": "max_abs_u", "max": 0.001}]})";
  const std::string space = (source_ / "studies/spaces/paper_core.json").string();
  const fs::path out = tmp_ / "ceres";
  std::string err;
  EXPECT_EQ(Fotune("tune " + Case() + " " + Gains() + " --space '" + space + "' --objective '" +
                       (tmp_ / "objective.json").string() +
                       "' --optimizer ceres --max-evals 39 --T 0.3 --no-plot --out '" +
                       out.string() + "'",
                   &err),
            1)
      << err;
  const json summary = json::parse(ReadFile(out / "summary.json"));
  EXPECT_EQ(summary["verdict"].get<std::string>().rfind("infeasible", 0), 0u) << summary["verdict"];
  ASSERT_EQ(summary["failing_constraints"].size(), 1u);
  EXPECT_EQ(summary["failing_constraints"][0].get<std::string>().rfind("max_abs_u -", 0), 0u);
  const std::string stdout_text = ReadFile(tmp_ / "stdout.txt");
  EXPECT_NE(stdout_text.find("INFEASIBLE: no evaluated point satisfies every constraint; the "
                             "written gains are the least-violating point, failing max_abs_u -"),
            std::string::npos)
      << stdout_text;
  EXPECT_NE(stdout_text.find("ceres took the conditions and limits as penalty residuals"),
            std::string::npos);
}

}  // namespace
}  // namespace fotune
