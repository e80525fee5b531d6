#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "studies/engine/engine.h"
#include "studies/kinds/gnuplot_script.h"
#include "studies/kinds/stats.h"
#include "studies/kinds/study_file.h"
#include "tests/source_path.h"
#include "tuning/problem.h"
#include "tuning/robust.h"

namespace fotune::studies {
namespace {

namespace fs = std::filesystem;

using fotune::test_support::Source;

nlohmann::json ReadJsonFileForTest(const std::string& file) {
  return nlohmann::json::parse(std::ifstream(file));
}

// A study file in a temporary folder that refers to the shipped case and gains.
class StudyFiles : public testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() / ("fotune_kinds_" + std::to_string(::getpid()) + "_" +
                                     testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, nlohmann::json j) {
    if (!j.contains("case")) j["case"] = Source("studies/cases/paper_chua.json");
    if (!j.contains("gains")) j["gains"] = Source("studies/gains/paper.json");
    const fs::path p = dir_ / name;
    std::ofstream(p) << j.dump(2);
    return p.string();
  }

  nlohmann::json MonteCarlo(nlohmann::json pass) {
    return {{"name", "mc"},
            {"kind", "montecarlo"},
            {"seed", 3},
            {"horizon_s", 2.0},
            {"montecarlo",
             {{"samples", 6},
              {"uncertainty", {{"x0_abs", 0.1}, {"alpha", {0.96, 1.0}}}},
              {"pass", pass}}}};
  }

  // A compare study of `variants` over 1 s, on the draws of MonteCarlo's uncertainty.
  nlohmann::json Compare(nlohmann::json variants) {
    nlohmann::json j = MonteCarlo({{"max_abs_s1_tail", 0.3}});
    j["name"] = "cmp";
    j["kind"] = "compare";
    j["horizon_s"] = 1.0;
    j["compare"] = j["montecarlo"];
    j["compare"]["samples"] = 4;
    j["compare"]["variants"] = std::move(variants);
    j.erase("montecarlo");
    return j;
  }

  // LoadStudy refuses `j` with a message that contains `fragment`.
  void ExpectRefused(nlohmann::json j, const std::string& fragment) {
    try {
      LoadStudy(Write("bad.json", j));
      ADD_FAILURE() << "accepted " << j.dump();
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  }

  EngineResult Run(const std::string& file, int threads, const std::string& out) {
    const LoadedStudy s = LoadStudy(file);
    EngineOptions o;
    o.out_dir = (dir_ / out).string();
    o.threads = threads;
    o.quiet = true;
    o.sync = false;
    return RunStudy(s.study, o);
  }

  fs::path dir_;
};

TEST(Wilson, IntervalsOfKnownProportions) {
  // Wilson 95% for 50/100: 0.40383 .. 0.59617.
  auto [lo, hi] = WilsonInterval(50, 100);
  EXPECT_NEAR(lo, 0.40383, 5e-5);
  EXPECT_NEAR(hi, 0.59617, 5e-5);
  // All pass: upper 1, lower n / (n + z^2).
  const double z2 = 1.959963984540054 * 1.959963984540054;
  std::tie(lo, hi) = WilsonInterval(256, 256);
  EXPECT_NEAR(lo, 256.0 / (256.0 + z2), 1e-12);
  EXPECT_DOUBLE_EQ(hi, 1.0);
  std::tie(lo, hi) = WilsonInterval(0, 40);
  EXPECT_DOUBLE_EQ(lo, 0.0);
  EXPECT_NEAR(hi, z2 / (40.0 + z2), 1e-12);
  EXPECT_THROW(WilsonInterval(0, 0), std::invalid_argument);
}

TEST(Stats, QuantilesInterpolateBetweenOrderStatistics) {
  const std::vector<double> v = {4, 1, 3, 2};  // sorted 1 2 3 4
  EXPECT_DOUBLE_EQ(Quantile(v, 0), 1.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 1), 4.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.25), 1.75);  // position 0.75
  EXPECT_TRUE(std::isnan(Quantile({}, 0.5)));
  const nlohmann::json s = Spread(v);
  EXPECT_EQ(s["count"].get<int>(), 4);
  EXPECT_DOUBLE_EQ(s["mean"].get<double>(), 2.5);
  EXPECT_DOUBLE_EQ(s["std"].get<double>(), std::sqrt(5.0 / 3.0));
  EXPECT_DOUBLE_EQ(Spread({7})["std"].get<double>(), 0.0);
  EXPECT_TRUE(Spread({}).is_null());
}

TEST(Gnuplot, QuotedStringsCannotEndTheLiteral) {
  EXPECT_EQ(GnuplotQuoted("c[0]"), "'c[0]'");
  EXPECT_EQ(GnuplotQuoted("it's"), "'it''s'");
  EXPECT_EQ(GnuplotQuoted("a'\nsystem('touch x')\r"), "'a'' system(''touch x'') '");
}

// The convergence figure reads the evaluation, cost and feasibility columns it is given, marks
// the infeasible ones apart and restarts the best-so-far line at evaluation 1.
TEST(Gnuplot, ConvergenceScriptReadsTheGivenColumns) {
  GnuplotFigures f;
  AddConvergenceFigure({"it's.csv", 2, 3, 5, "title"}, f);
  EXPECT_EQ(f.files, std::vector<std::string>{"convergence.png"});
  for (const char* part :
       {"set output 'convergence.png'", "stats 'it''s.csv' skip 1 using 3 nooutput",
        "if (STATS_min > 0) { set logscale y }",
        "'it''s.csv' skip 1 using 2:($5 == 1 ? $3 : 1/0) with points",
        "'it''s.csv' skip 1 using 2:($5 == 1 ? 1/0 : $3) with points",
        "best = ($2 == 1 ? 1e300 : best), best = ($5 == 1 && $3 < best ? $3 : best)"}) {
    EXPECT_NE(f.script.find(part), std::string::npos) << part << "\n" << f.script;
  }
}

