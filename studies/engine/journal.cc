#include "studies/engine/journal.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "util/atomic_file.h"

namespace fotune::studies {

namespace {

constexpr int kJournalVersion = 1;

std::string Dump(const nlohmann::json& json) {
  return json.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::runtime_error SystemError(const std::string& what, const std::filesystem::path& path) {
  return std::runtime_error(fmt::format("{} '{}': {}", what, path.string(), std::strerror(errno)));
}

// Parses a decimal int; false unless the whole text is one.
bool ParseInt(std::string_view text, int* value) {
  if (text.empty()) return false;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), *value);
  return ec == std::errc() && end == text.data() + text.size();
}

const nlohmann::json& Field(const nlohmann::json& json, const char* key, const std::string& where) {
  const auto it = json.find(key);
  if (it == json.end()) throw std::invalid_argument(fmt::format("{}: missing \"{}\"", where, key));
  return *it;
}

int IntField(const nlohmann::json& json, const char* key, const std::string& where) {
  const nlohmann::json& value = Field(json, key, where);
  if (!value.is_number_integer() || value.get<int64_t>() < 0 ||
      value.get<int64_t>() > std::numeric_limits<int>::max()) {
    throw std::invalid_argument(
        fmt::format("{}: \"{}\" must be a non-negative integer, not {}", where, key, Dump(value)));
  }
  return value.get<int>();
}

uint64_t SeedField(const nlohmann::json& json, const std::string& where) {
  const nlohmann::json& value = Field(json, "seed", where);
  if (!value.is_number_unsigned()) {
    throw std::invalid_argument(
        fmt::format("{}: \"seed\" must be an unsigned 64-bit integer, not {}", where, Dump(value)));
  }
  return value.get<uint64_t>();
}

std::string StringField(const nlohmann::json& json, const char* key, const std::string& where) {
  const nlohmann::json& value = Field(json, key, where);
  if (!value.is_string()) {
    throw std::invalid_argument(fmt::format("{}: \"{}\" must be a string", where, key));
  }
  return value.get<std::string>();
}

// The header in the order a reader expects (definition last: it can be long).
nlohmann::ordered_json OrderedHeader(const JournalHeader& header) {
  nlohmann::ordered_json json;
  json["fotune_journal"] = kJournalVersion;
  json["study"] = header.study;
  json["fingerprint"] = header.fingerprint;
  json["seed"] = header.seed;
  json["trial_count"] = header.trial_count;
  json["shard"] = header.shard.ToString();
  json["definition"] = header.definition;
  return json;
}

std::string HeaderLine(const JournalHeader& header) {
  return OrderedHeader(header).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace

std::string Shard::ToString() const { return fmt::format("{}/{}", index, count); }

Shard ParseShard(std::string_view text) {
  const size_t slash = text.find('/');
  Shard shard;
  if (slash == std::string_view::npos || !ParseInt(text.substr(0, slash), &shard.index) ||
      !ParseInt(text.substr(slash + 1), &shard.count)) {
    throw std::invalid_argument(
        fmt::format("--shard '{}': must be I/N with integers 0 <= I < N, for example 0/4", text));
  }
  if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count) {
    throw std::invalid_argument(
        fmt::format("--shard '{}': needs N >= 1 and 0 <= I < N (I is 0-based)", text));
  }
  return shard;
}

nlohmann::json JournalHeader::ToJson() const { return nlohmann::json(OrderedHeader(*this)); }

JournalHeader JournalHeader::FromJson(const nlohmann::json& json, const std::string& where) {
  if (!json.is_object() || !json.contains("fotune_journal")) {
    throw std::invalid_argument(
        fmt::format("{}: not a journal header (no \"fotune_journal\" key)", where));
  }
  if (json["fotune_journal"] != kJournalVersion) {
    throw std::invalid_argument(fmt::format("{}: journal version {} (this fotune reads {})", where,
                                            Dump(json["fotune_journal"]), kJournalVersion));
  }
  JournalHeader header;
  header.study = StringField(json, "study", where);
  header.fingerprint = StringField(json, "fingerprint", where);
  header.seed = SeedField(json, where);
  header.trial_count = IntField(json, "trial_count", where);
  try {
    header.shard = ParseShard(StringField(json, "shard", where));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{}: \"shard\": {}", where, e.what()));
  }
  header.definition = Field(json, "definition", where);
  return header;
}

