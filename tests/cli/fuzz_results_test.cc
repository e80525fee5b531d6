// A bounded fuzz of the result files fotune reads back, through the built `fotune`
// (FOTUNE_BINARY): small real result trees (simulate, tune, Monte Carlo, multistart and NSGA-II
// Pareto studies) made once, then seeded mutations of one of their JSON, JSONL or CSV files
// (types, dropped keys, empty arrays, huge/negative/non-finite numbers, deep nesting, truncation,
// random bytes, duplicate keys, long strings) read by `report DIR`, `merge --out OUT DIR` and
// `study FILE --out DIR --resume`. For every mutant: exit code 0, 1 or 2 only (no signal, no
// exit 3, no hang), and on exit 2 stderr names the file. FOTUNE_FUZZ_RUNS sets the number of
// mutants (default 1000, about a minute on two cores); FOTUNE_FUZZ_SEED the seed (default
// 20261225).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#ifndef FOTUNE_BINARY
#error "FOTUNE_BINARY must name the fotune executable"
#endif

extern char** environ;

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct RunResult {
  int code = -1;   // exit code, or -1
  int signal = 0;  // the signal that ended it, or 0
  bool timed_out = false;
  std::string err;
};

// Runs fotune with `args` in `cwd`, stdout to /dev/null, stderr kept; killed after `timeout_s`.
RunResult RunFotune(const std::vector<std::string>& args, const fs::path& cwd, double timeout_s) {
  std::vector<std::string> argv_s = {FOTUNE_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const fs::path err_file = cwd / "stderr.txt";
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addchdir_np(&actions, cwd.c_str());
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_file.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  RunResult r;
  if (posix_spawn(&pid, FOTUNE_BINARY, &actions, nullptr, argv.data(), environ) != 0) {
    posix_spawn_file_actions_destroy(&actions);
    return r;
  }
  posix_spawn_file_actions_destroy(&actions);
  const auto start = std::chrono::steady_clock::now();
  int status = 0;
  while (true) {
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
        timeout_s) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      r.timed_out = true;
      return r;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  if (WIFEXITED(status)) r.code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  r.err = ReadText(err_file);
  return r;
}

// One mutation of a result file's text (JSON, JSON lines or CSV).
class Mutator {
 public:
  explicit Mutator(uint64_t seed) : rng_(seed) {}

  std::string Mutate(const std::string& text, bool jsonl, bool csv) {
    const int kind = Pick(8);
    if (kind == 0) return text.substr(0, static_cast<size_t>(Pick(Size(text))));
    if (kind == 1) return RandomBytes(text);
    if (csv) return MutateCsv(text);
    if (!jsonl) return MutateDocument(text);
    // One line of a journal; the others kept.
    std::vector<std::string> lines;
    std::stringstream in(text);
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    if (lines.empty()) return text;
    const size_t at = static_cast<size_t>(Pick(static_cast<int>(lines.size())));
    if (Pick(6) == 0) {
      lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(at));
    } else if (Pick(6) == 0) {
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(at), lines[at]);  // duplicated
    } else {
      lines[at] = MutateDocument(lines[at], true);
    }
    std::string out;
    for (const auto& l : lines) out += l + "\n";
    return out;
  }

 private:
  int Pick(int n) { return n <= 0 ? 0 : std::uniform_int_distribution<int>(0, n - 1)(rng_); }
  static int Size(const std::string& s) { return static_cast<int>(s.size()); }

  std::string RandomBytes(std::string text) {
    const int n = 1 + Pick(8);
    for (int i = 0; i < n && !text.empty(); ++i) {
      text[static_cast<size_t>(Pick(Size(text)))] = static_cast<char>(Pick(256));
    }
    return text;
  }

  std::string MutateCsv(std::string text) {
    static const std::vector<std::string> cells = {
        "nan", "inf", "-1e309", "x", "", ",,,", "1e999", "\"", "-0", "99999999999999999999"};
    const int kind = Pick(4);
    if (kind == 0) return text.substr(0, text.find('\n') + 1);  // the header only
    if (kind == 1) return "";
    const size_t at = static_cast<size_t>(Pick(Size(text)));
    const size_t comma = text.find(',', at);
    if (comma == std::string::npos) return text + cells[static_cast<size_t>(Pick(10))];
    return text.insert(comma + 1, cells[static_cast<size_t>(Pick(10))] + (kind == 2 ? "," : ""));
  }

  static void Collect(const json& node, const json::json_pointer& at,
                      std::vector<json::json_pointer>& out) {
    out.push_back(at);
    if (node.is_object()) {
      for (const auto& [key, value] : node.items()) Collect(value, at / key, out);
    } else if (node.is_array()) {
      for (size_t i = 0; i < node.size(); ++i) Collect(node[i], at / i, out);
    }
  }

  json Value() {
    static const std::vector<json> values = {0,
                                             -1,
                                             1e300,
                                             -1e300,
                                             0.5,
                                             -3,
                                             "x",
                                             "",
                                             true,
                                             nullptr,
                                             json::array(),
                                             json::object(),
                                             json::array({1, "2", nullptr}),
                                             1e-300,
                                             -0.0,
                                             4294967296.0,
                                             18446744073709551615u,
                                             -9223372036854775807LL,
                                             "nan",
                                             json::object({{"a", 1}}),
                                             json::array({json::array()}),
                                             std::string(100000, 'x')};
    return values[static_cast<size_t>(Pick(static_cast<int>(values.size())))];
  }

  std::string MutateDocument(const std::string& text, bool one_line = false) {
    const json doc = json::parse(text, nullptr, false);
    if (doc.is_discarded()) return text;
    const int kind = Pick(7);
    if (kind == 0) {  // deep nesting in one value
      const int depth = 60 + Pick(100000);
      const std::string s = doc.dump();
      const size_t at = s.rfind('}');
      if (at == std::string::npos) return s;
      return s.substr(0, at) + ",\"deep\":" + std::string(static_cast<size_t>(depth), '[') +
             std::string(static_cast<size_t>(depth), ']') + "}";
    }
    json copy = doc;
    std::vector<json::json_pointer> paths;
    Collect(copy, json::json_pointer(), paths);
    const json::json_pointer at = paths[static_cast<size_t>(Pick(static_cast<int>(paths.size())))];
    json& node = copy[at];
    std::string dup;
    switch (kind) {
      case 1:  // a key or an entry dropped
        if (!at.empty()) {
          json& parent = copy[at.parent_pointer()];
          if (parent.is_object()) parent.erase(at.back());
          if (parent.is_array() && !parent.empty()) parent.erase(parent.size() - 1);
        }
        break;
      case 2:  // an emptied container
        if (node.is_array()) node = json::array();
        if (node.is_object()) node = json::object();
        break;
      case 3:  // a duplicated key, as text
        if (!at.empty() && copy[at.parent_pointer()].is_object()) {
          dup = json(at.back()).dump() + ":" + Value().dump();
        }
        break;
      default:  // another value or type
        node = Value();
        break;
    }
    std::string out = one_line ? copy.dump() : copy.dump(2);
    if (!dup.empty()) {
      const size_t brace = out.find('{');
      if (brace != std::string::npos) out.insert(brace + 1, dup + ",");
    }
    if (Pick(10) == 0) {  // numbers a double cannot hold, as raw text
      const size_t colon = out.find(':', static_cast<size_t>(Pick(Size(out))));
      if (colon != std::string::npos) out.insert(colon + 1, " 1e309,\"zz_overflow\":");
    }
    return out;
  }

  std::mt19937_64 rng_;
};

