// Uses the installed libraries: solves D^a y = -y, y(0) = 1 (a = 0.5) with the pece solver and
// compares y(1) with the exact E_a(-1); checks the observer condition of a Hurwitz r (tuning);
// lists the study kinds (study_kinds). Exit 0 only when all three give the expected answers.
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <string>

#include "sim/fde/mittag_leffler.h"
#include "sim/fde/solver.h"
#include "studies/kinds/study_file.h"
#include "tuning/conditions.h"

int main() {
  using namespace fotune;
  fde::FdeOptions options;
  options.alpha = 0.5;
  options.final_time_s = 1.0;
  options.step_s = 1.0 / 1024;
  options.method = fde::MethodFromName("pece");
  fde::FdeSolver solver(options, 1);
  fde::FdeSystem system{1, [](double, const Eigen::VectorXd& x, Eigen::VectorXd& dx) {
                          dx = -x;
                        }, {}};
  double y_final = 0.0;
  const fde::SolveSummary summary =
      solver.Solve(system, Eigen::VectorXd::Ones(1),
                   [&](int, double, const Eigen::VectorXd& x) { y_final = x[0]; });
  const double exact = fde::MittagLeffler(0.5, 1.0, -1.0);
  const double error = std::abs(y_final - exact);
  const bool hurwitz = tuning::IsHurwitzPolynomial({6, 11, 6});  // (s+1)(s+2)(s+3)
  const bool kinds = !studies::StudyKindNames().empty();
  std::printf("y(1) = %.12f, E_0.5(-1) = %.12f, error %.2e; r Hurwitz %d; %zu study kinds\n",
              y_final, exact, error, hurwitz, studies::StudyKindNames().size());
  return summary.ok() && error < 1e-4 && hurwitz && kinds ? 0 : 1;
}
