// Running the built `fotune` (FOTUNE_BINARY) from a test, in a temporary directory per test.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#ifndef FOTUNE_BINARY
#error "FOTUNE_BINARY must name the fotune executable"
#endif

namespace fotune::testing_cli {

inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A path quoted for the shell, any character allowed (a ' becomes '\'').
inline std::string Quote(const std::filesystem::path& path) {
  std::string s(1, '\'');
  for (const char c : path.string()) {
    if (c == '\'') {
      s.append("'\\''");
    } else {
      s.push_back(c);
    }
  }
  s.push_back('\'');
  return s;
}

struct Outcome {
  int code = -1;
  std::string out, err;
};

// source_: the project (FOTUNE_SOURCE_DIR); tmp_: a fresh directory removed after the test.
class FotuneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* dir = std::getenv("FOTUNE_SOURCE_DIR");
    ASSERT_NE(dir, nullptr) << "FOTUNE_SOURCE_DIR is not set";
    source_ = dir;
    tmp_ = std::filesystem::temp_directory_path() /
           ("fotune_cli_test_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(tmp_);
    std::filesystem::create_directories(tmp_);
  }
  void TearDown() override { std::filesystem::remove_all(tmp_); }

  // Runs `fotune <args>` with tmp_ as the working directory; stdout and stderr captured through
  // files in tmp_.
  // `env`: "NAME=value ..." set for the command only.
  Outcome Fotune(const std::string& args, const std::string& env = "") const {
    return Run((env.empty() ? "" : env + " ") + Quote(FOTUNE_BINARY), args);
  }

  // Runs `<launcher> <args>` (shell words: an environment, mpirun, ... then the program) the
  // same way.
  Outcome Run(const std::string& launcher, const std::string& args) const {
    const std::filesystem::path out = tmp_ / "stdout.txt", err = tmp_ / "stderr.txt";
    const std::string command = "cd " + Quote(tmp_) + " && " + launcher + " " + args + " >" +
                                Quote(out) + " 2>" + Quote(err);
    const int status = std::system(command.c_str());
    Outcome r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = ReadFile(out);
    r.err = ReadFile(err);
    return r;
  }

  std::filesystem::path source_, tmp_;
};

}  // namespace fotune::testing_cli
