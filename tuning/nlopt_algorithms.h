// The NLopt algorithms fotune offers, in one table: what `tune --optimizer nlopt:NAME`, the
// multistart's optimizers and the feasibility search (check --search) accept, and what each
// one does with constraints, a local optimiser and the seed. Adding an algorithm is one row.
#pragma once

#include <span>
#include <string>
#include <vector>

namespace fotune::tuning {

struct NloptAlgorithmInfo {
  const char* name;        // fotune's name (nlopt:NAME)
  const char* nlopt_name;  // NLopt's own (nlopt_algorithm_from_string)
  bool global;             // searches the whole box (needs finite bounds)
  bool takes_constraints;  // takes inequality constraints natively
  bool needs_local;        // runs a local optimiser (local_algorithm)
  bool random;             // draws random numbers: the seed changes its path
  bool tune;               // offered by tune and the multistart
  bool feasibility;        // offered by the feasibility search (global or local stage)
};

// The table, in the order names are listed in messages.
std::span<const NloptAlgorithmInfo> NloptAlgorithms();
// The row of `name`, or null.
const NloptAlgorithmInfo* FindNloptAlgorithm(const std::string& name);
// The names of the rows with `tune` (NloptAlgorithmNames) / with `feasibility` and `global`
// (global == true) or local (false).
std::vector<std::string> NloptTuneAlgorithms();
std::vector<std::string> NloptFeasibilityAlgorithms(bool global);
// The local algorithms a GN_MLSL or AUGLAG run may use: tune rows, local, no local of their own.
std::vector<std::string> NloptLocalAlgorithms();

}  // namespace fotune::tuning
