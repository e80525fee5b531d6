// Runs the built `fotune study` and `fotune merge` (FOTUNE_BINARY) end to end on a small
// Monte Carlo study: shards merged and resumed must give the bytes of a one-process run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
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
using testing_cli::Outcome;
using testing_cli::Quote;
using testing_cli::ReadFile;

class StudyCommandTest : public testing_cli::FotuneTest {
 protected:
  // A 6-sample Monte Carlo study over 1 s in tmp_/mc.json; returns its quoted path.
  std::string WriteStudy() const {
    const json study = {{"name", "mc_cli"},
                        {"kind", "montecarlo"},
                        {"seed", 11},
                        {"case", (source_ / "studies/cases/paper_chua.json").string()},
                        {"gains", (source_ / "studies/gains/paper.json").string()},
                        {"horizon_s", 1.0},
                        {"montecarlo",
                         {{"samples", 6},
                          {"uncertainty", {{"x0_abs", 0.1}, {"plant_parameters_pct", 5}}},
                          {"pass", {{"max_abs_u", 1e9}}}}}};
    std::ofstream(tmp_ / "mc.json") << study.dump(2);
    return Quote(tmp_ / "mc.json");
  }
  Outcome Study(const std::string& file, const std::string& args) const {
    return Fotune("study " + file + " --quiet --no-plot --threads 2 " + args);
  }
  // The lines of `text` that hold `fragment`.
  static std::string LinesWith(const std::string& text, const std::string& fragment) {
    std::string out, line;
    std::istringstream in(text);
    while (std::getline(in, line)) {
      if (line.find(fragment) != std::string::npos) out += line + "\n";
    }
    return out;
  }
};

TEST_F(StudyCommandTest, OneProcessRunWritesTheKindsOutputsAndSummaryLine) {
  const std::string file = WriteStudy();
  const Outcome r = Study(file, "--out full");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("study mc_cli (montecarlo): 6 trials finished (6 run now, 0 resumed"),
            std::string::npos)
      << r.out;
  // The kind's summary line (yield of a spec every run meets) and its file.
  EXPECT_NE(r.out.find("yield 1.0000 (95% CI ["), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("over 6 samples"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(tmp_ / "full/envelope.csv"));
  const json summary = json::parse(ReadFile(tmp_ / "full/summary.json"));
  EXPECT_EQ(summary["result"]["samples"].get<int>(), 6);
  EXPECT_EQ(summary["result"]["passed"].get<int>(), 6);
}

