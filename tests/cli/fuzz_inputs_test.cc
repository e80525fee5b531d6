// A bounded fuzz of every input file kind through the built `fotune` (FOTUNE_BINARY): seeded
// mutations of the shipped case, gains, space, objective and study files (types, missing and
// unknown keys, NaN/Inf/huge/negative values, wrong lengths, truncation, deep nesting, invalid
// UTF-8, bad muparser expressions). For every input: exit code 0, 1 or 2 only, no signal, no
// hang, and nothing under --out when the exit code is 2. FOTUNE_FUZZ_RUNS sets the number of
// inputs (default 1000); FOTUNE_FUZZ_SEED the seed (default 20261216).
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
};

// Runs fotune with `args` in `cwd`, output to /dev/null; killed after `timeout_s`.
RunResult RunFotune(const std::vector<std::string>& args, const fs::path& cwd, double timeout_s) {
  std::vector<std::string> argv_s = {FOTUNE_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addchdir_np(&actions, cwd.c_str());
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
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
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  if (WIFEXITED(status)) r.code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  return r;
}

// One mutation of a JSON document, as text.
class Mutator {
 public:
  explicit Mutator(uint64_t seed) : rng_(seed) {}

  std::string Mutate(const json& doc) {
    const int kind = Pick(10);
    if (kind == 0) return Truncate(doc.dump(2));
    if (kind == 1) return DeepNesting(doc);
    if (kind == 2) return InvalidUtf8(doc.dump(2));
    json copy = doc;
    std::vector<json::json_pointer> paths;
    Collect(copy, json::json_pointer(), paths);
    const json::json_pointer at = paths[static_cast<size_t>(Pick(static_cast<int>(paths.size())))];
    json& node = copy[at];
    switch (kind) {
      case 3:  // remove a key or an array entry
        if (!at.empty()) {
          json& parent = copy[at.parent_pointer()];
          if (parent.is_object()) parent.erase(at.back());
          if (parent.is_array() && !parent.empty()) parent.erase(parent.size() - 1);
        }
        break;
      case 4:  // an unknown key
        if (node.is_object()) node["zz_" + std::to_string(Pick(100))] = 1;
        break;
      case 5:  // a wrong length
        if (node.is_array()) {
          if (Pick(2) && !node.empty()) {
            node.erase(node.size() - 1);
          } else {
            node.push_back(node.empty() ? json(1) : node.back());
          }
        }
        break;
      case 6:  // a bad expression
        node = BadExpression();
        break;
      default:  // another value or type
        node = Value();
        break;
    }
    std::string text = copy.dump(2);
    // Numbers JSON cannot hold as doubles, as raw text.
    if (Pick(8) == 0) {
      const size_t colon = text.find(':', static_cast<size_t>(Pick(static_cast<int>(text.size()))));
      if (colon != std::string::npos) text.insert(colon + 1, " 1e309,\"zz_overflow\":");
    }
    return text;
  }

 private:
  int Pick(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng_); }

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
                                             3,
                                             2.5e-7,
                                             "x",
                                             "",
                                             true,
                                             nullptr,
                                             json::array(),
                                             json::object(),
                                             json::array({1, 2, 3}),
                                             1e-300,
                                             64,
                                             -0.0,
                                             "nlopt:GN_ISRES",
                                             "ceres",
                                             "linear",
                                             "../x",
                                             "a b",
                                             "log"};
    return values[static_cast<size_t>(Pick(static_cast<int>(values.size())))];
  }

  json BadExpression() {
    static const std::vector<std::string> e = {"x1 +",    "sin(", "y9",  "1/0",   "x3*x3",
                                               "t^1e308", "",     "(((", "x1 x2", "sqrt(-1)"};
    return e[static_cast<size_t>(Pick(static_cast<int>(e.size())))];
  }

  std::string Truncate(const std::string& text) {
    return text.substr(0, static_cast<size_t>(Pick(static_cast<int>(text.size()))));
  }

  std::string DeepNesting(const json& doc) {
    const int depth = 60 + Pick(100000);
    std::string text = doc.dump();
    const size_t at = text.rfind('}');
    return text.substr(0, at) + ",\"deep\":" + std::string(static_cast<size_t>(depth), '[') +
           std::string(static_cast<size_t>(depth), ']') + "}";
  }

  std::string InvalidUtf8(std::string text) {
    const size_t quote = text.find('"', static_cast<size_t>(Pick(static_cast<int>(text.size()))));
    if (quote != std::string::npos) text.insert(quote + 1, "\xff\xfe\xc3");
    return text;
  }

  std::mt19937_64 rng_;
};

