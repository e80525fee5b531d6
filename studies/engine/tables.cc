#include "studies/engine/tables.h"

#include <fmt/format.h>

#include <map>
#include <sstream>
#include <stdexcept>

#include "studies/engine/engine.h"
#include "util/atomic_file.h"

namespace fotune::studies {

namespace {

bool IsScalar(const nlohmann::json& value) {
  return value.is_primitive();  // null, boolean, number, string
}

void Flatten(const nlohmann::json& value, const std::string& prefix,
             std::vector<std::pair<std::string, nlohmann::json>>* out) {
  if (value.is_object()) {
    for (const auto& [key, item] : value.items()) {
      Flatten(item, prefix.empty() ? key : prefix + "." + key, out);
    }
  } else if (value.is_array()) {
    if (value.size() > kMaxFlatArray) return;
    for (const nlohmann::json& item : value) {
      if (!IsScalar(item)) return;
    }
    for (size_t i = 0; i < value.size(); ++i) {
      out->emplace_back(fmt::format("{}[{}]", prefix, i), value[i]);
    }
  } else {
    out->emplace_back(prefix.empty() ? "result" : prefix, value);
  }
}

std::string CellText(const nlohmann::json& value) {
  if (value.is_null()) return "";
  if (value.is_string()) return value.get<std::string>();
  return value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace

std::vector<std::pair<std::string, nlohmann::json>> FlattenScalars(const nlohmann::json& value,
                                                                   const std::string& prefix) {
  std::vector<std::pair<std::string, nlohmann::json>> out;
  Flatten(value, prefix, &out);
  return out;
}

std::string CsvCell(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (const char c : text) {
    if (c == '"') quoted += '"';
    quoted += c;
  }
  return quoted + "\"";
}

void WriteTrialsCsv(std::ostream& out, const std::vector<std::optional<TrialRecord>>& trials) {
  const std::vector<std::string> fixed = {"trial", "seed", "ok", "error"};
  std::vector<std::string> columns = fixed;
  std::map<std::string, size_t> column_of;
  for (size_t i = 0; i < fixed.size(); ++i) column_of[fixed[i]] = i;

  std::vector<std::pair<const TrialRecord*, std::vector<std::pair<size_t, std::string>>>> rows;
  for (const std::optional<TrialRecord>& record : trials) {
    if (!record) continue;
    std::vector<std::pair<size_t, std::string>> cells;
    if (record->ok) {
      for (auto& [name, value] : FlattenScalars(record->result)) {
        const std::string key =
            column_of.count(name) > 0 && column_of[name] < fixed.size() ? "result." + name : name;
        auto [it, inserted] = column_of.emplace(key, columns.size());
        if (inserted) columns.push_back(key);
        cells.emplace_back(it->second, CellText(value));
      }
    }
    rows.emplace_back(&*record, std::move(cells));
  }

  for (size_t c = 0; c < columns.size(); ++c) out << (c > 0 ? "," : "") << CsvCell(columns[c]);
  out << "\n";
  for (const auto& [record, cells] : rows) {
    std::vector<std::string> row(columns.size());
    row[0] = std::to_string(record->trial);
    row[1] = std::to_string(record->seed);
    row[2] = record->ok ? "true" : "false";
    row[3] = record->error;
    for (const auto& [column, text] : cells) row[column] = text;
    for (size_t c = 0; c < row.size(); ++c) out << (c > 0 ? "," : "") << CsvCell(row[c]);
    out << "\n";
  }
}

nlohmann::ordered_json StudySummary(const JournalHeader& header,
                                    const std::vector<std::optional<TrialRecord>>& trials,
                                    const nlohmann::json& result) {
  int in_shard = 0, finished = 0, failed = 0;
  nlohmann::ordered_json failures = nlohmann::ordered_json::array();
  for (int i = 0; i < header.trial_count; ++i) {
    if (!header.shard.Owns(i)) continue;
    ++in_shard;
    if (i >= static_cast<int>(trials.size()) || !trials[i]) continue;
    ++finished;
    if (!trials[i]->ok) {
      ++failed;
      failures.push_back({{"trial", i}, {"error", trials[i]->error}});
    }
  }
  nlohmann::ordered_json summary;
  summary["study"] = header.study;
  summary["fingerprint"] = header.fingerprint;
  summary["seed"] = header.seed;
  summary["trial_count"] = header.trial_count;
  summary["shard"] = header.shard.ToString();
  summary["trials"] = {{"in_shard", in_shard},
                       {"finished", finished},
                       {"ok", finished - failed},
                       {"failed", failed},
                       {"missing", in_shard - finished}};
  summary["failures"] = std::move(failures);
  if (!result.is_null()) summary["result"] = result;
  return summary;
}

void WriteStudyOutputs(const std::filesystem::path& out_dir, const nlohmann::ordered_json& summary,
                       const std::vector<std::optional<TrialRecord>>& trials) {
  util::WriteFileAtomically(
      out_dir / "summary.json",
      summary.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n");
  std::ostringstream csv;
  WriteTrialsCsv(csv, trials);
  util::WriteFileAtomically(out_dir / "trials.csv", csv.str());
}

}  // namespace fotune::studies
