#include "cli/plots.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iostream>
#include <stdexcept>

#include "cli/output.h"
#include "util/atomic_file.h"

extern char** environ;

namespace fotune::cli {

namespace {

constexpr const char* kPreamble =
    "set encoding utf8\n"
    "set datafile separator ','\n"
    "set terminal pngcairo size 900,600 enhanced font 'Sans,11'\n"
    "set grid\n"
    "set key top right\n"
    "set xlabel 't [s]'\n";

std::string Col(int index) { return std::to_string(index); }

}  // namespace

void RunGnuplot(const std::filesystem::path& dir, const std::string& script_name,
                const std::filesystem::path& log_file) {
  // No shell: gnuplot is spawned with an argument vector, its working directory set to `dir` and
  // its stderr sent to `log_file`, a new file (O_EXCL | O_NOFOLLOW: never an existing file or a
  // link), so no character of a path can become a command and nothing is written through a link.
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addchdir_np(&actions, dir.c_str());
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, log_file.c_str(),
                                   O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW, 0644);
  std::string program = "gnuplot", script = script_name;
  char* argv[] = {program.data(), script.data(), nullptr};
  pid_t pid = 0;
  const int spawn_error = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  int status = 0;
  if (spawn_error == 0) {
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
  }
  if (spawn_error != 0) {
    throw std::runtime_error(
        fmt::format("cannot start gnuplot in {}: {}", dir.string(), std::strerror(spawn_error)));
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error(fmt::format("gnuplot failed on {}/{} (see {})", dir.string(),
                                         script_name, log_file.string()));
  }
}

namespace {

// Removes a private directory of RenderFigures (its own files only: it is ours, made by mkdtemp).
struct PrivateDir {
  std::filesystem::path path;
  ~PrivateDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

}  // namespace

std::vector<std::string> RenderFigures(const std::filesystem::path& dir,
                                       const studies::GnuplotFigures& figures,
                                       const std::string& script_name) {
  if (figures.files.empty()) return {};
  WriteFileAtomically(dir / script_name, figures.script);
  const PrivateDir work{
      std::filesystem::absolute(util::MakeUniqueDirectory(dir, ".fotune-figures-"))};
  const studies::GnuplotFigures moved = studies::PngFiguresIn(figures, work.path);
  WriteFileAtomically(work.path / script_name, moved.script);
  try {
    RunGnuplot(dir, (work.path / script_name).string(), work.path / "gnuplot.log");
  } catch (const std::runtime_error& e) {
    // gnuplot ran and failed: its stderr is worth keeping beside the script.
    if (!std::string(e.what()).starts_with("gnuplot failed")) throw;
    std::error_code ec;
    std::filesystem::rename(work.path / "gnuplot.log", dir / "gnuplot.log", ec);
    throw std::runtime_error(fmt::format("gnuplot failed on {} (see {})",
                                         (dir / script_name).string(),
                                         (dir / "gnuplot.log").string()));
  }
  std::vector<std::string> files;
  for (const auto& f : figures.files) {
    std::error_code ec;
    std::filesystem::rename(work.path / f, dir / f, ec);  // replaces a link, never follows it
    if (ec) {
      throw std::runtime_error(
          fmt::format("cannot write '{}': {}", (dir / f).string(), ec.message()));
    }
    files.push_back((dir / f).string());
  }
  return files;
}

studies::GnuplotFigures ClosedLoopFigures(int n) {
  // Column numbers of trace.csv (1-based for gnuplot).
  const int x = 2, xh = 2 + n, y_d = 2 + 2 * n, u = y_d + 1, theta = u + 1 + n;
  const int Mh = theta + (n - 1), xi_norm = Mh + (n - 1) + n;
  std::string s = kPreamble;
  s += "file = 'trace.csv'\n";
  s += fmt::format(
      "set output 'fig2_states.png'\nset multiplot layout {},1 title 'States and "
      "observer estimates'\n",
      n);
  for (int i = 0; i < n; ++i) {
    s += fmt::format(
        "set ylabel 'x_{0}'\nplot file every ::1 using 1:{1} with lines lw 2 title 'x_{0}', "
        "'' every ::1 using 1:{2} with lines dt 2 lw 2 title 'x̂_{0}'\n",
        i + 1, Col(x + i), Col(xh + i));
  }
  s += "unset multiplot\n";
  s += "set output 'fig3_xi_norms.png'\nset title 'Norms of the fuzzy weights'\nset ylabel "
       "'||{/Symbol x}_i||'\nplot ";
  for (int i = 0; i < n; ++i) {
    s += fmt::format("{}file every ::1 using 1:{} with lines lw 2 title '||{{/Symbol x}}_{}||'",
                     i ? ", " : "", Col(xi_norm + i), i + 1);
  }
  s += "\nset output 'fig4_bound_estimates.png'\nset title 'Bound estimates'\nset ylabel "
       "'M̂'\nplot ";
  for (int i = 0; i < n - 1; ++i) {
    s += fmt::format("{}file every ::1 using 1:{} with lines lw 2 title 'M̂_{}'", i ? ", " : "",
                     Col(Mh + i), i + 1);
  }
  s += fmt::format(
      "\nset output 'fig5_tracking.png'\nset title 'Tracking'\nset ylabel 'y'\nplot file every "
      "::1 using 1:{} with lines lw 2 title 'y', '' every ::1 using 1:{} with lines dt 2 lw 2 "
      "title 'y_d'\n",
      Col(x), Col(y_d));
  s += fmt::format(
      "set output 'fig6_control.png'\nset title 'Control input'\nset ylabel 'u'\nplot file every "
      "::1 using 1:{} with lines lw 2 title 'u'\n",
      Col(u));
  return {s,
          {"fig2_states.png", "fig3_xi_norms.png", "fig4_bound_estimates.png", "fig5_tracking.png",
           "fig6_control.png"}};
}

std::vector<std::string> PlotClosedLoop(const std::filesystem::path& dir, int n) {
  return RenderFigures(dir, ClosedLoopFigures(n), "plots.gp");
}

std::vector<std::string> DrawFiguresOrWarn(const std::string& command,
                                           const std::function<std::vector<std::string>()>& draw) {
  try {
    return draw();
  } catch (const std::exception& e) {
    std::cerr << fmt::format("fotune {}: warning: figures skipped: {}\n", command, e.what());
    return {};
  }
}

studies::GnuplotFigures FreeAttractorFigures(const std::string& case_name, int n) {
  // x_1 against each of x_2 .. x_min(n, 3): the phase portraits of the free plant.
  const int panels = std::max(1, std::min(n, 3) - 1);
  std::string s = kPreamble;
  s += fmt::format(
      "set output 'fig1_free_attractor.png'\nset terminal pngcairo size {},550\n"
      "set multiplot layout 1,{} title {} noenhanced\nunset key\nset xlabel 'x_1'\n",
      panels == 1 ? 650 : 1200, panels,
      studies::GnuplotQuoted("Free motion of " + case_name + " (u = d = 0)"));
  for (int k = 2; k <= panels + 1; ++k) {
    s += fmt::format("set ylabel 'x_{0}'\nplot 'trace.csv' every ::1 using 2:{1} with lines\n", k,
                     k + 1);
  }
  s += "unset multiplot\n";
  return {s, {"fig1_free_attractor.png"}};
}

std::vector<std::string> PlotFreeAttractor(const std::filesystem::path& dir,
                                           const std::string& case_name, int n) {
  return RenderFigures(dir, FreeAttractorFigures(case_name, n), "plots.gp");
}

}  // namespace fotune::cli
