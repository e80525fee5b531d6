// fotune: tuning the gains of fractional-order adaptive controllers. The command-line front end:
// it parses, loads and validates files, calls the libraries and writes outputs; no numerics.
#include <CLI/CLI.hpp>
#include <exception>
#include <functional>
#include <iostream>
#include <vector>

#include "cli/check_command.h"
#include "cli/merge_command.h"
#include "cli/output.h"
#include "cli/report_command.h"
#include "cli/simulate_command.h"
#include "cli/study_command.h"
#include "cli/tune_command.h"
#include "cli/verify_command.h"
#include "tuning/export.h"
#include "util/atomic_file.h"
#include "util/heap.h"

int main(int argc, char** argv) {
  using namespace fotune::cli;
  fotune::util::KeepLargeFreedBlocksInHeap();
  CLI::App app{"fotune: simulate, check and tune fractional-order adaptive fuzzy controllers.\n" +
               ExitCodesHelp()};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("fotune ") + fotune::tuning::FotuneVersion());
  std::vector<std::function<int()>> commands;
  commands.push_back(AddVerifyCommand(app));
  commands.push_back(AddSimulateCommand(app));
  commands.push_back(AddCheckCommand(app));
  commands.push_back(AddTuneCommand(app));
  commands.push_back(AddStudyCommand(app));
  commands.push_back(AddMergeCommand(app));
  commands.push_back(AddReportCommand(app));
  SetCommandLine(argc, argv);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitBadInput;
  }
  try {
    for (const auto& run : commands) {
      if (const int code = run(); code >= 0) return code;
    }
  } catch (const QuietExit& e) {
    return e.code();
  } catch (const UsageError& e) {
    std::cerr << "fotune: error: " << e.what()
              << (std::string(e.what()).ends_with("\n") ? "" : "\n");
    return kExitBadInput;
  } catch (const fotune::util::FileError& e) {
    std::cerr << "fotune: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "fotune: error: " << e.what()
              << (std::string(e.what()).ends_with("\n") ? "" : "\n");
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "fotune: internal error: " << e.what() << "\n";
    return kExitInternal;
  }
  return kExitBadInput;
}
