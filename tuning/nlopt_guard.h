// NLopt under a guard: the one place where fotune calls nlopt::opt::optimize().
//
// NLopt's C callback must never see an exception: OptimizeGuarded catches anything the objective
// throws, stops NLopt and rethrows the original exception after optimize() returns. It also
// tracks the best point itself (COBYLA, for instance, returns its last point). Runs are
// deterministic: nlopt::srand(seed) is called before each optimize(), on the calling thread.
#pragma once

#include <functional>
#include <nlopt.hpp>
#include <string>
#include <vector>

namespace fotune::tuning {

using ScalarFunction = std::function<double(const std::vector<double>&)>;

// The outcome of OptimizeGuarded.
struct GuardedResult {
  std::vector<double> x;       // the best point evaluated (x0 if none was)
  double value = 0.0;          // the objective there (NaN if nothing was evaluated)
  bool feasible = false;       // every constraint <= its tolerance at x (true without constraints)
  double max_violation = 0.0;  // max over constraints of c_j(x) at x (0 without constraints)
  int evaluations = 0;         // objective evaluations
  nlopt::result result = nlopt::FAILURE;  // NLopt's code; ROUNDOFF_LIMITED is a normal end
};

// Runs opt.optimize() from x0 on `objective` (maximised if `maximize`, else minimised), with
// optional inequality constraints c_j(x) <= 0 (tolerance `constraint_tol` each). Only
// derivative-free algorithms (LN_*, GN_*): throws std::invalid_argument for gradient-based ones.
// The objective and all constraints are evaluated together at each new point (constraints are
// served from that cache when NLopt asks for them), and the best point is tracked here: the
// feasible point with the best objective, or, while none is feasible, the least violating one.
// A non-finite objective is passed to NLopt as the worst value +-1e30 (a non-finite constraint as
// +1e30, violated) and is never the best point unless nothing else was seen.
// Any exception thrown by the objective or a constraint is caught inside the callback; NLopt is
// stopped (force_stop) and the same exception (same type, same message) is rethrown after
// optimize() returns. nlopt::roundoff_limited and a forced stop without an exception end the run
// normally (see `result`); other NLopt errors propagate. Sets opt's objective and constraints
// (any earlier ones are removed); bounds, stopping criteria and the seed are the caller's.
// NLopt's algorithm for its name ("LN_COBYLA", "G_MLSL_LDS", ...); throws std::invalid_argument
// for an unknown name. And NLopt's name of a result code ("MAXEVAL_REACHED", ...).
nlopt::algorithm NloptAlgorithmFromName(const std::string& name);
std::string NloptResultName(nlopt::result r);

GuardedResult OptimizeGuarded(nlopt::opt& opt, const ScalarFunction& objective, bool maximize,
                              std::vector<double> x0,
                              const std::vector<ScalarFunction>& constraints = {},
                              double constraint_tol = 0.0);

}  // namespace fotune::tuning