TEST(Gnuplot, OverlayScriptPlotsS1AndUOfEveryCurve) {
  GnuplotFigures f;
  AddOverlayFigure({{"a.csv", 10, 9, "base"}, {"b.csv", 4, 5, "tuned"}}, "t", f);
  EXPECT_EQ(f.files, std::vector<std::string>{"overlay.png"});
  const size_t s1 = f.script.find("set ylabel 'S_1 = y - y_d'");
  const size_t u = f.script.find("set ylabel 'u'");
  ASSERT_NE(s1, std::string::npos);
  ASSERT_NE(u, std::string::npos);
  EXPECT_LT(s1, u);
  // The S_1 panel plots the S_1 columns, the u panel the u columns.
  const std::string s1_panel = f.script.substr(s1, u - s1), u_panel = f.script.substr(u);
  EXPECT_NE(s1_panel.find("'a.csv' skip 1 using 1:10 with lines lw 1.5 title 'base'"),
            std::string::npos)
      << f.script;
  EXPECT_NE(s1_panel.find("'b.csv' skip 1 using 1:4 with lines"), std::string::npos);
  EXPECT_NE(u_panel.find("'a.csv' skip 1 using 1:9 with lines"), std::string::npos);
  EXPECT_NE(u_panel.find("'b.csv' skip 1 using 1:5 with lines lw 1.5 title 'tuned'"),
            std::string::npos);
}

TEST_F(StudyFiles, MonteCarloYieldOnCasesWithKnownAnswers) {
  // A spec nothing can meet (|u| <= 1e-6 while |u(0)| is about 84) and one everything meets.
  const EngineResult none = Run(Write("none.json", MonteCarlo({{"max_abs_u", 1e-6}})), 2, "none");
  EXPECT_EQ(none.summary["result"]["passed"].get<int>(), 0);
  EXPECT_DOUBLE_EQ(none.summary["result"]["yield"].get<double>(), 0.0);
  const EngineResult all = Run(Write("all.json", MonteCarlo({{"max_abs_u", 1e9}})), 2, "all");
  EXPECT_EQ(all.summary["result"]["passed"].get<int>(), 6);
  EXPECT_DOUBLE_EQ(all.summary["result"]["yield"].get<double>(), 1.0);
  const auto [lo, hi] = WilsonInterval(6, 6);
  EXPECT_DOUBLE_EQ(all.summary["result"]["yield_ci95"][0].get<double>(), lo);
  EXPECT_DOUBLE_EQ(all.summary["result"]["yield_ci95"][1].get<double>(), hi);
  // Same draws in both (same seed): the samples' metrics agree.
  EXPECT_EQ(none.trials[3]->result["metrics"]["ise"], all.trials[3]->result["metrics"]["ise"]);
}

TEST_F(StudyFiles, MonteCarloIsBitwiseEqualAtOneAndTwoThreads) {
  const std::string f = Write("mc.json", MonteCarlo({{"max_abs_s1_tail", 0.3}}));
  const EngineResult a = Run(f, 1, "one"), b = Run(f, 2, "two");
  EXPECT_EQ(a.summary.dump(), b.summary.dump());
  for (size_t k = 0; k < a.trials.size(); ++k) {
    EXPECT_EQ(a.trials[k]->result.dump(), b.trials[k]->result.dump()) << k;
  }
  // The draws differ between samples.
  EXPECT_NE(a.trials[0]->result["sample"]["alpha"], a.trials[1]->result["sample"]["alpha"]);
}

// A Monte Carlo study of the shipped expression plant with named parameters (chain_expression:
// a, b, c; string disturbances, d_2 with amplitude 0.3) over 1 s.
nlohmann::json ChainMonteCarlo(nlohmann::json uncertainty) {
  return {
      {"name", "chain"},
      {"kind", "montecarlo"},
      {"seed", 5},
      {"horizon_s", 1.0},
      {"case", Source("studies/cases/chain_expression.json")},
      {"montecarlo",
       {{"samples", 4}, {"uncertainty", std::move(uncertainty)}, {"pass", {{"max_abs_u", 1e9}}}}}};
}

