// The certificate kind (studies/kinds/certificate.h) and the intervals it reports (stats.h):
// Wilson and Clopper-Pearson against known values, the samples needed for a lower bound, the
// verification stream's disjointness and the design-seed refusal, the certified gain file's round
// trip through the gain-file reader, failing samples and bad input.
#include "studies/kinds/certificate.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "sim/io/gain_file.h"
#include "studies/kinds/stats.h"
#include "studies/kinds/study_file.h"
#include "tests/source_path.h"
#include "util/seed.h"

namespace fotune::studies {
namespace {

namespace fs = std::filesystem;
using fotune::test_support::Source;
using nlohmann::json;

constexpr double kZ95 = 1.959963984540054;

// Reference values: Clopper-Pearson from Boost.Math's beta quantiles (ibeta_inv), Wilson from its
// closed form in Python.
TEST(Intervals, WilsonOfKnownProportions) {
  auto [lo, hi] = WilsonInterval(0, 10);
  EXPECT_EQ(lo, 0.0);
  EXPECT_NEAR(hi, 0.277532799862889, 1e-14);
  std::tie(lo, hi) = WilsonInterval(10, 10);
  EXPECT_NEAR(lo, 0.722467200137111, 1e-14);
  EXPECT_DOUBLE_EQ(hi, 1.0);
  std::tie(lo, hi) = WilsonInterval(255, 256);
  EXPECT_NEAR(lo, 0.978209024619417, 1e-14);
  EXPECT_NEAR(hi, 0.999310117833038, 1e-14);
}

TEST(Intervals, ClopperPearsonOfKnownProportions) {
  auto [lo, hi] = ClopperPearsonInterval(0, 10);
  EXPECT_EQ(lo, 0.0);
  EXPECT_NEAR(hi, 0.308497107818761, 1e-13);  // 1 - 0.025^(1/10)
  std::tie(lo, hi) = ClopperPearsonInterval(10, 10);
  EXPECT_NEAR(lo, 0.691502892181239, 1e-13);  // 0.025^(1/10)
  EXPECT_EQ(hi, 1.0);
  std::tie(lo, hi) = ClopperPearsonInterval(255, 256);
  EXPECT_NEAR(lo, 0.978429109647467, 1e-13);
  EXPECT_NEAR(hi, 0.999901107202776, 1e-13);
  std::tie(lo, hi) = ClopperPearsonInterval(3, 10);
  EXPECT_NEAR(lo, 0.0667395111777345, 1e-13);
  EXPECT_NEAR(hi, 0.652452850059997, 1e-13);
  std::tie(lo, hi) = ClopperPearsonInterval(250, 256, 0.90);
  EXPECT_NEAR(lo, 0.954267244801907, 1e-13);
  EXPECT_NEAR(hi, 0.989744874364, 1e-12);
  EXPECT_THROW(ClopperPearsonInterval(0, 0), std::invalid_argument);
  EXPECT_THROW(ClopperPearsonInterval(11, 10), std::invalid_argument);
  EXPECT_THROW(ClopperPearsonInterval(5, 10, 1.0), std::invalid_argument);
}

TEST(Intervals, NormalQuantileAndTheSamplesNeededForALowerBound) {
  EXPECT_NEAR(NormalQuantile(0.975), kZ95, 1e-14);
  EXPECT_NEAR(NormalQuantile(0.5), 0.0, 1e-15);
  EXPECT_NEAR(NormalQuantile(0.05), -1.6448536269514722, 1e-14);
  // 381 samples all passing give a Wilson 95% lower bound of 381 / (381 + z^2) >= 0.99; 380 not.
  EXPECT_EQ(WilsonSamplesFor(0.99), 381);
  EXPECT_GE(WilsonInterval(381, 381, kZ95).first, 0.99);
  EXPECT_LT(WilsonInterval(380, 380, kZ95).first, 0.99);
  EXPECT_NEAR(WilsonInterval(381, 381, kZ95).first, 0.990018074371545, 1e-14);
  // Clopper-Pearson: 0.025^(1/n) >= 0.99 from n = 368 on.
  EXPECT_EQ(ClopperPearsonSamplesFor(0.99), 368);
  EXPECT_GE(ClopperPearsonInterval(368, 368).first, 0.99);
  EXPECT_LT(ClopperPearsonInterval(367, 367).first, 0.99);
  EXPECT_NEAR(ClopperPearsonInterval(381, 381).first, 0.990364622302944, 1e-13);
  EXPECT_THROW(WilsonSamplesFor(1.0), std::invalid_argument);
  EXPECT_THROW(ClopperPearsonSamplesFor(0.99, 0.0), std::invalid_argument);
}

TEST(VerificationStream, IsDisjointFromTheDesignDrawsOfItsSeed) {
  for (const uint64_t seed : {0ULL, 1ULL, 11ULL}) {
    EXPECT_EQ(VerificationSeed(seed, 5), util::SplitMix64Seed(seed, kVerificationStream + 5));
    EXPECT_FALSE(SharesADrawWithDesign(seed, kCertificateMaxSamples, seed, 100000));
  }
  // A seed made to collide: verification draw 7 of s_v is design draw 3 of s_d.
  const uint64_t gamma = 0x9e3779b97f4a7c15ULL, design = 11;
  const uint64_t seed =
      design + gamma * 4 - gamma * (static_cast<uint64_t>(kVerificationStream) + 8);
  EXPECT_EQ(VerificationSeed(seed, 7), util::SplitMix64Seed(design, 3));
  // Then every pair with j - i = 4 shares a seed (the streams are shifted copies): the check is
  // exact on the ranges drawn.
  EXPECT_TRUE(SharesADrawWithDesign(seed, 8, design, 4));
  EXPECT_EQ(VerificationSeed(seed, 4), util::SplitMix64Seed(design, 0));
  EXPECT_TRUE(SharesADrawWithDesign(seed, 5, design, 1));     // j = 4, i = 0
  EXPECT_FALSE(SharesADrawWithDesign(seed, 4, design, 100));  // j < 4: no pair
  EXPECT_FALSE(SharesADrawWithDesign(seed, 1000, design + 1, 1000));
  EXPECT_FALSE(SharesADrawWithDesign(2026, 1000, design, 32));
}

class CertificateStudy : public testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() / ("fotune_certificate_" + std::to_string(::getpid()) + "_" +
                                     testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // The paper's gains as a robust tuning of design seed 3 (8 draws) would export them.
    json gains = json::parse(std::ifstream(Source("studies/gains/paper.json")));
    const json bound = {
        {"scenarios", 8}, {"coordinates", 4}, {"violated", 1}, {"beta", 1e-6}, {"epsilon", 0.99}};
    gains["provenance"] = {
        {"objective", {{"definition", {{"robust", {{"seed", 3}, {"samples", 8}}}}}}},
        {"robust", {{"scenarios", 9}, {"scenario_bound", bound}}}};
    gains_ = (dir_ / "robust_gains.json").string();
    std::ofstream(gains_) << gains.dump(2);
  }
  void TearDown() override { fs::remove_all(dir_); }