struct Tree {
  std::string name;   // a folder under base/
  std::string study;  // the study file, or empty
};

// Runs fotune in `dir`; fails the test when it does not end with exit 0.
void MustRun(const std::vector<std::string>& args, const fs::path& dir) {
  const RunResult r = RunFotune(args, dir, 120.0);
  ASSERT_EQ(r.code, 0) << args[0] << " " << (args.size() > 1 ? args[1] : "") << ": " << r.err;
}

// The base trees under dir/base: one per result kind.
void MakeTrees(const fs::path& source, const fs::path& dir, std::vector<Tree>& trees) {
  const std::string kase = (source / "studies/cases/paper_chua.json").string();
  const std::string gains = (source / "studies/gains/paper.json").string();
  const std::string space = (source / "studies/spaces/paper_core.json").string();
  const std::string ise = (source / "studies/objectives/ise.json").string();
  ASSERT_NO_FATAL_FAILURE(MustRun(
      {"simulate", "--case", kase, "--gains", gains, "--T", "0.2", "--out", "base/sim"}, dir));
  ASSERT_NO_FATAL_FAILURE(
      MustRun({"tune", "--case", kase, "--gains", gains, "--space", space, "--objective", ise,
               "--T", "0.2", "--max-evals", "6", "--out", "base/tune"},
              dir));
  trees = {{"sim", ""}, {"tune", ""}};
  const json base = {{"seed", 3}, {"case", kase}, {"gains", gains}, {"horizon_s", 0.2}};
  json mc = base, ms = base, po = base;
  mc.update({{"name", "mc"},
             {"kind", "montecarlo"},
             {"montecarlo",
              {{"samples", 4},
               {"uncertainty", {{"x0_abs", 0.1}, {"plant_parameters_pct", 5}}},
               {"pass", {{"max_abs_u", 1e9}}},
               {"envelope_dt_s", 0.05}}}});
  ms.update({{"name", "ms"},
             {"kind", "multistart"},
             {"space", space},
             {"objective", ise},
             {"multistart",
              {{"starts", 2},
               {"optimizers", {"nlopt:LN_COBYLA"}},
               {"max_evals", 6},
               {"conditions", "ab"},
               {"base_start", true}}}});
  po.update({{"name", "po"},
             {"kind", "pareto"},
             {"space", space},
             {"pareto",
              {{"objectives", {"ise", "max_abs_u"}},
               {"method", "nsga2"},
               {"conditions", "ab"},
               {"reference", {1.0, 500}},
               {"nsga2", {{"population", 8}, {"generations", 2}}}}}});
  for (const json* study : {&mc, &ms, &po}) {
    const std::string name = (*study)["name"];
    const std::string file = (dir / (name + ".json")).string();
    std::ofstream(file) << study->dump(2);
    ASSERT_NO_FATAL_FAILURE(MustRun(
        {"study", file, "--out", "base/" + name, "--quiet", "--no-plot", "--threads", "1"}, dir));
    trees.push_back({name, file});
  }
}

