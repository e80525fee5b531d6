#include "cli/verify_command.h"

#include <fmt/format.h>

#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <vector>

#include "cli/output.h"
#include "sim/fde/test_problems.h"

namespace fotune::cli {

namespace {

struct VerifyArgs {
  std::string problem = "relaxation";
  double alpha = 0.5;
  double lambda = 1.0;
  double final_time_s = 1.0;
  double step_s = 1.0 / 256;
  std::string method = "pece";
  // Exact histories by default: refinement tables reach errors of 1e-10 and below, where the
  // 3e-12 weight error of "soe" starts to show in the last digits of the orders.
  std::string history = "fast";
  int corrector_passes = 1;
  int refine = 0;
  std::string csv;
  std::vector<double> alphas;  // --alphas: the multi-order relaxation, one order per component
  bool alpha_given = false;
};

// --alphas: the decoupled multi-order relaxation, the error at T and its order per component.
int RunVerifyMultiOrder(const VerifyArgs& args, fde::FdeOptions options) {
  if (args.problem != "relaxation") {
    throw UsageError("--alphas: only with --problem relaxation (the multi-order relaxation)");
  }
  if (args.alpha_given) throw UsageError("--alphas: give either --alpha or --alphas");
  if (!args.csv.empty()) throw UsageError("--csv: not with --alphas");
  for (size_t i = 0; i < args.alphas.size(); ++i) {
    if (!(args.alphas[i] > 0.0 && args.alphas[i] <= 1.0)) {
      throw UsageError(
          fmt::format("--alphas[{}]: {} is outside the allowed range (0, 1]", i, args.alphas[i]));
    }
  }
  fmt::print(
      "problem multi-order relaxation: alpha = [{}], lambda = {}, T = {}, method {} "
      "(history {})\n",
      fmt::join(args.alphas, ", "), args.lambda, args.final_time_s, args.method, args.history);
  std::string header = fmt::format("{:>12}", "h");
  for (double a : args.alphas) {
    header += fmt::format(" {:>12} {:>6}", fmt::format("err a={}", a), "order");
  }
  fmt::print("{}\n", header);
  int code = kExitOk;
  std::optional<fde::MultiOrderRun> previous;
  for (int k = 0; k <= args.refine; ++k) {
    options.step_s = args.step_s / std::ldexp(1.0, k);
    fde::MultiOrderRun run = fde::RunMultiOrderRelaxation(args.alphas, args.lambda, options);
    if (!run.summary.ok()) code = kExitResultFail;
    std::string row = fmt::format("{:12.6g}", run.step_s);
    for (size_t i = 0; i < args.alphas.size(); ++i) {
      row += fmt::format(
          " {:12.3e} {:>6}", run.final_error[i],
          previous ? fmt::format("{:.3f}",
                                 fde::EstimatedOrder(previous->final_error[i], run.final_error[i]))
                   : "-");
    }
    fmt::print("{}\n", row);
    previous = std::move(run);
  }
  std::string expected;
  for (double a : args.alphas) {
    expected +=
        fmt::format(" {:.3g}", fde::TheoreticalOrder(options.method, a, options.corrector_passes));
  }
  fmt::print("theoretical orders for smooth solutions:{}\n", expected);
  return code;
}

int RunVerify(const VerifyArgs& args) {
  fde::FdeOptions options;
  options.alpha = args.alpha;
  options.final_time_s = args.final_time_s;
  options.step_s = args.step_s;
  options.method = fde::MethodFromName(args.method);
  options.history = fde::HistoryAlgorithmFromName(args.history);
  options.corrector_passes = args.corrector_passes;
  if (const util::Problems problems = options.Validate(); !problems.empty()) {
    throw UsageError(problems.Lines());
  }
  if (args.refine < 0 || args.refine > 12) {
    throw UsageError(fmt::format("--refine: {} is outside the allowed range [0, 12]", args.refine));
  }
  if (!args.alphas.empty()) return RunVerifyMultiOrder(args, options);
  const fde::VerificationProblem problem =
      fde::MakeVerificationProblem(args.problem, args.alpha, args.lambda);
  const fde::Method method = options.method;

  fmt::print(
      "problem {}: alpha = {}{}, T = {}, method {} (history {}{})\n", problem.name, args.alpha,
      problem.name == "relaxation" ? fmt::format(", lambda = {}", args.lambda) : "",
      args.final_time_s, args.method, args.history,
      method == fde::Method::kPece ? fmt::format(", {} corrector pass(es)", args.corrector_passes)
                                   : "");
  fmt::print("theoretical order for smooth solutions: {:.3g}\n",
             fde::TheoreticalOrder(method, args.alpha, args.corrector_passes));

  std::vector<std::array<double, 3>> rows;
  const bool want_csv = !args.csv.empty();
  const fde::VerificationRun base = fde::RunVerification(
      problem, options,
      want_csv ? std::function<void(double, double, double)>([&](double t, double y, double exact) {
        rows.push_back({t, y, exact});
      })
               : nullptr);
  int code = base.summary.ok() ? kExitOk : kExitResultFail;

  if (args.refine == 0) {
    fmt::print("h = {:.6g}: max-norm error {:.3e}, error at T {:.3e} ({})\n", args.step_s,
               base.max_error, base.final_error, base.summary.BriefReport());
  } else {
    fmt::print("{:>12} {:>12} {:>8} {:>12} {:>8} {:>10}\n", "h", "max error", "order", "error at T",
               "order", "time [s]");
    fde::VerificationRun previous = base;
    auto print_row = [](const fde::VerificationRun& run, const fde::VerificationRun* coarse) {
      const std::string om =
          coarse ? fmt::format("{:8.3f}", fde::EstimatedOrder(coarse->max_error, run.max_error))
                 : fmt::format("{:>8}", "-");
      const std::string of =
          coarse ? fmt::format("{:8.3f}", fde::EstimatedOrder(coarse->final_error, run.final_error))
                 : fmt::format("{:>8}", "-");
      fmt::print("{:12.6g} {:12.3e} {} {:12.3e} {} {:10.4f}\n", run.step_s, run.max_error, om,
                 run.final_error, of, run.summary.wall_time_s);
    };
    print_row(base, nullptr);
    for (int k = 1; k <= args.refine; ++k) {
      options.step_s = args.step_s / std::ldexp(1.0, k);
      const fde::VerificationRun run = fde::RunVerification(problem, options);
      if (!run.summary.ok()) code = kExitResultFail;
      print_row(run, &previous);
      previous = run;
    }
  }
  if (!base.summary.ok()) std::cerr << "fotune verify: " << base.summary.BriefReport() << "\n";
  if (want_csv) {
    WriteFileAtomically(args.csv, [&](std::ostream& out) {
      out << "t,numeric,exact,error\n";
      for (const auto& r : rows) {
        out << fmt::format("{:.17g},{:.17g},{:.17g},{:.17g}\n", r[0], r[1], r[2], r[1] - r[2]);
      }
    });
    fmt::print("wrote {} ({} rows)\n", args.csv, rows.size());
  }
  return code;
}

}  // namespace

std::function<int()> AddVerifyCommand(CLI::App& app) {
  auto args = std::make_shared<VerifyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "verify", "Check an FDE solver against an exact solution, with a refinement table");
  cmd->add_option("--problem", args->problem, "relaxation | diethelm")
      ->check(CLI::IsMember({"relaxation", "diethelm"}))
      ->capture_default_str();
  cmd->add_option("--alpha", args->alpha, "fractional order, in (0, 1]")->capture_default_str();
  cmd->add_option("--lambda", args->lambda, "relaxation rate (relaxation only)")
      ->capture_default_str();
  cmd->add_option("--T", args->final_time_s, "final time [s], > 0")->capture_default_str();
  cmd->add_option("--h", args->step_s, "step [s], > 0")->capture_default_str();
  cmd->add_option("--method", args->method, fmt::format("{}", fmt::join(fde::MethodNames(), " | ")))
      ->check(CLI::IsMember(fde::MethodNames()))
      ->capture_default_str();
  cmd->add_option("--history", args->history,
                  fmt::format("{} (fast: exact up to FFT rounding)",
                              fmt::join(fde::HistoryAlgorithmNames(), " | ")))
      ->check(CLI::IsMember(fde::HistoryAlgorithmNames()))
      ->capture_default_str();
  cmd->add_option("--passes", args->corrector_passes, "pece corrector passes, >= 1")
      ->capture_default_str();
  cmd->add_option("--refine", args->refine, "number of halvings of h for the order table [0, 12]")
      ->capture_default_str();
  cmd->add_option("--csv", args->csv, "write t,numeric,exact,error at every step of the base h");
  cmd->add_option("--alphas", args->alphas,
                  "one order per component: the decoupled multi-order relaxation (with "
                  "--problem relaxation; the error at T per component)")
      ->delimiter(',');
  return [cmd, args]() {
    if (!cmd->parsed()) return -1;
    args->alpha_given = cmd->count("--alpha") > 0;
    return RunVerify(*args);
  };
}

}  // namespace fotune::cli
