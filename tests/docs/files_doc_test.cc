// docs/files.md against the readers: every example loads, and at every object of every example
// the keys the reader accepts (its unknown-key error's "allowed" list) are documented, and every
// documented key is accepted somewhere. The docs, the readers and the allowed lists cannot drift.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/model/gains.h"
#include "sim/model/metrics.h"
#include "studies/kinds/study_file.h"
#include "tuning/objective.h"
#include "tuning/space.h"

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Doc {
  std::map<std::string, std::set<std::string>> keys;         // kind -> documented keys
  std::map<std::string, std::vector<std::string>> examples;  // kind -> JSON texts
};

fs::path Source() {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  return fs::absolute(root ? root : ".");
}

Doc ReadDoc() {
  std::ifstream in(Source() / "docs/files.md");
  Doc doc;
  std::string line, keys_kind, example_kind, block;
  bool in_block = false;
  const std::regex keys_marker(R"(<!-- keys: (\w+) -->)"),
      example_marker(R"(<!-- example: (\w+) -->)");
  const std::regex row(R"(^\| `([^`]+)` \|)");
  std::smatch m;
  while (std::getline(in, line)) {
    if (in_block) {
      if (line == "```") {
        doc.examples[example_kind].push_back(block);
        in_block = false;
        example_kind.clear();
      } else {
        block += line + "\n";
      }
      continue;
    }
    if (std::regex_search(line, m, keys_marker)) {
      keys_kind = m[1];
    } else if (std::regex_search(line, m, example_marker)) {
      example_kind = m[1];
    } else if (line == "```json" && !example_kind.empty()) {
      in_block = true;
      block.clear();
    } else if (!keys_kind.empty() && std::regex_search(line, m, row)) {
      doc.keys[keys_kind].insert(m[1]);
    } else if (!keys_kind.empty() && !line.starts_with("|")) {
      if (!doc.keys[keys_kind].empty()) keys_kind.clear();
    }
  }
  return doc;
}

class DocsFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("fotune_docs_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    for (const char* folder : {"cases", "gains", "spaces", "objectives"}) {
      fs::create_directory_symlink(Source() / "studies" / folder, dir_ / folder);
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Loads `j` as a file of `kind`; throws what the reader throws.
  void Load(const std::string& kind, const json& j) const {
    const fs::path file = dir_ / (kind + "_example.json");
    std::ofstream(file) << j.dump(2);
    if (kind == "case") io::LoadCaseFile(file.string());
    if (kind == "gains") io::LoadGainFile(file.string());
    if (kind == "space") tuning::Space::Load(file.string(), model::PaperGains());
    if (kind == "objective") tuning::Objective::Load(file.string());
    if (kind == "study") studies::LoadStudy(file.string());
  }

  fs::path dir_;
};

// Whether the documented key `row` names the key `key` at `prefix` ("" the root): the row is
// prefix.key, or a wildcard "*.<last segment of prefix>.key", or "<metric>" for a metric name.
bool Documents(const std::string& row, const std::string& prefix, const std::string& key) {
  const std::string full = prefix.empty() ? key : prefix + "." + key;
  if (row == full) return true;
  const auto metrics = model::MetricNames();
  if (row == (prefix.empty() ? "" : prefix + ".") + "<metric>") {
    return std::find(metrics.begin(), metrics.end(), key) != metrics.end();
  }
  if (!row.starts_with("*.")) return false;
  const size_t dot = row.rfind('.');
  const std::string parent = row.substr(2, dot - 2), name = row.substr(dot + 1);
  const bool parent_ok = prefix == parent || prefix.ends_with("." + parent);
  if (!parent_ok) return false;
  if (name == key) return true;
  return name == "<metric>" && std::find(metrics.begin(), metrics.end(), key) != metrics.end();
}

TEST_F(DocsFiles, EveryExampleLoadsAndEveryAcceptedKeyIsDocumented) {
  const Doc doc = ReadDoc();
  for (const char* kind : {"case", "gains", "space", "objective", "study"}) {
    SCOPED_TRACE(kind);
    ASSERT_FALSE(doc.keys.count(kind) == 0 || doc.keys.at(kind).empty()) << "no key table";
    ASSERT_GT(doc.examples.count(kind), 0u) << "no example";
    const std::set<std::string>& documented = doc.keys.at(kind);
    std::set<std::string> accepted_rows;  // documented rows some reader accepted
    for (const std::string& text : doc.examples.at(kind)) {
      const json example = json::parse(text);
      ASSERT_NO_THROW(Load(kind, example)) << text;
      // Every object of the example, with its documentation prefix.
      std::function<void(const json&, const json::json_pointer&, const std::string&)> visit =
          [&](const json& node, const json::json_pointer& at, const std::string& prefix) {
            // An object whose keys are the user's names (plant parameters) has no allowed list;
            // its values are documented under prefix.<name>.
            bool free_keys = false;
            for (const std::string& row : documented) {
              if (Documents(row, prefix, "<name>")) {
                free_keys = true;
                accepted_rows.insert(row);
              }
            }
            if (free_keys) {
              for (const auto& [key, value] : node.items()) {
                visit(value, at / key, prefix + ".<name>");
              }
            } else if (node.is_object()) {
              json bad = example;
              bad[at]["zz_unknown"] = 1;
              std::string message = "(accepted)";
              try {
                Load(kind, bad);
              } catch (const std::invalid_argument& e) {
                message = e.what();
              }
              std::smatch m;
              const std::regex allowed(R"(zz_unknown: unknown key \(allowed: ([^)]*)\))");
              ASSERT_TRUE(std::regex_search(message, m, allowed))
                  << "at '" << prefix << "': " << message;
              std::stringstream keys(m[1].str());
              for (std::string key; std::getline(keys, key, ',');) {
                key.erase(0, key.find_first_not_of(' '));
                bool found = false;
                for (const std::string& row : documented) {
                  if (Documents(row, prefix, key)) {
                    found = true;
                    accepted_rows.insert(row);
                  }
                }
                EXPECT_TRUE(found) << "'" << (prefix.empty() ? key : prefix + "." + key)
                                   << "' is accepted but not documented in docs/files.md";
              }
            }
            if (node.is_object() && !free_keys) {
              for (const auto& [key, value] : node.items()) {
                visit(value, at / key, prefix.empty() ? key : prefix + "." + key);
              }
            } else if (node.is_array()) {
              for (size_t i = 0; i < node.size(); ++i) visit(node[i], at / i, prefix + "[]");
            }
          };
      visit(example, json::json_pointer(), "");
    }
    for (const std::string& row : documented) {
      EXPECT_TRUE(accepted_rows.count(row)) << "'" << row
                                            << "' is documented but no reader accepted it in "
                                               "the examples (stale, or add an example)";
    }
  }
}

}  // namespace
}  // namespace fotune