std::vector<fs::path> ReadableFiles(const fs::path& root) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    const std::string ext = e.path().extension().string();
    if (e.is_regular_file() && (ext == ".json" || ext == ".jsonl" || ext == ".csv")) {
      files.push_back(e.path());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(FuzzResults, EveryMutatedResultEndsWithExitCode0To2NamingTheFile) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  ASSERT_NE(root, nullptr);
  const fs::path source = root;
  const int runs =
      std::getenv("FOTUNE_FUZZ_RUNS") ? std::atoi(std::getenv("FOTUNE_FUZZ_RUNS")) : 1000;
  const uint64_t seed = std::getenv("FOTUNE_FUZZ_SEED")
                            ? std::strtoull(std::getenv("FOTUNE_FUZZ_SEED"), nullptr, 10)
                            : 20261225u;
  const fs::path dir = fs::temp_directory_path() / ("fotune_fuzzr_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<Tree> trees;
  ASSERT_NO_FATAL_FAILURE(MakeTrees(source, dir, trees));
  std::map<std::string, std::vector<fs::path>> files;  // relative to the tree
  for (const auto& t : trees) {
    for (const auto& f : ReadableFiles(dir / "base" / t.name)) {
      files[t.name].push_back(fs::relative(f, dir / "base" / t.name));
    }
  }

  Mutator mutate(seed);
  std::mt19937_64 pick(seed + 1);
  std::map<int, int> codes;
  std::map<std::string, int> per_command;
  int failures = 0;
  for (int k = 0; k < runs; ++k) {
    const Tree& tree = trees[pick() % trees.size()];
    const auto& candidates = files[tree.name];
    const fs::path rel = candidates[pick() % candidates.size()];
    const fs::path work = dir / ("run_" + std::to_string(k));
    const fs::path copy = work / tree.name;
    fs::create_directories(work);
    fs::copy(dir / "base" / tree.name, copy, fs::copy_options::recursive);
    const std::string text = ReadText(copy / rel);
    const std::string ext = rel.extension().string();
    {
      std::ofstream out(copy / rel, std::ios::binary | std::ios::trunc);
      out << mutate.Mutate(text, ext == ".jsonl", ext == ".csv");
    }
    const int command = tree.study.empty() ? 0 : static_cast<int>(pick() % 3);
    std::vector<std::string> args;
    if (command == 0) {
      args = {"report", tree.name};
    } else if (command == 1) {
      args = {"merge", "--out", "merged", tree.name};
    } else {
      args = {"study",   tree.study,  "--out",     tree.name, "--resume",
              "--quiet", "--no-plot", "--threads", "1"};
    }
    per_command[args[0]]++;
    const RunResult r = RunFotune(args, work, 60.0);
    codes[r.timed_out ? -2 : (r.signal ? -100 - r.signal : r.code)]++;
    const bool code_ok = r.code == 0 || r.code == 1 || r.code == 2;
    const bool named = r.code != 2 || r.err.find(rel.filename().string()) != std::string::npos;
    if (!code_ok || r.signal != 0 || r.timed_out || !named) {
      ++failures;
      std::string line;
      for (const auto& a : args) line += a + " ";
      ADD_FAILURE() << "mutant " << k << " of " << tree.name << "/" << rel.string() << " (kept in "
                    << work << "): exit " << r.code << ", signal " << r.signal
                    << (r.timed_out ? ", timed out" : "")
                    << (named ? "" : ", stderr does not name the file") << "\n  fotune " << line
                    << "\n  " << r.err.substr(0, 400);
    } else {
      fs::remove_all(work);
    }
  }
  if (failures == 0) fs::remove_all(dir);
  std::cout << "fuzz_results: " << runs << " mutants (report " << per_command["report"]
            << ", merge " << per_command["merge"] << ", resume " << per_command["study"]
            << "); exit codes:";
  for (const auto& [code, n] : codes) std::cout << " " << code << ":" << n;
  std::cout << "\n";
  // The mix must exercise both sides: mutants accepted and mutants refused.
  EXPECT_GT(codes[2], runs / 20);
  EXPECT_GT(codes[0] + codes[1], runs / 20);
  RecordProperty("mutants", runs);
  RecordProperty("exit0", codes[0]);
  RecordProperty("exit1", codes[1]);
  RecordProperty("exit2", codes[2]);
}

// One regression input per class the fuzz found: each is exit 2 naming the file.
TEST(FuzzResults, FoundClassesAreBadInputNamingTheFile) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  ASSERT_NE(root, nullptr);
  const fs::path dir = fs::temp_directory_path() / ("fotune_fuzzr_reg_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<Tree> trees;
  ASSERT_NO_FATAL_FAILURE(MakeTrees(root, dir, trees));
  const std::string ms_study = trees[3].study;
  struct Mutant {
    std::string tree, file, from, to;  // the first `from` in tree/file replaced by `to`
    std::vector<std::string> args;
    std::string message;  // stderr holds it
  };
  const std::vector<std::string> resume = {"study",   ms_study,    "--out",     "ms", "--resume",
                                           "--quiet", "--no-plot", "--threads", "1"};
  const std::vector<Mutant> mutants = {
      // A journal's history entry emptied: was a segfault (an index past an empty array).
      {"ms", "trials.jsonl", "\"history\":[[", "\"history\":[[],[", resume,
       "result.history: must hold [cost, feasible] pairs, got []"},
      // A journal's result field of another type: was exit 3 (a JSON type error).
      {"ms", "trials.jsonl", "\"feasible\":true", "\"feasible\":null", resume,
       "trials.jsonl: a resumed trial's result does not hold what fotune writes"},
      // A result file that is not an object: named the directory only.
      {"sim",
       "metrics.json",
       "{",
       "[1, {",
       {"report", "sim"},
       "metrics.json: (root): must be a JSON object, got array"},
  };
  for (size_t k = 0; k < mutants.size(); ++k) {
    const Mutant& m = mutants[k];
    const fs::path work = dir / ("reg_" + std::to_string(k));
    fs::create_directories(work);
    fs::copy(dir / "base" / m.tree, work / m.tree, fs::copy_options::recursive);
    const fs::path file = work / m.tree / m.file;
    std::string text = ReadText(file);
    const size_t at = text.find(m.from);
    ASSERT_NE(at, std::string::npos) << m.from;
    text.replace(at, m.from.size(), m.to);
    if (m.file == "metrics.json") text += "]";
    std::ofstream(file, std::ios::binary | std::ios::trunc) << text;
    const RunResult r = RunFotune(m.args, work, 60.0);
    EXPECT_EQ(r.code, 2) << m.message << ": " << r.err;
    EXPECT_NE(r.err.find(m.message), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(m.tree + "/" + m.file), std::string::npos) << r.err;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace fotune
