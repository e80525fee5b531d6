// The study journal: DIR/trials.jsonl, one JSON object per line, appended as trials finish, so
// that a killed study loses no finished trial (docs/studies.md describes the format).
//
//   line 1     {"fotune_journal":1,"study":NAME,"fingerprint":FP,"seed":S,"trial_count":N,
//               "shard":"i/N","definition":{...}}                                  (the header)
//   line 2...  {"trial":I,"seed":SI,"ok":true,"time_s":T,"fingerprint":FP,"result":{...}}
//              {"trial":I,"seed":SI,"ok":false,"time_s":T,"fingerprint":FP,"error":"message"}
//
// Lines are in finishing order (not index order) and each carries the study fingerprint, so a
// line that strays into another study's journal is caught. A line counts only once its '\n' is
// written (one write(2) per line): a last line without '\n' is the torn write of a killed process
// and is ignored by ReadJournal and cut off by JournalWriter::Truncate before appending. A
// malformed line anywhere else is an error naming the file and line. When a trial appears twice
// (a retried failure), the later line wins.
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace fotune::studies {

// A deterministic slice of a study: the trials with index % count == index ("strided", so that
// trials whose cost grows with the index spread evenly over the shards). {0, 1} is the whole study.
struct Shard {
  int index = 0;
  int count = 1;
  bool Owns(int trial) const { return trial % count == index; }
  std::string ToString() const;  // "i/N"
  bool operator==(const Shard&) const = default;
};

// Parses "i/N" (0 <= i < N, decimal integers, nothing else). Throws std::invalid_argument with a
// message naming --shard and the expected form.
Shard ParseShard(std::string_view text);

// One finished trial as the journal holds it. `result` is null when !ok; `error` is empty when ok.
// time_s is the trial's wall time: informative only, never part of a comparison or a summary.
struct TrialRecord {
  int trial = 0;
  uint64_t seed = 0;
  bool ok = false;
  std::string error;
  nlohmann::json result;
  double time_s = 0.0;
};

// What the journal's first line says about the study.
struct JournalHeader {
  std::string study;        // a name, for people; not part of the fingerprint
  std::string fingerprint;  // Fingerprint(definition, seed, trial_count)
  uint64_t seed = 0;
  int trial_count = 0;
  Shard shard;
  nlohmann::json definition;

  nlohmann::json ToJson() const;
  // Throws std::invalid_argument naming `where` (file:line) and the bad field.
  static JournalHeader FromJson(const nlohmann::json& json, const std::string& where);
};

// The study fingerprint: 16 hex digits of FNV-1a-64, passed through the splitmix64 finaliser,
// over the compact dump of
// {"definition": definition, "seed": seed, "trial_count": trial_count} (nlohmann objects keep
// their keys sorted, so key order in the file does not matter). It tells studies apart for resume
// and merge; it is not a cryptographic hash.
std::string Fingerprint(const nlohmann::json& definition, uint64_t seed, int trial_count);

// The journal line of a record (without '\n'). Invalid UTF-8 in strings is replaced (U+FFFD), and
// non-finite numbers become null, as JSON has no NaN: so a record read back from its line equals
// what the study computed from then on, whether it was resumed or not.
std::string FormatRecordLine(const TrialRecord& record, const std::string& fingerprint);
// Parses a record line; throws std::invalid_argument naming `where`. `fingerprint` is set to the
// line's fingerprint.
TrialRecord ParseRecordLine(std::string_view line, const std::string& where,
                            std::string* fingerprint);

struct JournalContents {
  std::optional<JournalHeader> header;  // absent for an empty file (or only a torn header)
  std::vector<TrialRecord> records;     // in file order; see Latest()
  bool torn_tail = false;               // a last line without '\n' was ignored
  uint64_t valid_bytes = 0;             // length of the complete lines (where appending resumes)

  // The records by trial index (size trial_count; the later line wins for a repeated trial).
  // Throws std::invalid_argument for an index outside [0, trial_count).
  std::vector<std::optional<TrialRecord>> Latest(int trial_count, const std::string& where) const;
};

// Reads a journal. A missing file reads as empty. Throws std::invalid_argument (naming file:line)
// for a malformed complete line, a missing or misplaced header, or a line whose fingerprint
// differs from the header's.
JournalContents ReadJournal(const std::filesystem::path& path);

// Writes a whole journal (header, then the records in the given order) atomically: a temporary
// file renamed over `path`. Used by merge.
void WriteJournalFile(const std::filesystem::path& path, const JournalHeader& header,
                      const std::vector<TrialRecord>& records);

// An exclusive flock on a journal file: the lock JournalWriter takes, held from construction to
// destruction (it dies with its process, also under SIGKILL). Merge holds it on its output
// journal, so that it never replaces the journal of a study that is running there.
class JournalLock {
 public:
  // Opens `path` (creating it empty when `create`) and locks it without waiting. Throws
  // std::invalid_argument when another process holds the lock (a study runs there), and
  // std::runtime_error when the file cannot be opened or locked.
  JournalLock(const std::filesystem::path& path, bool create);
  ~JournalLock();
  JournalLock(const JournalLock&) = delete;
  JournalLock& operator=(const JournalLock&) = delete;

  uint64_t SizeBytes() const;  // the locked file's current size

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

// Appends to a journal from many threads. The constructor opens (creating) the file and takes an
// exclusive flock, so that two processes cannot write one journal (the lock dies with its
// process, also under SIGKILL); it throws std::invalid_argument when another process holds it.
class JournalWriter {
 public:
  // sync: fdatasync after an append when the last one is at least a second old, and on close.
  // A finished trial survives SIGKILL without it (the line is in the kernel once write returns);
  // sync adds power-loss safety at a bounded cost.
  JournalWriter(const std::filesystem::path& path, bool sync);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;

  // Keeps the first `bytes` bytes (drops a torn tail, or everything with 0). Not thread-safe.
  void Truncate(uint64_t bytes);
  void WriteHeader(const JournalHeader& header);
  // Thread-safe. Writes the record's line with one write(2) under a mutex and returns the record
  // as parsed back from that line. Throws std::runtime_error when the write fails.
  TrialRecord Append(const TrialRecord& record, const std::string& fingerprint);
  // Thread-safe. Writes `line` (without '\n'), a FormatRecordLine made elsewhere (an MPI worker
  // rank), as it is; the caller has parsed and checked it, and keeps that record: the one Append
  // would have returned. Saves rank 0 a format and a parse per record.
  void AppendLine(std::string_view line);

 private:
  void WriteLine(const std::string& line);  // caller holds mutex_
  std::filesystem::path path_;
  int fd_ = -1;
  bool sync_ = false;
  double last_sync_s_ = 0.0;
  std::mutex mutex_;
};

}  // namespace fotune::studies