// plant_parameters_pct draws each named parameter of an expression plant (each its own factor);
// disturbance_amplitude_pct the amplitude of string disturbances; reference_*_pct the reference.
// Every drawn value is in the trial's sample and changes the run.
TEST_F(StudyFiles, ExpressionPlantUncertaintyIsDrawnAndChangesTheRuns) {
  const EngineResult nominal =
      Run(Write("nominal.json", ChainMonteCarlo(nlohmann::json::object())), 2, "nominal");
  const double nominal_ise = nominal.trials[0]->result["metrics"]["ise"].get<double>();
  EXPECT_EQ(nominal.trials[1]->result["metrics"]["ise"].get<double>(), nominal_ise);
  const nlohmann::json& nominal_sample = nominal.trials[0]->result["sample"];
  EXPECT_EQ(nominal_sample["plant_parameters"],
            nlohmann::json({{"a", 1.0}, {"b", 0.5}, {"c", 2.0}}));
  EXPECT_EQ(nominal_sample["disturbances"]["amplitude"], nlohmann::json({1.0, 0.3, 1.0}));
  EXPECT_TRUE(nominal_sample["disturbances"]["frequency_rad_s"][1].is_null());

  struct Entry {
    const char* key;
    const char* sample_field;  // a JSON pointer into the trial's sample
  };
  for (const Entry& e : {Entry{"plant_parameters_pct", "/plant_parameters/a"},
                         Entry{"disturbance_amplitude_pct", "/disturbances/amplitude/1"},
                         Entry{"reference_amplitude_pct", "/reference/amplitude"},
                         Entry{"reference_frequency_pct", "/reference/frequency_rad_s"}}) {
    const EngineResult r =
        Run(Write(std::string(e.key) + ".json", ChainMonteCarlo({{e.key, 20}})), 2, e.key);
    const nlohmann::json::json_pointer field(e.sample_field);
    const double nominal_value = nominal_sample[field].get<double>();
    for (size_t k = 0; k < r.trials.size(); ++k) {
      ASSERT_TRUE(r.trials[k] && r.trials[k]->ok) << e.key << " " << k;
      const nlohmann::json& t = r.trials[k]->result;
      const double drawn = t["sample"][field].get<double>();
      EXPECT_NE(drawn, nominal_value) << e.key << " " << k;
      EXPECT_LE(std::abs(drawn / nominal_value - 1), 0.2) << e.key << " " << k;
      EXPECT_NE(t["metrics"]["ise"].get<double>(), nominal_ise) << e.key << " " << k;
    }
    EXPECT_NE(r.trials[0]->result["sample"][field], r.trials[1]->result["sample"][field]) << e.key;
  }
  // Each parameter has its own factor.
  const EngineResult p =
      Run(Write("p.json", ChainMonteCarlo({{"plant_parameters_pct", 20}})), 2, "p");
  const nlohmann::json& drawn = p.trials[0]->result["sample"]["plant_parameters"];
  EXPECT_NE(drawn["a"].get<double>() / 1.0, drawn["b"].get<double>() / 0.5);
}

TEST_F(StudyFiles, ExpressionPlantMonteCarloIsBitwiseEqualAtOneAndTwoThreads) {
  const std::string f = Write("chain.json", ChainMonteCarlo({{"plant_parameters_pct", 10},
                                                             {"disturbance_amplitude_pct", 30},
                                                             {"reference_frequency_pct", 5},
                                                             {"x0_abs", 0.1}}));
  const EngineResult a = Run(f, 1, "one"), b = Run(f, 2, "two");
  EXPECT_EQ(a.summary.dump(), b.summary.dump());
  for (size_t k = 0; k < a.trials.size(); ++k) {
    EXPECT_EQ(a.trials[k]->result.dump(), b.trials[k]->result.dump()) << k;
  }
}

// An uncertainty entry that cannot change the case is refused when the study is loaded, naming
// its JSON path.
// A robust objective's draw i is the case that trial i of a montecarlo study with the same seed
// and uncertainty runs (docs/files.md): the scenario seeds are the engine's trial seeds.
TEST(RobustScenarios, DrawIIsTheCaseOfMontecarloTrialI) {
  const io::CaseSpec base = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  const tuning::Objective objective = tuning::Objective::FromJson(nlohmann::json::parse(R"({
      "terms": [{"metric": "ise"}],
      "robust": {"samples": 3, "seed": 11, "include_nominal": false,
                 "uncertainty": {"x0_abs": 0.2, "plant_parameters_pct": 10}}})"));
  const std::vector<io::CaseSpec> scenarios = tuning::MakeScenarios(*objective.robust(), base);
  ASSERT_EQ(scenarios.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    nlohmann::json desc;
    const io::CaseSpec trial =
        tuning::Perturb(base, objective.robust()->uncertainty, studies::TrialSeed(11, i), desc);
    EXPECT_EQ(scenarios[static_cast<size_t>(i)].x0, trial.x0) << i;
    EXPECT_EQ(scenarios[static_cast<size_t>(i)].plant.parameters(), trial.plant.parameters()) << i;
  }
  EXPECT_NE(scenarios[0].x0, scenarios[1].x0);
}

TEST_F(StudyFiles, UncertaintyThatCannotApplyIsRefusedWithItsJsonPath) {
  nlohmann::json bare = ReadJsonFileForTest(Source("studies/cases/chain_expression.json"));
  bare["plant"].erase("parameters");
  bare["plant"]["f"] = {"-x1 + 0.5 * sin(x1)", "x1 - x2", "-2 * x3"};
  const fs::path bare_case = dir_ / "bare.json";
  std::ofstream(bare_case) << bare.dump(2);
  struct Refusal {
    nlohmann::json study;
    std::string message;
  };
  nlohmann::json no_parameters = ChainMonteCarlo({{"plant_parameters_pct", 10}});
  no_parameters["case"] = bare_case.string();
  nlohmann::json compare = Compare({{{"name", "a"}}, {{"name", "b"}}});
  compare["compare"]["uncertainty"] = {{"disturbance_phase_rad", 1}};
  compare["case"] = Source("studies/cases/chain_expression.json");
  for (const Refusal& r : {
           Refusal{no_parameters,
                   "study.montecarlo.uncertainty.plant_parameters_pct: 10 would change nothing: "
                   "the expression plant declares no parameters"},
           Refusal{ChainMonteCarlo({{"disturbance_frequency_pct", 10}}),
                   "study.montecarlo.uncertainty.disturbance_frequency_pct: 10 would change "
                   "nothing: no disturbance is a sinusoid"},
           Refusal{compare, "study.compare.uncertainty.disturbance_phase_rad: 1 would change"},
       }) {
    try {
      LoadStudy(Write("refused.json", r.study));
      ADD_FAILURE() << "accepted: " << r.message;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(r.message), std::string::npos) << e.what();
    }
  }
  // Zero entries are no uncertainty, not an error.
  EXPECT_NO_THROW(
      LoadStudy(Write("zero.json", ChainMonteCarlo({{"disturbance_frequency_pct", 0}}))));
}