std::string Fingerprint(const nlohmann::json& definition, uint64_t seed, int trial_count) {
  const nlohmann::json keyed = {
      {"definition", definition}, {"seed", seed}, {"trial_count", trial_count}};
  uint64_t hash = 0xcbf29ce484222325ULL;  // FNV-1a 64
  for (const unsigned char c : Dump(keyed)) {
    hash ^= c;
    hash *= 0x100000001b3ULL;
  }
  // FNV-1a mixes the last bytes poorly: finish with the splitmix64 finaliser, so that studies
  // differing only at the end of the text get visibly different fingerprints.
  hash = (hash ^ (hash >> 30)) * 0xbf58476d1ce4e5b9ULL;
  hash = (hash ^ (hash >> 27)) * 0x94d049bb133111ebULL;
  return fmt::format("{:016x}", hash ^ (hash >> 31));
}

std::string FormatRecordLine(const TrialRecord& record, const std::string& fingerprint) {
  nlohmann::ordered_json line;
  line["trial"] = record.trial;
  line["seed"] = record.seed;
  line["ok"] = record.ok;
  line["time_s"] = std::isfinite(record.time_s) ? std::round(record.time_s * 1e6) / 1e6 : 0.0;
  line["fingerprint"] = fingerprint;
  if (record.ok) {
    line["result"] = record.result;
  } else {
    line["error"] = record.error;
  }
  return line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

TrialRecord ParseRecordLine(std::string_view line, const std::string& where,
                            std::string* fingerprint) {
  nlohmann::json json = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded() || !json.is_object()) {
    throw std::invalid_argument(
        fmt::format("{}: malformed journal line (not a JSON object)", where));
  }
  TrialRecord record;
  record.trial = IntField(json, "trial", where);
  record.seed = SeedField(json, where);
  const nlohmann::json& ok = Field(json, "ok", where);
  if (!ok.is_boolean()) throw std::invalid_argument(where + ": \"ok\" must be true or false");
  record.ok = ok.get<bool>();
  if (const auto it = json.find("time_s"); it != json.end() && it->is_number()) {
    record.time_s = it->get<double>();
  }
  *fingerprint = StringField(json, "fingerprint", where);
  if (record.ok) {
    record.result = std::move(json["result"]);
  } else {
    record.error = StringField(json, "error", where);
  }
  return record;
}

std::vector<std::optional<TrialRecord>> JournalContents::Latest(int trial_count,
                                                                const std::string& where) const {
  std::vector<std::optional<TrialRecord>> slots(trial_count);
  for (const TrialRecord& record : records) {
    if (record.trial >= trial_count) {
      throw std::invalid_argument(fmt::format("{}: trial {} is outside the study's {} trials",
                                              where, record.trial, trial_count));
    }
    slots[record.trial] = record;
  }
  return slots;
}

JournalContents ReadJournal(const std::filesystem::path& path) {
  JournalContents contents;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (!std::filesystem::exists(path)) return contents;
    throw std::invalid_argument(fmt::format("cannot read journal '{}'", path.string()));
  }
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  size_t start = 0;
  int line_number = 0;
  while (start < text.size()) {
    const size_t end = text.find('\n', start);
    ++line_number;
    if (end == std::string::npos) {  // a torn write: ignored, and cut off before appending
      contents.torn_tail = true;
      break;
    }
    const std::string_view line(text.data() + start, end - start);
    const std::string where = fmt::format("{}:{}", path.string(), line_number);
    if (line_number == 1) {
      const nlohmann::json json = nlohmann::json::parse(line, nullptr, false);
      if (json.is_discarded()) {
        throw std::invalid_argument(where + ": malformed journal header (not JSON)");
      }
      contents.header = JournalHeader::FromJson(json, where);
    } else {
      std::string fingerprint;
      contents.records.push_back(ParseRecordLine(line, where, &fingerprint));
      if (fingerprint != contents.header->fingerprint) {
        throw std::invalid_argument(fmt::format(
            "{}: fingerprint {} differs from the journal header's {}: a line of another study",
            where, fingerprint, contents.header->fingerprint));
      }
    }
    start = end + 1;
    contents.valid_bytes = start;
  }
  return contents;
}

