#include "cli/merge_command.h"

#include <fmt/format.h>

#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cli/output.h"
#include "studies/engine/engine.h"

namespace fotune::cli {

namespace {

struct MergeArgs {
  std::string out_dir;
  std::vector<std::string> inputs;
};

// "1, 3, 5, ... (12 in all)": the first few indices of a list.
std::string Abbreviated(const std::vector<int>& indices) {
  constexpr size_t kShown = 20;
  std::vector<int> shown(indices.begin(),
                         indices.begin() + static_cast<long>(std::min(kShown, indices.size())));
  std::string text = fmt::format("{}", fmt::join(shown, ", "));
  if (indices.size() > kShown) text += fmt::format(", ... ({} in all)", indices.size());
  return text;
}

int RunMerge(const MergeArgs& args) {
  std::vector<std::filesystem::path> inputs(args.inputs.begin(), args.inputs.end());
  const studies::MergeReport report = studies::MergeShards(inputs, args.out_dir);
  std::cerr << fmt::format(
      "merged study '{}' (fingerprint {}) from {} director{} into {}: {}/{} trials, {} failed{}\n",
      report.header.study, report.header.fingerprint, inputs.size(),
      inputs.size() == 1 ? "y" : "ies", args.out_dir, report.merged, report.header.trial_count,
      report.failed,
      report.duplicates > 0 ? fmt::format(", {} duplicates ignored", report.duplicates) : "");
  if (!report.missing.empty()) {
    std::cerr << fmt::format(
        "missing {} trial{}: {}\nresume '{}' with the study command to run them\n",
        report.missing.size(), report.missing.size() == 1 ? "" : "s", Abbreviated(report.missing),
        args.out_dir);
    return kExitResultFail;
  }
  return kExitOk;
}

}  // namespace

std::function<int()> AddMergeCommand(CLI::App& app) {
  auto args = std::make_shared<MergeArgs>();
  CLI::App* cmd = app.add_subcommand(
      "merge",
      "Join the journals (trials.jsonl) of a study's shard directories into one study directory: "
      "DIR/trials.jsonl, summary.json and trials.csv. The inputs must be the same study (same "
      "fingerprint). See docs/studies.md.\n"
      "Exit codes: 0 all trials present, 1 some trials missing (listed), 2 bad input.");
  cmd->add_option("--out", args->out_dir, "the merged study directory")->required();
  cmd->add_option("shard_dirs", args->inputs, "study directories to join (one per shard)")
      ->required();
  return [cmd, args]() { return cmd->parsed() ? RunMerge(*args) : -1; };
}

}  // namespace fotune::cli