// The kind's summary line is the yield with its Wilson interval; null or partial results give none.
TEST_F(StudyFiles, MonteCarloSummaryLineAndFigures) {
  const std::string f = Write("mc.json", MonteCarlo({{"max_abs_u", 1e9}}));
  const LoadedStudy s = LoadStudy(f);
  const EngineResult r = Run(f, 2, "mc");
  const auto [lo, hi] = WilsonInterval(6, 6);
  const std::vector<std::string> lines = s.summary_lines(r.summary["result"]);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], fmt::format("yield 1.0000 (95% CI [{:.4f}, {:.4f}]) over 6 samples", lo, hi));
  EXPECT_TRUE(s.summary_lines(nlohmann::json()).empty());
  EXPECT_TRUE(s.summary_lines(nlohmann::json{{"samples", 0}}).empty());
  const GnuplotFigures figures = s.figures(dir_ / "mc", r.summary);
  EXPECT_EQ(figures.files, (std::vector<std::string>{"envelope.png", "cost_distribution.png"}));
  // The envelope draws the min-max band under the 5-95% one; a pass bound that is not on S_1 is
  // named in the title.
  EXPECT_NE(figures.script.find("set output 'envelope.png'"), std::string::npos);
  EXPECT_NE(figures.script.find("'envelope.csv' skip 1 using 1:2:6 with filledcurves"),
            std::string::npos)
      << figures.script;
  EXPECT_NE(figures.script.find("(pass also needs max_abs_u <= 1e+09)"), std::string::npos)
      << figures.script;
  // The histogram reads the column of metrics.ise in trials.csv.
  const int column = TrialsCsvColumn(dir_ / "mc", "metrics.ise");
  EXPECT_GT(column, 4);
  EXPECT_NE(figures.script.find(fmt::format("using (bin(${})):(1.0)", column)), std::string::npos)
      << figures.script;
  EXPECT_EQ(TrialsCsvColumn(dir_ / "mc", "no_such_column"), 0);
}

TEST_F(StudyFiles, CompareRunsEveryVariantOnTheSameDraws) {
  const std::string f = Write(
      "cmp.json", Compare({{{"name", "nonlinear"}}, {{"name", "linear"}, {"filter", "linear"}}}));
  const LoadedStudy s = LoadStudy(f);
  EXPECT_EQ(s.kind, "compare");
  const EngineResult r = Run(f, 2, "cmp");
  const nlohmann::json& result = r.summary["result"];
  for (const char* name : {"nonlinear", "linear"}) {
    ASSERT_TRUE(result.contains(name)) << name;
    EXPECT_EQ(result[name]["samples"].get<int>(), 4) << name;
    const double yield = result[name]["yield"].get<double>();
    const double lo = result[name]["yield_ci95"][0].get<double>();
    const double hi = result[name]["yield_ci95"][1].get<double>();
    EXPECT_GE(yield, 0.0);
    EXPECT_LE(yield, 1.0);
    EXPECT_LE(0.0, lo);
    EXPECT_LE(lo, yield);
    EXPECT_LE(yield, hi);
    EXPECT_LE(hi, 1.0);
    for (size_t k = 0; k < r.trials.size(); ++k) {
      ASSERT_TRUE(r.trials[k] && r.trials[k]->ok) << k;
      EXPECT_TRUE(r.trials[k]->result["variants"].contains(name)) << k;
    }
  }
  // The filters give different runs of the same draw, and different summaries.
  for (size_t k = 0; k < r.trials.size(); ++k) {
    const nlohmann::json& v = r.trials[k]->result["variants"];
    EXPECT_NE(v["nonlinear"]["metrics"]["ise"], v["linear"]["metrics"]["ise"]) << k;
  }
  EXPECT_NE(result["nonlinear"]["metrics"]["ise"]["median"],
            result["linear"]["metrics"]["ise"]["median"]);
  EXPECT_NE(result["nonlinear"]["envelope"], result["linear"]["envelope"]);

  const std::vector<std::string> files =
      s.write_outputs(dir_ / "cmp", r.summary, r.trials, r.finished);
  EXPECT_EQ(files, (std::vector<std::string>{(dir_ / "cmp/envelope_nonlinear.csv").string(),
                                             (dir_ / "cmp/envelope_linear.csv").string()}));
  for (const auto& file : files) EXPECT_TRUE(fs::exists(file)) << file;
  // One line per variant, by name.
  const std::vector<std::string> lines = s.summary_lines(result);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].rfind("linear: yield ", 0), 0u) << lines[0];
  EXPECT_EQ(lines[1].rfind("nonlinear: yield ", 0), 0u) << lines[1];
  // envelopes.png: each variant's band (q05 to q95) and median, and the tail bound +-0.3 from
  // T/2 = 0.5 s on.
  const GnuplotFigures figures = s.figures(dir_ / "cmp", r.summary);
  EXPECT_EQ(figures.files, std::vector<std::string>{"envelopes.png"});
  for (const char* part :
       {"'envelope_nonlinear.csv' skip 1 using 1:3:5 with filledcurves",
        "'envelope_linear.csv' skip 1 using 1:4 with lines", "pass1(x) = x >= 0.5 ? 0.3 : 1/0",
        "-pass1(x) with lines", "'pass: |S_1| <= 0.3 (max_abs_s1_tail)'"}) {
    EXPECT_NE(figures.script.find(part), std::string::npos) << part << "\n" << figures.script;
  }
}