void WriteJournalFile(const std::filesystem::path& path, const JournalHeader& header,
                      const std::vector<TrialRecord>& records) {
  std::string text = HeaderLine(header) + '\n';
  for (const TrialRecord& record : records) {
    text += FormatRecordLine(record, header.fingerprint);
    text += '\n';
  }
  util::WriteFileAtomically(path, text);
}

namespace {

// Opens `path` with `flags` and takes its exclusive flock without waiting (see JournalLock).
int OpenLocked(const std::filesystem::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int error = errno;
    const std::string why = error == ELOOP    ? "it is a symbolic link (fotune writes no links)"
                            : error == EISDIR ? "it is a directory"
                                              : std::strerror(error);
    throw util::FileError(fmt::format("cannot open journal '{}': {}", path.string(), why));
  }
  struct stat info {};
  if (::fstat(fd, &info) != 0 || !S_ISREG(info.st_mode)) {
    ::close(fd);
    throw util::FileError(
        fmt::format("cannot open journal '{}': it is not a regular file", path.string()));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    ::close(fd);
    if (error == EWOULDBLOCK) {
      throw std::invalid_argument(fmt::format(
          "journal '{}' is in use by another process (it holds the lock): one process per "
          "study directory",
          path.string()));
    }
    errno = error;
    throw SystemError("cannot lock journal", path);
  }
  return fd;
}

}  // namespace

JournalLock::JournalLock(const std::filesystem::path& path, bool create)
    : path_(path), fd_(OpenLocked(path, O_RDONLY | O_NOFOLLOW | (create ? O_CREAT : 0))) {}

JournalLock::~JournalLock() { ::close(fd_); }

uint64_t JournalLock::SizeBytes() const {
  struct stat info {};
  if (::fstat(fd_, &info) != 0) throw SystemError("cannot stat journal", path_);
  return static_cast<uint64_t>(info.st_size);
}

JournalWriter::JournalWriter(const std::filesystem::path& path, bool sync)
    : path_(path),
      fd_(OpenLocked(path, O_WRONLY | O_CREAT | O_APPEND | O_NOFOLLOW)),
      sync_(sync),
      last_sync_s_(SteadySeconds()) {}

JournalWriter::~JournalWriter() {
  if (fd_ < 0) return;
  if (sync_) ::fdatasync(fd_);
  ::close(fd_);  // releases the lock
}

void JournalWriter::Truncate(uint64_t bytes) {
  if (::ftruncate(fd_, static_cast<off_t>(bytes)) != 0) {
    throw SystemError("cannot truncate journal", path_);
  }
}

void JournalWriter::WriteLine(const std::string& line) {
  const std::string data = line + '\n';
  size_t done = 0;
  while (done < data.size()) {  // O_APPEND: one write normally takes the whole line
    const ssize_t n = ::write(fd_, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw SystemError("cannot append to journal", path_);
    }
    done += static_cast<size_t>(n);
  }
  if (sync_) {
    const double now = SteadySeconds();
    if (now - last_sync_s_ >= 1.0) {
      ::fdatasync(fd_);
      last_sync_s_ = now;
    }
  }
}

void JournalWriter::WriteHeader(const JournalHeader& header) {
  std::lock_guard lock(mutex_);
  WriteLine(HeaderLine(header));
}

TrialRecord JournalWriter::Append(const TrialRecord& record, const std::string& fingerprint) {
  const std::string line = FormatRecordLine(record, fingerprint);
  {
    std::lock_guard lock(mutex_);
    WriteLine(line);
  }
  std::string ignored;
  return ParseRecordLine(line, path_.string(), &ignored);
}

void JournalWriter::AppendLine(std::string_view line) {
  const std::string copy(line);
  std::lock_guard lock(mutex_);
  WriteLine(copy);
}

}  // namespace fotune::studies