TEST_F(StudyCommandTest, ShardsMergedAndResumedEqualAOneProcessRun) {
  const std::string file = WriteStudy();
  const Outcome full = Study(file, "--out full");
  ASSERT_EQ(full.code, 0) << full.out << full.err;

  for (const char* shard : {"0/2", "1/2"}) {
    const std::string dir = shard[0] == '0' ? "s0" : "s1";
    const Outcome r = Study(file, std::string("--shard ") + shard + " --out " + dir);
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    EXPECT_NE(r.out.find("3 trials finished"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("merge the shards"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(tmp_ / dir / "envelope.csv")) << "a shard wrote the kind's outputs";
  }
  const Outcome merged = Fotune("merge --out merged s0 s1");
  ASSERT_EQ(merged.code, 0) << merged.out << merged.err;
  EXPECT_NE(merged.err.find("6/6 trials, 0 failed"), std::string::npos) << merged.err;

  const Outcome resumed = Study(file, "--resume --out merged");
  ASSERT_EQ(resumed.code, 0) << resumed.out << resumed.err;
  EXPECT_NE(resumed.out.find("(0 run now, 6 resumed"), std::string::npos) << resumed.out;
  for (const char* f : {"summary.json", "trials.csv", "envelope.csv"}) {
    ASSERT_TRUE(fs::exists(tmp_ / "merged" / f)) << f;
    EXPECT_EQ(ReadFile(tmp_ / "merged" / f), ReadFile(tmp_ / "full" / f)) << f;
  }
  EXPECT_EQ(LinesWith(resumed.out, "yield"), LinesWith(full.out, "yield"));
}

TEST_F(StudyCommandTest, MergingOneShardReportsTheMissingTrialsAndResumeRunsThem) {
  const std::string file = WriteStudy();
  ASSERT_EQ(Study(file, "--out full").code, 0);
  ASSERT_EQ(Study(file, "--shard 1/2 --out s1").code, 0);
  const Outcome merged = Fotune("merge --out merged s1");
  EXPECT_EQ(merged.code, 1) << merged.err;
  EXPECT_NE(merged.err.find("missing 3 trials: 0, 2, 4"), std::string::npos) << merged.err;
  EXPECT_FALSE(fs::exists(tmp_ / "merged/envelope.csv"));

  const Outcome resumed = Study(file, "--resume --out merged");
  ASSERT_EQ(resumed.code, 0) << resumed.out << resumed.err;
  EXPECT_NE(resumed.out.find("(3 run now, 3 resumed"), std::string::npos) << resumed.out;
  for (const char* f : {"summary.json", "trials.csv", "envelope.csv"}) {
    EXPECT_EQ(ReadFile(tmp_ / "merged" / f), ReadFile(tmp_ / "full" / f)) << f;
  }
}

TEST_F(StudyCommandTest, MergingDifferentStudiesIsRefusedWithExitCode2) {
  const std::string file = WriteStudy();
  ASSERT_EQ(Study(file, "--shard 0/2 --out s0").code, 0);
  json other = json::parse(ReadFile(tmp_ / "mc.json"));
  other["seed"] = 12;
  std::ofstream(tmp_ / "other.json") << other.dump(2);
  ASSERT_EQ(Study(Quote(tmp_ / "other.json"), "--shard 1/2 --out s1").code, 0);
  const Outcome merged = Fotune("merge --out merged s0 s1");
  EXPECT_EQ(merged.code, 2) << merged.err;
  EXPECT_NE(merged.err.find("fingerprint"), std::string::npos) << merged.err;
  EXPECT_FALSE(fs::exists(tmp_ / "merged/trials.jsonl"));
}

// plant_parameters_pct on an expression plant: drawn when the plant declares parameters (the
// trials differ and trials.csv has the drawn values), refused with exit 2 and its JSON path
// before any trial when it declares none.
TEST_F(StudyCommandTest, PlantUncertaintyOfAnExpressionPlantNeedsItsParameters) {
  json study = {{"name", "chain"},
                {"kind", "montecarlo"},
                {"seed", 11},
                {"case", (source_ / "studies/cases/chain_expression.json").string()},
                {"gains", (source_ / "studies/gains/paper.json").string()},
                {"horizon_s", 0.5},
                {"montecarlo",
                 {{"samples", 3},
                  {"uncertainty", {{"plant_parameters_pct", 20}}},
                  {"pass", {{"max_abs_u", 1e9}}}}}};
  std::ofstream(tmp_ / "chain.json") << study.dump(2);
  const Outcome ok = Study(Quote(tmp_ / "chain.json"), "--out chain");
  ASSERT_EQ(ok.code, 0) << ok.out << ok.err;
  const std::string csv = ReadFile(tmp_ / "chain/trials.csv");
  EXPECT_NE(csv.find("sample.plant_parameters.a,sample.plant_parameters.b"), std::string::npos)
      << csv;
  // Column by name: the drawn a and the ISE differ between the rows.
  std::istringstream rows(csv);
  std::vector<std::vector<std::string>> table;
  for (std::string line; std::getline(rows, line);) {
    std::vector<std::string> cells;
    std::istringstream cells_in(line);
    for (std::string cell; std::getline(cells_in, cell, ',');) cells.push_back(cell);
    table.push_back(cells);
  }
  ASSERT_EQ(table.size(), 4u) << csv;
  for (const char* column : {"sample.plant_parameters.a", "metrics.ise"}) {
    const auto at = std::find(table[0].begin(), table[0].end(), column);
    ASSERT_NE(at, table[0].end()) << column;
    const size_t c = static_cast<size_t>(at - table[0].begin());
    EXPECT_NE(table[1][c], table[2][c]) << column;
    EXPECT_NE(table[2][c], table[3][c]) << column;
  }

  json bare = json::parse(ReadFile(source_ / "studies/cases/chain_expression.json"));
  bare["plant"].erase("parameters");
  bare["plant"]["f"] = {"-x1 + 0.5 * sin(x1)", "x1 - x2", "-2 * x3"};
  std::ofstream(tmp_ / "bare_case.json") << bare.dump(2);
  study["case"] = (tmp_ / "bare_case.json").string();
  std::ofstream(tmp_ / "bare.json") << study.dump(2);
  const Outcome refused = Study(Quote(tmp_ / "bare.json"), "--out bare");
  EXPECT_EQ(refused.code, 2) << refused.out << refused.err;
  EXPECT_NE(refused.err.find("study.montecarlo.uncertainty.plant_parameters_pct: 20 would change "
                             "nothing: the expression plant declares no parameters"),
            std::string::npos)
      << refused.err;
  EXPECT_FALSE(fs::exists(tmp_ / "bare"));
}

// A robust objective whose uncertainty cannot apply to the case, and one given to Ceres, are
// refused before any trial: exit 2, naming the field, nothing written.
TEST_F(StudyCommandTest, RobustObjectivesThatCannotRunAreRefusedWithExitCode2) {
  json objective = {
      {"terms", {{{"metric", "ise"}}}},
      {"robust", {{"samples", 2}, {"uncertainty", {{"disturbance_frequency_pct", 10}}}}}};
  std::ofstream(tmp_ / "robust_objective.json") << objective.dump(2);
  json study = {{"name", "robust"},
                {"kind", "multistart"},
                {"case", (source_ / "studies/cases/chain_expression.json").string()},
                {"gains", (source_ / "studies/gains/paper.json").string()},
                {"space", (source_ / "studies/spaces/paper_core.json").string()},
                {"objective", (tmp_ / "robust_objective.json").string()},
                {"horizon_s", 0.5},
                {"multistart", {{"starts", 1}, {"max_evals", 2}}}};
  std::ofstream(tmp_ / "robust.json") << study.dump(2);
  const Outcome frequency = Study(Quote(tmp_ / "robust.json"), "--out robust");
  EXPECT_EQ(frequency.code, 2) << frequency.out << frequency.err;
  EXPECT_NE(frequency.err.find("objective.robust.uncertainty.disturbance_frequency_pct: 10 would "
                               "change nothing"),
            std::string::npos)
      << frequency.err;
  EXPECT_FALSE(fs::exists(tmp_ / "robust"));

  objective["robust"]["uncertainty"] = {{"x0_abs", 0.1}};
  std::ofstream(tmp_ / "robust_objective.json") << objective.dump(2);
  study["multistart"] = {{"starts", 1}, {"max_evals", 100}, {"optimizers", {"ceres"}}};
  std::ofstream(tmp_ / "robust.json") << study.dump(2);
  const Outcome ceres = Study(Quote(tmp_ / "robust.json"), "--out robust");
  EXPECT_EQ(ceres.code, 2) << ceres.out << ceres.err;
  EXPECT_NE(ceres.err.find("study.multistart.optimizers[0]: optimizer ceres: objective.robust: "),
            std::string::npos)
      << ceres.err;
  EXPECT_FALSE(fs::exists(tmp_ / "robust"));
}

// A certificate whose seed is the gain set's design seed, or with samples outside [1, 1e6], and a
// robust objective with certificate_beta outside (0, 1): exit 2 naming the field, nothing written.
TEST_F(StudyCommandTest, CertificateAndScenarioBoundRefusalsAreExitCode2) {
  json gains = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  gains["provenance"]["objective"]["definition"]["robust"] = {{"seed", 11}, {"samples", 32}};
  std::ofstream(tmp_ / "robust_gains.json") << gains.dump(2);
  json study = {
      {"name", "cert"},
      {"kind", "certificate"},
      {"seed", 11},
      {"case", (source_ / "studies/cases/paper_chua.json").string()},
      {"gains", (tmp_ / "robust_gains.json").string()},
      {"horizon_s", 0.5},
      {"certificate",
       {{"samples", 4}, {"uncertainty", {{"x0_abs", 0.1}}}, {"pass", {{"max_abs_u", 1e9}}}}}};
  std::ofstream(tmp_ / "cert.json") << study.dump(2);
  const Outcome design = Study(Quote(tmp_ / "cert.json"), "--out cert");
  EXPECT_EQ(design.code, 2) << design.out << design.err;
  EXPECT_NE(design.err.find("study.seed: 11 is the design seed of the gain set"), std::string::npos)
      << design.err;
  EXPECT_FALSE(fs::exists(tmp_ / "cert"));
  study["seed"] = 12;
  study["certificate"]["samples"] = 1000001;
  std::ofstream(tmp_ / "cert.json") << study.dump(2);
  const Outcome samples = Study(Quote(tmp_ / "cert.json"), "--out cert");
  EXPECT_EQ(samples.code, 2) << samples.out << samples.err;
  EXPECT_NE(samples.err.find("study.certificate.samples"), std::string::npos) << samples.err;
  EXPECT_FALSE(fs::exists(tmp_ / "cert"));
  study["certificate"]["samples"] = 4;  // accepted: a certified gain file, the input untouched
  std::ofstream(tmp_ / "cert.json") << study.dump(2);
  const Outcome ok = Study(Quote(tmp_ / "cert.json"), "--out cert");
  ASSERT_EQ(ok.code, 0) << ok.out << ok.err;
  EXPECT_NE(ok.out.find("certificate: 4 of 4 fresh samples pass"), std::string::npos) << ok.out;
  EXPECT_EQ(json::parse(ReadFile(
                tmp_ / "cert/certified_gains.json"))["provenance"]["certificate"]["samples"],
            4);
  EXPECT_EQ(json::parse(ReadFile(tmp_ / "robust_gains.json")), gains);

  const json objective = {
      {"terms", {{{"metric", "ise"}}}},
      {"robust", {{"samples", 2}, {"uncertainty", {{"x0_abs", 0.1}}}, {"certificate_beta", 1.5}}}};
  std::ofstream(tmp_ / "robust_objective.json") << objective.dump(2);
  const json tune = {{"name", "robust"},
                     {"kind", "multistart"},
                     {"case", (source_ / "studies/cases/paper_chua.json").string()},
                     {"gains", (source_ / "studies/gains/paper.json").string()},
                     {"space", (source_ / "studies/spaces/paper_core.json").string()},
                     {"objective", (tmp_ / "robust_objective.json").string()},
                     {"horizon_s", 0.5},
                     {"multistart", {{"starts", 1}, {"max_evals", 2}}}};
  std::ofstream(tmp_ / "robust.json") << tune.dump(2);
  const Outcome beta = Study(Quote(tmp_ / "robust.json"), "--out robust");
  EXPECT_EQ(beta.code, 2) << beta.out << beta.err;
  EXPECT_NE(beta.err.find("objective.robust.certificate_beta: 1.5 is outside (0, 1)"),
            std::string::npos)
      << beta.err;
  EXPECT_FALSE(fs::exists(tmp_ / "robust"));
}

TEST_F(StudyCommandTest, UnknownKindIsExitCode2ListingTheRegisteredKinds) {
  WriteStudy();
  json study = json::parse(ReadFile(tmp_ / "mc.json"));
  study["kind"] = "grid";
  std::ofstream(tmp_ / "grid.json") << study.dump(2);
  const Outcome r = Study(Quote(tmp_ / "grid.json"), "--out grid");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("study.kind: unknown value 'grid' (valid: multistart, sweep, montecarlo, "
                       "compare, pareto, certificate)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp_ / "grid"));
}

// With figures: the kind's gnuplot script is written beside its data and the figures exist.
TEST_F(StudyCommandTest, PlotWritesTheKindsScriptAndFigures) {
  const std::string file = WriteStudy();
  const Outcome r = Fotune("study " + file + " --quiet --threads 2 --out plotted");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const std::string script = ReadFile(tmp_ / "plotted/plots.gp");
  EXPECT_NE(script.find("set output 'envelope.png'"), std::string::npos) << script;
  EXPECT_NE(script.find("set xlabel 'metrics.ise' noenhanced"), std::string::npos) << script;
  for (const char* f : {"envelope.png", "cost_distribution.png"}) {
    EXPECT_TRUE(fs::exists(tmp_ / "plotted" / f)) << f;
    EXPECT_NE(r.out.find("wrote " + (fs::path("plotted") / f).string()), std::string::npos)
        << r.out;
  }
}

// A figure that cannot be drawn never fails a run: with a gnuplot that fails (as it does on an
// empty histogram range) the study is done, says why its figures are missing, and exits 0.
TEST_F(StudyCommandTest, AFailingGnuplotSkipsTheFiguresWithAWarning) {
  const std::string file = WriteStudy();
  const fs::path bin = tmp_ / "bin";
  fs::create_directories(bin);
  std::ofstream(bin / "gnuplot") << "#!/bin/sh\necho 'empty x range' >&2\nexit 1\n";
  fs::permissions(bin / "gnuplot", fs::perms::owner_all);
  const std::string path = std::getenv("PATH") ? std::getenv("PATH") : "";
  ::setenv("PATH", (bin.string() + ":" + path).c_str(), 1);
  const Outcome r = Fotune("study " + file + " --quiet --threads 2 --out plotted");
  ::setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.err.find("fotune study: warning: figures skipped: gnuplot failed"), std::string::npos)
      << r.err;
  EXPECT_TRUE(fs::exists(tmp_ / "plotted/summary.json"));
  EXPECT_TRUE(fs::exists(tmp_ / "plotted/plots.gp"));
  EXPECT_FALSE(fs::exists(tmp_ / "plotted/envelope.png"));
  EXPECT_EQ(r.out.find(".png"), std::string::npos) << r.out;
}

// A multistart whose every trial diverges (r_1 < 0 in the base gains, r not in the space) has
// no gain set to deploy: exit 1, said, and no best_gains.json. An optimiser that cannot take
// the study's hard constraints is refused before any trial.
TEST_F(StudyCommandTest, MultistartWithoutAFeasibleTrialFails) {
  json gains = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  gains["r"] = {-5, 30, 60};
  std::ofstream(tmp_ / "bad_gains.json") << gains.dump();
  std::ofstream(tmp_ / "space.json")
      << R"({"parameters": [{"name": "c", "lower": 0.5, "upper": 20, "scale": "log"}]})";
  json study = {{"name", "ms_cli"},
                {"kind", "multistart"},
                {"case", (source_ / "studies/cases/paper_chua.json").string()},
                {"gains", (tmp_ / "bad_gains.json").string()},
                {"space", (tmp_ / "space.json").string()},
                {"multistart", {{"starts", 2}, {"max_evals", 3}}}};
  std::ofstream(tmp_ / "ms.json") << study.dump(2);
  const Outcome r = Study(Quote(tmp_ / "ms.json"), "--out ms");
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("FAILED: no trial is feasible"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(tmp_ / "ms/best_gains.json"));

  study["gains"] = (source_ / "studies/gains/paper.json").string();
  study["multistart"]["optimizers"] = {"nlopt:LN_COBYLA", "nlopt:LN_BOBYQA"};
  study["multistart"]["conditions"] = "ab";
  std::ofstream(tmp_ / "ms.json") << study.dump(2);
  const Outcome bobyqa = Study(Quote(tmp_ / "ms.json"), "--out ms2");
  EXPECT_EQ(bobyqa.code, 2) << bobyqa.out << bobyqa.err;
  EXPECT_NE(bobyqa.err.find("study.multistart.optimizers[1]: optimizer: nlopt:LN_BOBYQA does not "
                            "take hard constraints"),
            std::string::npos)
      << bobyqa.err;
  EXPECT_FALSE(fs::exists(tmp_ / "ms2"));
}

// An --out that cannot hold a study is bad input (exit 2 naming --out), not an internal error.
TEST_F(StudyCommandTest, UnusableOutputDirectoriesAreBadInput) {
  const std::string file = WriteStudy();
  std::ofstream(tmp_ / "a_file") << "x";
  for (const auto& [out, message] : std::vector<std::pair<std::string, std::string>>{
           {Quote(tmp_ / "a_file"), "is a file, not a directory"},
           {"''", "--out: must not be empty"},
           {Quote(tmp_ / "a_file" / "below"), "cannot create it"}}) {
    const Outcome r = Study(file, "--out " + out);
    EXPECT_EQ(r.code, 2) << out << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
  }
}

// A compare whose every sample diverges still summarises (yield 0, no median): no internal
// error after the results were written.
TEST_F(StudyCommandTest, CompareWithoutASampleThatReachesTSummarises) {
  json gains = json::parse(ReadFile(source_ / "studies/gains/paper.json"));
  gains["r"] = {-5, 30, 60};
  std::ofstream(tmp_ / "bad_gains.json") << gains.dump();
  const json study = {{"name", "cmp_div"},
                      {"kind", "compare"},
                      {"case", (source_ / "studies/cases/paper_chua.json").string()},
                      {"gains", (tmp_ / "bad_gains.json").string()},
                      {"compare",
                       {{"samples", 2},
                        {"uncertainty", {{"x0_abs", 0.1}}},
                        {"variants", {{{"name", "a"}}, {{"name", "b"}, {"filter", "linear"}}}}}}};
  std::ofstream(tmp_ / "cmp.json") << study.dump(2);
  const Outcome r = Study(Quote(tmp_ / "cmp.json"), "--out cmp");
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("a: yield 0.0000"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("median ISE n/a (no sample reached T)"), std::string::npos) << r.out;
}

// A build without MPI launched as ranks of a job (the launcher's environment, faked) refuses to
// run: K copies of the whole study would fight over one directory.
TEST_F(StudyCommandTest, ABuildWithoutMpiRefusesToRunAsOneOfSeveralRanks) {
#if FOTUNE_HAVE_MPI
  GTEST_SKIP() << "this build has MPI: mpi_study_test covers runs under mpirun";
#else
  const std::string file = WriteStudy();
  const Outcome root = Fotune("study " + file + " --quiet --out ranks",
                              "OMPI_COMM_WORLD_SIZE=2 OMPI_COMM_WORLD_RANK=0");
  EXPECT_EQ(root.code, 2) << root.out << root.err;
  EXPECT_NE(root.err.find("this fotune was built without MPI, but runs as rank 0 of 2"),
            std::string::npos)
      << root.err;
  const Outcome worker =
      Fotune("study " + file + " --quiet --out ranks", "SLURM_STEP_NUM_TASKS=3 SLURM_PROCID=2");
  EXPECT_EQ(worker.code, 2) << worker.out << worker.err;
  EXPECT_EQ(worker.err, "");  // rank 0 reports it
  EXPECT_FALSE(fs::exists(tmp_ / "ranks"));
#endif
}

}  // namespace
}  // namespace fotune