// Two variants that are the same controller give the same runs and summaries, and each is the
// montecarlo study of the same draws.
TEST_F(StudyFiles, CompareOfIdenticalVariantsMatchesMonteCarlo) {
  const EngineResult r =
      Run(Write("cmp.json", Compare({{{"name", "a"}}, {{"name", "b"}}})), 2, "cmp");
  const nlohmann::json& result = r.summary["result"];
  ASSERT_TRUE(result.contains("a") && result.contains("b"));
  EXPECT_EQ(result["a"].dump(), result["b"].dump());
  for (size_t k = 0; k < r.trials.size(); ++k) {
    ASSERT_TRUE(r.trials[k] && r.trials[k]->ok) << k;
    const nlohmann::json& v = r.trials[k]->result["variants"];
    EXPECT_EQ(v["a"].dump(), v["b"].dump()) << k;
  }
  nlohmann::json mc = MonteCarlo({{"max_abs_s1_tail", 0.3}});
  mc["horizon_s"] = 1.0;
  mc["montecarlo"]["samples"] = 4;
  const EngineResult m = Run(Write("mc.json", mc), 2, "mc");
  EXPECT_EQ(m.summary["result"].dump(), result["a"].dump());
}

TEST_F(StudyFiles, CompareNeedsTwoVariantsAndAPositiveEnvelopeStep) {
  ExpectRefused(Compare({{{"name", "a"}}}),
                "study.compare.variants: must list at least two variants");
  nlohmann::json j = Compare({{{"name", "a"}}, {{"name", "b"}}});
  j["compare"]["envelope_dt_s"] = 0;
  ExpectRefused(j, "study.compare.envelope_dt_s: must be > 0");
  j = Compare({{{"name", "a"}}, {{"name", "b"}, {"filter", "cubic"}}});
  ExpectRefused(j, "study.compare.variants[1].filter: unknown value 'cubic'");
}

// The fingerprint covers the files a study refers to: an edited case file (here a new x0) is a
// new study, and --resume into the old directory is refused; an unchanged copy keeps it.
TEST_F(StudyFiles, EditingAReferencedFileChangesTheFingerprint) {
  nlohmann::json case_json;
  std::ifstream(Source("studies/cases/paper_chua.json")) >> case_json;
  const fs::path case_file = dir_ / "case.json";
  std::ofstream(case_file) << case_json.dump(2);
  nlohmann::json study = MonteCarlo({{"max_abs_u", 1e9}});
  study["case"] = case_file.string();
  const std::string f = Write("mc.json", study);
  const std::string before = LoadStudy(f).study.definition.dump();
  const EngineResult first = Run(f, 2, "out");

  std::ofstream(case_file) << case_json.dump();  // same JSON, other formatting
  EXPECT_EQ(LoadStudy(f).study.definition.dump(), before);

  case_json["x0"][0] = 0.7;
  std::ofstream(case_file) << case_json.dump(2);
  const LoadedStudy edited = LoadStudy(f);
  EXPECT_NE(edited.study.definition.dump(), before);
  EngineOptions o;
  o.out_dir = (dir_ / "out").string();
  o.resume = true;
  o.quiet = true;
  o.sync = false;
  try {
    RunStudy(edited.study, o);
    ADD_FAILURE() << "resume with an edited case file was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(first.header.fingerprint), std::string::npos) << e.what();
  }
}

TEST_F(StudyFiles, SweepCoversTheGridWithEveryMargin) {
  const std::string f =
      Write("sweep.json", {{"kind", "sweep"},
                           {"horizon_s", 1.0},
                           {"space", Source("studies/spaces/paper_core.json")},
                           {"sweep", {{"axes", {{{"coordinate", "c[0]"}, {"points", 3}}}}}}});
  const EngineResult r = Run(f, 2, "sweep");
  ASSERT_EQ(r.trials.size(), 3u);
  const double c0 = r.trials[0]->result["coordinates"]["c[0]"].get<double>();
  const double c2 = r.trials[2]->result["coordinates"]["c[0]"].get<double>();
  EXPECT_LT(c0, c2);
  EXPECT_EQ(r.trials[1]->result["margins"].size(), 7u);  // H, ab1..3, bb1..3
  EXPECT_LT(r.trials[1]->result["raw_margins"]["H"].get<double>(), 0.0);
  // c[0] has a log scale: a logarithmic x axis.
  const GnuplotFigures curve = LoadStudy(f).figures(dir_ / "sweep", r.summary);
  EXPECT_NE(curve.script.find("set xlabel 'c[0] (log axis)' noenhanced\nset logscale x"),
            std::string::npos)
      << curve.script;
  // A negative log-scaled coordinate (an observer pole) is drawn as -value on a log axis, a
  // linear one on a linear axis.
  const LoadedStudy grid = LoadStudy(
      Write("grid.json", {{"kind", "sweep"},
                          {"horizon_s", 1.0},
                          {"space", Source("studies/spaces/paper_core.json")},
                          {"sweep",
                           {{"axes",
                             {{{"coordinate", "observer_poles.real[0]"}, {"points", 2}},
                              {{"coordinate", "observer_poles.pairs[0].im"}, {"points", 2}}}}}}}));
  const GnuplotFigures maps = grid.figures(dir_ / "grid", nlohmann::json::object());
  EXPECT_EQ(maps.files,
            (std::vector<std::string>{"heatmap_cost.png", "heatmap_smallest_margin.png"}));
  for (const char* part :
       {"set xlabel '-observer_poles.real[0] (log axis)' noenhanced",
        "set logscale x\nunset logscale y\n",
        "splot 'sweep_grid.csv' skip 1 using (-$1):2:3 with pm3d", "using (-$1):2:4 with pm3d"}) {
    EXPECT_NE(maps.script.find(part), std::string::npos) << part << "\n" << maps.script;
  }
}