  json Study(int seed, json pass) const {
    return {{"name", "cert"},
            {"kind", "certificate"},
            {"seed", seed},
            {"horizon_s", 2.0},
            {"case", Source("studies/cases/paper_chua.json")},
            {"gains", gains_},
            {"certificate",
             {{"samples", 6},
              {"uncertainty", {{"x0_abs", 0.1}, {"alpha", {0.96, 1.0}}}},
              {"pass", std::move(pass)}}}};
  }
  std::string Write(const json& j) const {
    const fs::path p = dir_ / "study.json";
    std::ofstream(p) << j.dump(2);
    return p.string();
  }
  LoadedStudyRun Run(const json& j, int threads, const std::string& out) const {
    const LoadedStudy s = LoadStudy(Write(j));
    EngineOptions o;
    o.out_dir = (dir_ / out).string();
    o.threads = threads;
    o.quiet = true;
    o.sync = false;
    return RunLoadedStudy(s, o);
  }
  std::string Refusal(const json& j) const {
    try {
      LoadStudy(Write(j));
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "accepted";
  }
  static std::string Text(const fs::path& p) {
    std::stringstream s;
    s << std::ifstream(p).rdbuf();
    return s.str();
  }

  fs::path dir_;
  std::string gains_;
};

TEST_F(CertificateStudy, AllPassingWritesACertifiedGainFileThatReadsBack) {
  const std::string before = Text(gains_);
  const LoadedStudyRun run = Run(Study(4, {{"max_abs_u", 1e9}}), 2, "all");
  ASSERT_TRUE(run.complete);
  const json& result = run.engine.summary["result"];
  EXPECT_EQ(result["passed"].get<int>(), 6);
  const auto [wlo, whi] = WilsonInterval(6, 6, NormalQuantile(0.975));
  EXPECT_EQ(result["wilson"], json({wlo, whi}));
  EXPECT_NEAR(result["clopper_pearson"][0].get<double>(), std::pow(0.025, 1.0 / 6), 1e-13);
  EXPECT_EQ(result["samples_needed_if_all_pass"],
            json({{"wilson", 381}, {"clopper_pearson", 368}}));
  EXPECT_FALSE(result["target_met"].get<bool>());  // 6 samples cannot show 0.99
  EXPECT_EQ(result["failing"], json({{"count", 0}, {"samples", json::array()}}));
  ASSERT_EQ(run.lines.size(), 2u);
  EXPECT_NE(run.lines[0].find("6 of 6 fresh samples pass"), std::string::npos) << run.lines[0];
  EXPECT_NE(run.lines[1].find("N 8 drawn scenarios, d 4 coordinates, k 1 violated: epsilon 0.99"),
            std::string::npos)
      << run.lines[1];

  // A new file: the gains read back as they were, the provenance gained its certificate block,
  // and the input is untouched.
  const fs::path certified = dir_ / "all/certified_gains.json";
  EXPECT_EQ(io::GainSetToJson(io::LoadGainFile(certified.string())),
            io::GainSetToJson(io::LoadGainFile(gains_)));
  EXPECT_EQ(Text(gains_), before);
  const json c = json::parse(Text(certified));
  const json& block = c["provenance"]["certificate"];
  EXPECT_EQ(block["seed"], 4);
  EXPECT_EQ(block["samples"], 6);
  EXPECT_EQ(block["wilson"], result["wilson"]);
  EXPECT_EQ(block["design"]["seed"], 3);
  EXPECT_EQ(block["design"]["samples"], 8);
  EXPECT_EQ(block["design"]["scenario_bound"]["violated"], 1);
  const json original = json::parse(before);
  EXPECT_EQ(c["provenance"]["robust"], original["provenance"]["robust"]);  // the rest kept
  EXPECT_EQ(c["provenance"]["objective"], original["provenance"]["objective"]);
}

TEST_F(CertificateStudy, FailingSamplesAreListedWithTheirDrawnValues) {
  const LoadedStudyRun run = Run(Study(4, {{"max_abs_u", 1e-6}}), 1, "none");
  const json& result = run.engine.summary["result"];
  EXPECT_EQ(result["passed"].get<int>(), 0);
  EXPECT_EQ(result["wilson"][0].get<double>(), 0.0);
  EXPECT_EQ(result["failing"]["count"].get<int>(), 6);
  ASSERT_EQ(result["failing"]["samples"].size(), 6u);
  const json& first = result["failing"]["samples"][0];
  EXPECT_EQ(first["index"], 0);
  EXPECT_EQ(first["failed_checks"], json::array({"max_abs_u"}));
  EXPECT_EQ(first["draw_seed"].get<uint64_t>(), VerificationSeed(4, 0));
  EXPECT_EQ(first["sample"], run.engine.trials[0]->result["sample"]);
  EXPECT_TRUE(first["sample"].contains("x0"));
  EXPECT_TRUE(first["sample"].contains("alpha"));
}

TEST_F(CertificateStudy, IsBitwiseEqualAtOneAndTwoThreadsAndDrawsFreshSamples) {
  const json study = Study(4, {{"max_abs_s1_tail", 0.3}});
  const LoadedStudyRun a = Run(study, 1, "one"), b = Run(study, 2, "two");
  EXPECT_EQ(a.engine.summary.dump(), b.engine.summary.dump());
  EXPECT_EQ(Text(dir_ / "one/certified_gains.json"), Text(dir_ / "two/certified_gains.json"));
  // A montecarlo study of the same seed and uncertainty draws other samples.
  json mc = study;
  mc["kind"] = "montecarlo";
  mc["montecarlo"] = mc["certificate"];
  mc.erase("certificate");
  const LoadedStudy s = LoadStudy(Write(mc));
  EngineOptions o;
  o.out_dir = (dir_ / "mc").string();
  o.quiet = true;
  o.sync = false;
  const EngineResult m = RunStudy(s.study, o);
  for (size_t k = 0; k < 6; ++k) {
    EXPECT_NE(m.trials[k]->result["sample"], a.engine.trials[k]->result["sample"]) << k;
  }
}

TEST_F(CertificateStudy, TheDesignSeedAndBadFieldsAreRefusedNamingTheField) {
  const std::string design = Refusal(Study(3, {{"max_abs_u", 150}}));
  EXPECT_NE(design.find("study.seed: 3 is the design seed of the gain set"), std::string::npos)
      << design;
  EXPECT_NE(design.find("provenance.objective.definition.robust.seed"), std::string::npos);
  const auto refused = [&](const char* key, json value, const std::string& fragment) {
    json j = Study(4, {{"max_abs_u", 150}});
    j["certificate"][key] = std::move(value);
    const std::string error = Refusal(j);
    EXPECT_NE(error.find(fragment), std::string::npos) << key << ": " << error;
  };
  refused("samples", 0, "study.certificate.samples");
  refused("samples", -5, "study.certificate.samples");
  refused("samples", kCertificateMaxSamples + 1, "study.certificate.samples");
  refused("confidence", 1.0, "study.certificate.confidence: 1 is outside (0, 1)");
  refused("confidence", 0.0, "study.certificate.confidence");
  refused("target_lower_bound", 1.5, "study.certificate.target_lower_bound: 1.5 is outside");
  refused("targets", 0.9, "study.certificate.targets");
  refused("pass", json{{"max_abs_v", 1}}, "study.certificate.pass.max_abs_v");
}

}  // namespace
}  // namespace fotune::studies
