// What rank 0 of an MPI study does for every record a worker sends (docs/scaling.md): parse the
// journal line (checked, and kept as the trial's record), append the line as it is to the journal
// (JournalWriter::AppendLine: one write(2), fdatasync about once a second). Its inverse is rank 0's
// throughput limit in records per second.
//   ./build/bench/journal_bench
// Arg: samples in the record's "s1" envelope: 1 is a trivial (10 ms horizon) montecarlo record of
// about 1.2 kB, 400 the 20 s robustness_mc record of about 9.4 kB.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "studies/engine/engine.h"
#include "studies/engine/journal.h"

namespace {

using fotune::studies::TrialRecord;

std::string RecordLine(int samples, const std::string& fingerprint) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  nlohmann::json metrics;
  for (const char* name : {"control_energy", "iae", "ise", "itae", "itse", "max_abs_du_dt",
                           "max_abs_s1_tail", "max_abs_u", "observer_error_ise", "overshoot",
                           "rms_s1_tail", "rms_u_tail", "settling_time_s", "tv_u"}) {
    metrics[name] = u(rng);
  }
  nlohmann::json s1 = nlohmann::json::array();
  for (int k = 0; k < samples; ++k) s1.push_back(u(rng));
  nlohmann::json sample = {{"alpha", u(rng)},
                           {"amplitude", {u(rng), u(rng), u(rng)}},
                           {"frequency_rad_s", {u(rng), u(rng), u(rng)}},
                           {"phase_rad", {u(rng), u(rng), u(rng)}},
                           {"plant_parameters", {u(rng), u(rng), u(rng), u(rng)}},
                           {"x0", {u(rng), u(rng), u(rng)}}};
  TrialRecord record;
  record.trial = 12345;
  record.seed = fotune::studies::TrialSeed(2026, record.trial);
  record.ok = true;
  record.time_s = 0.02;
  record.result = {{"metrics", metrics}, {"pass", true}, {"s1", s1}, {"sample", sample}};
  return fotune::studies::FormatRecordLine(record, fingerprint);
}

void BM_Rank0Record(benchmark::State& state) {
  const std::string fingerprint = "d81641a05174ce4f";
  const std::string line = RecordLine(static_cast<int>(state.range(0)), fingerprint);
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() /
      ("fotune_journal_bench_" + std::to_string(getpid()) + ".jsonl");
  {
    fotune::studies::JournalWriter writer(path, /*sync=*/true);
    writer.Truncate(0);
    int appended = 0;
    for (auto _ : state) {
      std::string got;
      const TrialRecord record = fotune::studies::ParseRecordLine(line, "bench", &got);
      writer.AppendLine(line);
      benchmark::DoNotOptimize(record);
      if (++appended == 20000) {  // keep the file small
        state.PauseTiming();
        writer.Truncate(0);
        appended = 0;
        state.ResumeTiming();
      }
    }
  }
  std::filesystem::remove(path);
  state.SetItemsProcessed(state.iterations());
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(line.size() + 1));
  state.counters["line_bytes"] = static_cast<double>(line.size() + 1);
}
BENCHMARK(BM_Rank0Record)->Arg(1)->Arg(400)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