// Every trial moves away from its random start and improves on it, and the optimum it reports
// is what the study's problem gives at the reported point: simulating the trial's x again
// reproduces its cost bit for bit.
TEST_F(StudyFiles, MultistartTrialsImproveOnTheirStartsAndReproduceTheirCosts) {
  const std::string f =
      Write("ms.json",
            {{"kind", "multistart"},
             {"horizon_s", 1.0},
             {"space", Source("studies/spaces/paper_core.json")},
             {"multistart",
              {{"starts", 2}, {"optimizers", {"nlopt:LN_COBYLA", "ceres"}}, {"max_evals", 40}}}});
  const EngineResult r = Run(f, 2, "ms");
  ASSERT_TRUE(r.trials[0] && r.trials[0]->ok) << (r.trials[0] ? r.trials[0]->error : "missing");
  ASSERT_TRUE(r.trials[1] && r.trials[1]->ok) << (r.trials[1] ? r.trials[1]->error : "missing");
  EXPECT_EQ(r.trials[0]->result["optimizer"], "nlopt:LN_COBYLA");
  EXPECT_EQ(r.trials[1]->result["optimizer"], "ceres");

  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = 1.0;
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const tuning::TuningProblem problem(
      spec, tuning::Space::Load(Source("studies/spaces/paper_core.json"), gains),
      tuning::Objective(), tuning::ConstraintOptions{});
  int best = -1;
  for (int k = 0; k < 2; ++k) {
    const nlohmann::json& t = r.trials[k]->result;
    EXPECT_LT(t["cost"].get<double>(), t["start_cost"].get<double>()) << k;
    EXPECT_GT(t["evaluations"].get<int>(), 1) << k;
    tuning::TuningProblem::Workspace ws;
    const tuning::Evaluation again = problem.Evaluate(t["x"].get<std::vector<double>>(), ws);
    EXPECT_EQ(again.cost, t["cost"].get<double>()) << k;
    EXPECT_EQ(again.feasible, t["feasible"].get<bool>()) << k;
    if (t["feasible"].get<bool>() &&
        (best < 0 || t["cost"].get<double>() < r.trials[best]->result["cost"].get<double>())) {
      best = k;
    }
  }
  ASSERT_GE(best, 0);
  EXPECT_EQ(r.summary["result"]["best_trial"].get<int>(), best);
  EXPECT_FALSE(r.summary["result"]["best"].contains("history"));  // convergence.csv has it

  // convergence.csv: every evaluation of every trial (its history: cost, feasibility), a blank
  // line after each trial; the figures read it and trials.csv's cost on a log axis.
  const LoadedStudy s = LoadStudy(f);
  s.write_outputs(dir_ / "ms", r.summary, r.trials, r.finished);
  std::ifstream csv(dir_ / "ms/convergence.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "trial,evaluation,cost,feasible");
  for (int k = 0; k < 2; ++k) {
    const nlohmann::json& history = r.trials[k]->result["history"];
    ASSERT_EQ(static_cast<int>(history.size()), r.trials[k]->result["evaluations"].get<int>());
    for (size_t e = 0; e < history.size(); ++e) {
      ASSERT_TRUE(std::getline(csv, line));
      EXPECT_EQ(line, fmt::format("{},{},{:.17g},{}", k, e + 1, history[e][0].get<double>(),
                                  history[e][1].get<bool>() ? 1 : 0));
    }
    ASSERT_TRUE(std::getline(csv, line));
    EXPECT_EQ(line, "");
  }
  const GnuplotFigures figures = s.figures(dir_ / "ms", r.summary);
  EXPECT_EQ(figures.files, (std::vector<std::string>{"cost_distribution.png", "convergence.png"}));
  const int cost = TrialsCsvColumn(dir_ / "ms", "cost");
  EXPECT_GT(cost, 4);
  // The cost histogram counts feasible and infeasible trials apart, on the same bins.
  const int feasible = TrialsCsvColumn(dir_ / "ms", "feasible");
  EXPECT_GT(feasible, 4);
  for (const std::string& part :
       {fmt::format("using (bin(lg(${}))):(strcol({}) eq 'true' ? 1.0 : 0.0) smooth frequency",
                    cost, feasible),
        fmt::format("using (bin(lg(${}))):(strcol({}) eq 'true' ? 0.0 : 1.0) smooth frequency",
                    cost, feasible),
        std::string("title 'feasible = true'"), std::string("title 'feasible = false'"),
        std::string("set logscale x\n"), std::string("with boxxyerror"),
        std::string("'convergence.csv' skip 1 using 2:($4 == 1 ? $3 : 1/0)")}) {
    EXPECT_NE(figures.script.find(part), std::string::npos) << part << "\n" << figures.script;
  }
}

// start_spread shrinks the box of the random starts around the base point: tiny, every start
// is the base point's cost; 1 is the whole box, the same draws as without the key.
TEST_F(StudyFiles, MultistartStartSpreadDrawsAroundTheBase) {
  nlohmann::json j = {{"kind", "multistart"},
                      {"horizon_s", 0.5},
                      {"space", Source("studies/spaces/paper_core.json")},
                      {"multistart", {{"starts", 2}, {"max_evals", 2}}}};
  const EngineResult whole = Run(Write("a.json", j), 2, "a");
  j["multistart"]["start_spread"] = 1.0;
  const EngineResult one = Run(Write("b.json", j), 2, "b");
  j["multistart"]["start_spread"] = 1e-12;
  const EngineResult tiny = Run(Write("c.json", j), 2, "c");
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/paper_chua.json"));
  spec.solver.final_time_s = 0.5;
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  const tuning::Space space = tuning::Space::Load(Source("studies/spaces/paper_core.json"), gains);
  const tuning::TuningProblem problem(spec, space, tuning::Objective(),
                                      tuning::ConstraintOptions{});
  tuning::TuningProblem::Workspace ws;
  const double base_cost = problem.Evaluate(space.Clamp(space.FromGains(gains)), ws).cost;
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(whole.trials[k]->result["start_cost"], one.trials[k]->result["start_cost"]) << k;
    EXPECT_NE(whole.trials[k]->result["start_cost"].get<double>(), base_cost) << k;
    EXPECT_NEAR(tiny.trials[k]->result["start_cost"].get<double>(), base_cost, 1e-6 * base_cost)
        << k;
  }
  for (const double bad : {0.0, 1.5}) {
    j["multistart"]["start_spread"] = bad;
    ExpectRefused(j, "study.multistart.start_spread: must be in (0, 1]");
  }
}