TEST(Fuzz, EveryInputEndsWithExitCode0To2AndNothingWrittenOnBadInput) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  ASSERT_NE(root, nullptr);
  const fs::path source = root;
  const int runs =
      std::getenv("FOTUNE_FUZZ_RUNS") ? std::atoi(std::getenv("FOTUNE_FUZZ_RUNS")) : 1000;
  const uint64_t seed = std::getenv("FOTUNE_FUZZ_SEED")
                            ? std::strtoull(std::getenv("FOTUNE_FUZZ_SEED"), nullptr, 10)
                            : 20261216u;
  const fs::path dir = fs::temp_directory_path() / ("fotune_fuzz_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const char* folder : {"cases", "gains", "spaces", "objectives"}) {
    fs::create_directory_symlink(fs::absolute(source / "studies" / folder), dir / folder);
  }
  const std::string paper_case = (source / "studies/cases/paper_chua.json").string();
  const std::string paper_gains = (source / "studies/gains/paper.json").string();
  const std::string core = (source / "studies/spaces/paper_core.json").string();
  const std::string ise = (source / "studies/objectives/ise.json").string();
  // A small study of each kind (short horizon, few trials), the templates of the study kind.
  json mc = json::parse(ReadText(source / "studies/robustness_mc.json"));
  mc["horizon_s"] = 0.05;
  mc["montecarlo"]["samples"] = 3;
  json ms = json::parse(ReadText(source / "studies/paper_multistart.json"));
  ms["horizon_s"] = 0.05;
  ms["multistart"]["starts"] = 2;
  ms["multistart"]["max_evals"] = 40;
  json cmp = json::parse(ReadText(source / "studies/filter_comparison.json"));
  cmp["horizon_s"] = 0.05;
  cmp["compare"]["samples"] = 2;
  json sweep = json::parse(ReadText(source / "studies/sweep_observer.json"));
  sweep["horizon_s"] = 0.05;
  sweep["sweep"]["axes"][0]["points"] = 2;
  sweep["sweep"]["axes"][1]["points"] = 2;
  const std::vector<std::pair<std::string, json>> templates = {
      {"case", json::parse(ReadText(paper_case))},
      {"case", json::parse(ReadText(source / "studies/cases/chua_expression.json"))},
      {"gains", json::parse(ReadText(paper_gains))},
      {"space", json::parse(ReadText(core))},
      {"objective", json::parse(ReadText(ise))},
      {"study", mc},
      {"study", ms},
      {"study", cmp},
      {"study", sweep}};

  Mutator mutate(seed);
  std::mt19937_64 pick(seed + 1);
  std::map<int, int> codes;
  int failures = 0;
  for (int k = 0; k < runs; ++k) {
    const auto& [kind, doc] = templates[pick() % templates.size()];
    const fs::path file = dir / ("input_" + std::to_string(k) + ".json");
    const std::string text = mutate.Mutate(doc);
    {
      std::ofstream out(file, std::ios::binary);
      out << text;
    }
    const fs::path out = dir / ("out_" + std::to_string(k));
    const std::string f = file.string(), o = out.string();
    std::vector<std::string> args;
    if (kind == "case") {
      args = {"simulate", "--case", f, "--gains", paper_gains, "--T", "0.05", "--out", o};
    } else if (kind == "gains") {
      args = pick() % 2 ? std::vector<std::string>{"check", "--gains", f}
                        : std::vector<std::string>{"simulate", "--case", paper_case, "--gains", f,
                                                   "--T",      "0.05",   "--out",    o};
    } else if (kind == "space" || kind == "objective") {
      args = {"tune",
              "--case",
              paper_case,
              "--gains",
              paper_gains,
              "--space",
              kind == "space" ? f : core,
              "--objective",
              kind == "objective" ? f : ise,
              "--T",
              "0.05",
              "--max-evals",
              "3",
              "--out",
              o};
    } else {
      args = {"study", f, "--out", o, "--quiet", "--no-plot", "--threads", "1"};
    }
    const RunResult r = RunFotune(args, dir, 60.0);
    codes[r.code]++;
    const bool code_ok = r.code == 0 || r.code == 1 || r.code == 2;
    const bool wrote = r.code == 2 && fs::exists(out);
    if (!code_ok || r.signal != 0 || r.timed_out || wrote) {
      ++failures;
      ADD_FAILURE() << "input " << k << " (" << kind << ", kept at " << file << "): exit " << r.code
                    << ", signal " << r.signal << (r.timed_out ? ", timed out" : "")
                    << (wrote ? ", wrote under --out on exit 2" : "") << "\n  fotune " << [&] {
                         std::string s;
                         for (const auto& a : args) s += a + " ";
                         return s;
                       }();
    } else {
      fs::remove(file);
    }
    fs::remove_all(out);
  }
  if (failures == 0) fs::remove_all(dir);
  // The mix must exercise both sides: inputs accepted and inputs refused.
  EXPECT_GT(codes[2], runs / 10);
  EXPECT_GT(codes[0] + codes[1], runs / 20);
  RecordProperty("inputs", runs);
  RecordProperty("exit0", codes[0]);
  RecordProperty("exit1", codes[1]);
  RecordProperty("exit2", codes[2]);
}

}  // namespace
}  // namespace fotune
