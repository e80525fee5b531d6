// Nothing is written through a link that fotune did not create: links planted at every output
// name, at the old temporary names (NAME.partial) and at the figure and log names of simulate,
// study, --resume, merge and report leave their targets untouched (FOTUNE_BINARY end to end).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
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

constexpr const char* kVictimText = "a file of someone else's\n";

class LinksTest : public testing_cli::FotuneTest {
 protected:
  // A file outside every output directory, the target of every planted link.
  fs::path Victim() const {
    const fs::path victim = tmp_ / "elsewhere/victim.txt";
    if (!fs::exists(victim)) {
      fs::create_directories(victim.parent_path());
      std::ofstream(victim) << kVictimText;
    }
    return victim;
  }
  // Links dir/NAME -> the victim for each name; the directory is created.
  void Plant(const fs::path& dir, const std::vector<std::string>& names) const {
    fs::create_directories(dir);
    for (const std::string& name : names) {
      fs::remove(dir / name);
      fs::create_symlink(Victim(), dir / name);
    }
  }
  void ExpectVictimUntouched() const {
    EXPECT_EQ(ReadFile(Victim()), kVictimText) << "a write went through a planted link";
  }
  std::string Case() const { return "--case " + Quote(source_ / "studies/cases/paper_chua.json"); }
  std::string Gains() const { return "--gains " + Quote(source_ / "studies/gains/paper.json"); }
  // A 4-sample Monte Carlo study over 0.5 s in tmp_/mc.json; returns its quoted path.
  std::string WriteStudy() const {
    const json study = {
        {"name", "mc_links"},
        {"kind", "montecarlo"},
        {"seed", 5},
        {"case", (source_ / "studies/cases/paper_chua.json").string()},
        {"gains", (source_ / "studies/gains/paper.json").string()},
        {"horizon_s", 0.5},
        {"montecarlo",
         {{"samples", 4}, {"uncertainty", {{"x0_abs", 0.1}}}, {"pass", {{"max_abs_u", 1e9}}}}}};
    std::ofstream(tmp_ / "mc.json") << study.dump(2);
    return Quote(tmp_ / "mc.json");
  }
};

TEST_F(LinksTest, SimulateReplacesLinksAtItsOutputsAndFiguresInsteadOfWritingThrough) {
  const std::vector<std::string> names = {"trace.csv",
                                          "trace.csv.partial",
                                          "metrics.json",
                                          "metrics.json.partial",
                                          "fig6_control.png",
                                          "plots.gp",
                                          "plots.gp.partial",
                                          "gnuplot.log",
                                          "fig2_states.png.partial"};
  Plant(tmp_ / "run", names);
  const Outcome r = Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 --plot --force --out run");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  ExpectVictimUntouched();
  for (const char* f : {"trace.csv", "metrics.json", "fig6_control.png", "plots.gp"}) {
    EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(tmp_ / "run" / f))) << f;
  }
  // The old temporary names are someone else's: left as they are, links included.
  EXPECT_TRUE(fs::is_symlink(tmp_ / "run/trace.csv.partial"));
  for (const auto& entry : fs::directory_iterator(tmp_ / "run")) {
    EXPECT_EQ(entry.path().filename().string().find(".fotune-figures-"), std::string::npos)
        << "the private figure directory was left behind";
  }
}

TEST_F(LinksTest, StudyResumeAndMergeNeverWriteThroughALink) {
  const std::string file = WriteStudy();
  Plant(tmp_ / "mc", {"summary.json.partial", "trials.csv", "envelope.csv.partial", "plots.gp"});
  Outcome r = Fotune("study " + file + " --quiet --threads 2 --out mc");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  ExpectVictimUntouched();
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(tmp_ / "mc/trials.csv")));

  // --resume rewrites the outputs: links planted between the runs are replaced, not followed.
  Plant(tmp_ / "mc", {"summary.json", "envelope.csv", "trials.csv.partial"});
  r = Fotune("study " + file + " --quiet --threads 2 --resume --out mc");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  ExpectVictimUntouched();
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(tmp_ / "mc/summary.json")));

  for (const char* shard : {"0/2", "1/2"}) {
    const std::string dir = shard[0] == '0' ? "s0" : "s1";
    r = Fotune("study " + file + " --quiet --no-plot --shard " + shard + " --out " + dir);
    ASSERT_EQ(r.code, 0) << r.out << r.err;
  }
  Plant(tmp_ / "merged", {"trials.jsonl.partial", "summary.json.partial"});
  r = Fotune("merge --out merged s0 s1");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  ExpectVictimUntouched();
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(tmp_ / "merged/trials.jsonl")));
}

TEST_F(LinksTest, AJournalThatIsALinkOrADirectoryIsRefusedWithItsPath) {
  const std::string file = WriteStudy();
  Plant(tmp_ / "linked", {"trials.jsonl"});
  Outcome r = Fotune("study " + file + " --quiet --no-plot --out linked");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("trials.jsonl"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("symbolic link"), std::string::npos) << r.err;
  ExpectVictimUntouched();

  fs::create_directories(tmp_ / "dir/trials.jsonl");
  r = Fotune("study " + file + " --quiet --no-plot --out dir");
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("trials.jsonl"), std::string::npos) << r.err;
}

TEST_F(LinksTest, ReportWritesNoLinkAndKeepsOtherPeoplesTempDirectories) {
  Outcome r = Fotune("simulate " + Case() + " " + Gains() + " --T 0.5 --out results/run");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  Plant(tmp_ / "results", {"report.html.partial", "report.html"});
  // Directories of the old fixed name pattern under the temp dir belong to someone else.
  const fs::path temp = tmp_ / "temp";
  fs::create_directories(temp / "fotune-report-1");
  std::ofstream(temp / "fotune-report-1/theirs.txt") << "keep";
  r = Fotune("report results", "TMPDIR=" + Quote(temp));
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  ExpectVictimUntouched();
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(tmp_ / "results/report.html")));
  EXPECT_EQ(ReadFile(temp / "fotune-report-1/theirs.txt"), "keep");
  int entries = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(temp)) ++entries;
  EXPECT_EQ(entries, 1) << "report left its temporary directory behind";
}

}  // namespace
}  // namespace fotune