// A multistart trial records its best point's metrics over the objective's window (here the
// default ISE over [0, T]: its ISE is the objective's part), so that the report reads them.
TEST_F(StudyFiles, MultistartTrialRecordsTheBestPointsMetrics) {
  const LoadedStudy s =
      LoadStudy(Write("ms.json", {{"kind", "multistart"},
                                  {"horizon_s", 1.0},
                                  {"space", Source("studies/spaces/paper_core.json")},
                                  {"multistart", {{"starts", 1}, {"max_evals", 2}}}}));
  TrialContext t;
  t.seed = 7;
  const nlohmann::json r = s.study.run(t);
  ASSERT_TRUE(r.contains("metrics")) << r.dump();
  for (const char* metric : {"ise", "max_abs_s1_tail", "max_abs_u", "tv_u"}) {
    EXPECT_TRUE(r["metrics"][metric].is_number()) << metric << ": " << r["metrics"].dump();
  }
  EXPECT_EQ(r["metrics"]["ise"], r["parts"]["ise"]);
}

// The multistart summary keeps feasible and infeasible trials apart: the cost spread is over
// the feasible ones (an infeasible 1431.85 among costs near 0.005 must not reach their mean or
// q95), the infeasible ones are counted and spread beside them, a failed trial is in neither,
// and the summary line says "N feasible of M".
TEST_F(StudyFiles, MultistartSummaryKeepsFeasibleAndInfeasibleTrialsApart) {
  const LoadedStudy s =
      LoadStudy(Write("ms.json", {{"kind", "multistart"},
                                  {"horizon_s", 1.0},
                                  {"space", Source("studies/spaces/paper_core.json")},
                                  {"multistart", {{"starts", 5}, {"max_evals", 2}}}}));
  TrialRecords trials(6);
  const std::vector<std::pair<double, bool>> outcomes = {
      {0.006, true}, {1431.85, false}, {0.004, true}, {0.005, true}, {7.0, false}};
  for (size_t k = 0; k < outcomes.size(); ++k) {
    TrialRecord t;
    t.trial = static_cast<int>(k);
    t.ok = true;
    t.result = {{"cost", outcomes[k].first},
                {"feasible", outcomes[k].second},
                {"optimizer", "nlopt:LN_COBYLA"}};
    trials[k] = t;
  }
  TrialRecord failed;
  failed.trial = 5;
  failed.ok = false;
  trials[5] = failed;
  const nlohmann::json r = s.study.summarize(trials);
  EXPECT_EQ(r["feasible_trials"].get<int>(), 3);
  EXPECT_EQ(r["infeasible_trials"].get<int>(), 2);
  EXPECT_EQ(r["best_trial"].get<int>(), 2);
  const nlohmann::json& c = r["cost_of_feasible_trials"];
  EXPECT_EQ(c["count"].get<int>(), 3);
  EXPECT_EQ(c["min"].get<double>(), 0.004);
  EXPECT_EQ(c["max"].get<double>(), 0.006);
  EXPECT_NEAR(c["mean"].get<double>(), 0.005, 1e-15);
  EXPECT_NEAR(c["q95"].get<double>(), 0.0059, 1e-15);
  EXPECT_EQ(r["cost_of_infeasible_trials"]["count"].get<int>(), 2);
  EXPECT_EQ(r["cost_of_infeasible_trials"]["max"].get<double>(), 1431.85);
  EXPECT_FALSE(r.contains("cost"));  // the old spread over all trials mixed both
  const std::vector<std::string> lines = s.summary_lines(r);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_NE(lines[0].find("best trial 2 (nlopt:LN_COBYLA): cost 0.004; 3 feasible of 5 trials"),
            std::string::npos)
      << lines[0];
  // No feasible trial: no best, the count still printed.
  for (size_t k : {0u, 2u, 3u}) trials[k]->result["feasible"] = false;
  const nlohmann::json none = s.study.summarize(trials);
  EXPECT_TRUE(none["best_trial"].is_null());
  EXPECT_TRUE(none["cost_of_feasible_trials"].is_null());
  EXPECT_EQ(s.summary_lines(none), std::vector<std::string>{"0 feasible of 5 trials"});
}

