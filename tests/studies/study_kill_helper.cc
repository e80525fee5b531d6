// Helper of the kill -9 test (engine_test.cc): runs the toy study into DIR, slowly enough that
// the test can kill it mid-run.
//   study_kill_helper DIR TRIALS WORK SEED DELAY_MS [--resume]
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>

#include "tests/studies/toy_study.h"

int main(int argc, char** argv) {
  if (argc < 6) {
    std::cerr << "usage: study_kill_helper DIR TRIALS WORK SEED DELAY_MS [--resume]\n";
    return 2;
  }
  try {
    using namespace fotune::studies;
    const Study study =
        testing::MakeToyStudy(std::atoi(argv[2]), std::atoi(argv[3]),
                              std::strtoull(argv[4], nullptr, 10), std::atoi(argv[5]));
    EngineOptions options;
    options.out_dir = argv[1];
    options.threads = 2;
    options.quiet = true;
    options.resume = argc > 6 && std::string(argv[6]) == "--resume";
    RunStudy(study, options);
  } catch (const std::exception& e) {
    std::cerr << "study_kill_helper: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
