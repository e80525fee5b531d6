#include "cli/study_command.h"

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "cli/output.h"
#include "cli/plots.h"
#include "studies/engine/engine.h"
#include "studies/kinds/study_file.h"

namespace fotune::cli {

namespace {

struct StudyArgs {
  std::string file, out_dir, shard = "0/1";
  int threads = 0;
  bool resume = false, retry_failed = false, quiet = false, plot = true;
};

// Figures of a finished study, from the CSV files it wrote.
std::vector<std::string> PlotStudy(const std::filesystem::path& out, const std::string& kind,
                                   const nlohmann::json& summary) {
  std::string s =
      "set encoding utf8\nset datafile separator ','\nset terminal pngcairo size 900,600 "
      "enhanced font 'Sans,11'\nset grid\n";
  std::vector<std::string> files;
  auto column_of = [&](const std::string& name) {
    std::ifstream in(out / "trials.csv");
    std::string header;
    std::getline(in, header);
    int index = 1;
    size_t start = 0;
    while (true) {
      const size_t comma = header.find(',', start);
      if (header.substr(start, comma - start) == name) return index;
      if (comma == std::string::npos) return 0;
      start = comma + 1;
      ++index;
    }
  };
  if (kind == "multistart" || kind == "montecarlo") {
    const std::string metric = kind == "multistart" ? "cost" : "metrics.ise";
    const int col = column_of(metric);
    if (col > 0) {
      s += fmt::format(
          "set output 'cost_distribution.png'\nset title {2} "
          "noenhanced\nset xlabel {0} noenhanced\nset ylabel 'trials'\nstats 'trials.csv' every "
          "::1 using {1} nooutput\n"
          "bw = (STATS_max - STATS_min) / 20.0 + 1e-300\n"
          "bin(x) = bw * floor(x / bw) + bw / 2\nset boxwidth bw\nset style fill solid 0.5\n"
          "plot 'trials.csv' every ::1 using (bin(${1})):(1.0) smooth frequency with boxes "
          "notitle\n",
          GnuplotQuoted(metric), col,
          GnuplotQuoted(fmt::format("Distribution of {} over the trials", metric)));
      files.push_back("cost_distribution.png");
    }
  }
  if (kind == "montecarlo") {
    s += "set output 'envelope.png'\nset title 'y - y_d over the samples'\nset xlabel 't [s]'\n"
         "set ylabel 'y - y_d' noenhanced\nplot 'envelope.csv' every ::1 using 1:2:6 with "
         "filledcurves "
         "fc rgb '#d0d8f0' title 'min-max', '' every ::1 using 1:3:5 with filledcurves fc rgb "
         "'#8098d0' title '5-95%', '' every ::1 using 1:4 with lines lw 2 lc rgb '#203060' "
         "title 'median'\n";
    files.push_back("envelope.png");
  }
  if (kind == "sweep") {
    const auto& axes = summary["result"]["axes"];
    if (axes.size() == 2) {
      for (const auto& [column, name] : {std::pair{3, "cost"}, std::pair{4, "smallest_margin"}}) {
        s += fmt::format(
            "set output 'heatmap_{0}.png'\nset title '{0} over the grid' noenhanced\n"
            "set xlabel {1} noenhanced\nset ylabel {2} noenhanced\nset view map\n"
            "set pm3d map corners2color c1\nunset key\n"
            "splot 'sweep_grid.csv' skip 1 using 1:2:{3} with pm3d\n",
            name, GnuplotQuoted(axes[0]["coordinate"].get<std::string>()),
            GnuplotQuoted(axes[1]["coordinate"].get<std::string>()), column);
        files.push_back(fmt::format("heatmap_{}.png", name));
      }
    } else {
      s += fmt::format(
          "set output 'sweep.png'\nset xlabel {} noenhanced\nset ylabel 'cost'\nset y2label "
          "'smallest margin'\nset y2tics\nplot 'sweep_grid.csv' skip 1 using 1:2 with linespoints "
          "title "
          "'cost', '' skip 1 using 1:3 axes x1y2 with linespoints title 'smallest margin'\n",
          GnuplotQuoted(axes[0]["coordinate"].get<std::string>()));
      files.push_back("sweep.png");
    }
  }
  if (files.empty()) return files;
  {
    std::ofstream script(out / "plots.gp");
    script << s;
  }
  RunGnuplot(out, "plots.gp");
  for (auto& f : files) f = (out / f).string();
  return files;
}

int RunStudy(const StudyArgs& args) {
  studies::LoadedStudy loaded = studies::LoadStudy(args.file);
  studies::EngineOptions options;
  options.out_dir = args.out_dir.empty() ? "results/" + loaded.study.name : args.out_dir;
  options.threads = args.threads;
  options.resume = args.resume;
  options.retry_failed = args.retry_failed;
  options.shard = studies::ParseShard(args.shard);
  options.quiet = args.quiet;
  if (const std::string p = options.Validate(); !p.empty()) throw UsageError(p);
  const studies::EngineResult r = studies::RunStudy(loaded.study, options);
  const std::filesystem::path out(options.out_dir);
  fmt::print(
      "study {} ({}): {} trials finished ({} run now, {} resumed, {} failed, {} missing) "
      "in {:.1f} s on {} threads\n",
      loaded.study.name, loaded.kind, static_cast<int>(r.trials.size()) - r.missing, r.ran,
      r.skipped, r.failed, r.missing, r.wall_time_s, r.threads);
  const nlohmann::json summary = r.summary;
  if (options.shard.count == 1 && r.missing == 0) {
    for (const auto& f : loaded.write_outputs(out, summary, r.trials)) fmt::print("wrote {}\n", f);
    if (args.plot) {
      for (const auto& f : PlotStudy(out, loaded.kind, summary)) fmt::print("wrote {}\n", f);
    }
  } else {
    fmt::print(
        "shard {}: merge the shards (fotune merge) and resume the merged directory to "
        "write the study's outputs\n",
        options.shard.ToString());
  }
  const nlohmann::json& result = summary.contains("result") ? summary["result"] : nlohmann::json();
  if (loaded.kind == "montecarlo" && result.contains("yield")) {
    fmt::print("yield {:.4f} (95% CI [{:.4f}, {:.4f}]) over {} samples\n",
               result["yield"].get<double>(), result["yield_ci95"][0].get<double>(),
               result["yield_ci95"][1].get<double>(), result["samples"].get<int>());
  }
  if (loaded.kind == "compare") {
    for (const auto& [name, v] : result.items()) {
      if (v.contains("yield")) {
        fmt::print("{}: yield {:.4f} (95% CI [{:.4f}, {:.4f}]), median ISE {:.6g}\n", name,
                   v["yield"].get<double>(), v["yield_ci95"][0].get<double>(),
                   v["yield_ci95"][1].get<double>(), v["metrics"]["ise"]["median"].get<double>());
      }
    }
  }
  if (loaded.kind == "multistart" && result.contains("best_trial") &&
      !result["best_trial"].is_null()) {
    fmt::print(
        "best trial {} ({}): cost {:.6g}; costs over trials: median {:.6g}, min {:.6g}, "
        "max {:.6g}\n",
        result["best_trial"].get<int>(), result["best"]["optimizer"].get<std::string>(),
        result["best"]["cost"].get<double>(), result["cost"]["median"].get<double>(),
        result["cost"]["min"].get<double>(), result["cost"]["max"].get<double>());
  }
  fmt::print("wrote {}/summary.json, trials.csv, trials.jsonl\n", out.string());
  return r.failed > 0 || r.missing > 0 ? kExitResultFail : kExitOk;
}

}  // namespace

std::function<int()> AddStudyCommand(CLI::App& app) {
  auto args = std::make_shared<StudyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "study", "Run a study file (multistart, sweep, montecarlo, compare); see docs/studies.md");
  cmd->add_option("file", args->file, "study file (JSON)")->required();
  cmd->add_option("--threads", args->threads, "worker threads (0: all cores)")
      ->capture_default_str();
  cmd->add_flag("--resume", args->resume, "continue the journal in the output directory");
  cmd->add_flag("--retry-failed", args->retry_failed, "with --resume: run failed trials again");
  cmd->add_option("--shard", args->shard, "run the slice i/N (trials with index % N == i)")
      ->capture_default_str();
  cmd->add_option("--out", args->out_dir, "output directory (default results/<study name>)");
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  cmd->add_flag("!--no-plot", args->plot, "do not render the figures");
  return [cmd, args]() { return cmd->parsed() ? RunStudy(*args) : -1; };
}

}  // namespace fotune::cli