TEST_F(StudyFiles, MalformedStudiesAreRejectedWithTheirJsonPath) {
  ExpectRefused(
      {{"kind", "grid"}},
      "study.kind: unknown value 'grid' (valid: multistart, sweep, montecarlo, compare, pareto)");
  ExpectRefused(MonteCarlo({{"max_u", 3}}), "study.montecarlo.pass.max_u: unknown key");
  nlohmann::json j = MonteCarlo(nlohmann::json::object());
  j["montecarlo"]["samples"] = 0;
  ExpectRefused(j, "study.montecarlo.samples: 0 is outside the allowed range");
  j = MonteCarlo(nlohmann::json::object());
  j["montecarlo"]["uncertainty"]["alpha"] = {0.9, 1.2};
  ExpectRefused(j, "study.montecarlo.uncertainty.alpha: must be [lo, hi]");
  j = MonteCarlo(nlohmann::json::object());
  j["extra"] = 1;
  ExpectRefused(j, "study.extra: unknown key");
  ExpectRefused({{"kind", "sweep"},
                 {"space", Source("studies/spaces/paper_core.json")},
                 {"sweep", {{"axes", {{{"coordinate", "q[9]"}}}}}}},
                "study.sweep.axes[0].coordinate: 'q[9]' is not a coordinate");
  ExpectRefused({{"kind", "multistart"},
                 {"space", Source("studies/spaces/paper_core.json")},
                 {"multistart", {{"optimizers", {"nlopt:FOO"}}}}},
                "study.multistart.optimizers[0]: 'nlopt:FOO' must be ceres or nlopt:NAME");
  // The pagmo: settings: refused unless every optimizer uses them, checked against the algorithm.
  const auto pagmo = [&](const nlohmann::json& settings) {
    nlohmann::json m = {{"optimizers", {"pagmo:sade", "pagmo:cmaes"}}, {"max_evals", 64}};
    m.update(settings);
    return nlohmann::json{{"kind", "multistart"},
                          {"space", Source("studies/spaces/paper_core.json")},
                          {"multistart", m}};
  };
  ExpectRefused(pagmo({{"population", 6}}),
                "study.multistart.population: 6 must be in [7, 100000] (pagmo:sade needs >= 7)");
  ExpectRefused(pagmo({{"algorithm_options", {{"variant", 3}}}}),
                "study.multistart.algorithm_options.variant: pagmo:cmaes has no such option "
                "(allowed: sigma0, cc, cs, c1, cmu)");
  ExpectRefused(pagmo({{"algorithm_options", {{"variant", "x"}}}}),
                "study.multistart.algorithm_options.variant: \"x\" must be a number");
  ExpectRefused(pagmo({{"optimizers", {"pagmo:sade", "nlopt:LN_COBYLA"}}, {"generations", 2}}),
                "study.multistart.generations: nlopt:LN_COBYLA (study.multistart.optimizers[1]) "
                "does not use it");
  ExpectRefused(pagmo({{"max_evals", 20}}),
                "study.multistart.max_evals: 1 generation(s) of 16 after a first population of "
                "16 need 32 evaluations, max_evals is 20");
  ExpectRefused(
      {{"kind", "montecarlo"}, {"case", "missing.json"}, {"montecarlo", {{"samples", 2}}}},
      "study.case: file");
}

// Names become file names (results/<study>/, envelope_<variant>.csv): none may leave the folder.
TEST_F(StudyFiles, NamesThatWouldEscapeTheOutputFolderAreRefused) {
  auto compare = [&](const std::string& a, const std::string& b) {
    return nlohmann::json{
        {"name", "cmp"},
        {"kind", "compare"},
        {"horizon_s", 1.0},
        {"compare",
         {{"samples", 2}, {"variants", {{{"name", a}}, {{"name", b}, {"filter", "linear"}}}}}}};
  };
  ExpectRefused(compare("../x", "linear"), "study.compare.variants[0].name: '../x' may hold only");
  ExpectRefused(compare("ok", "a b"), "study.compare.variants[1].name: 'a b' may hold only");
  ExpectRefused(compare(".hidden", "linear"),
                "study.compare.variants[0].name: '.hidden' must not start");
  ExpectRefused(compare("", "linear"),
                "study.compare.variants[0].name: must have 1 to 64 characters");
  ExpectRefused(compare("same", "same"),
                "study.compare.variants[1].name: 'same' is already the name");
  nlohmann::json j = MonteCarlo(nlohmann::json::object());
  j["name"] = "../../etc";
  ExpectRefused(j, "study.name: '../../etc' may hold only");
  j["name"] = "x'; touch INJECTED; echo '";
  ExpectRefused(j, "study.name:");
  // Without a name the file's stem is the name, under the same rule.
  j.erase("name");
  try {
    LoadStudy(Write("bad name.json", j));
    FAIL() << "accepted the stem 'bad name'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("study.name (default from the file name)"),
              std::string::npos)
        << e.what();
  }
  EXPECT_NO_THROW(LoadStudy(Write("good.json", compare("nonlinear-1.0", "linear_b"))));
}

}  // namespace
}  // namespace fotune::studies
