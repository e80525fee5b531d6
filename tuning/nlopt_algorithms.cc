#include "tuning/nlopt_algorithms.h"

#include <array>

namespace fotune::tuning {

namespace {

// GN_MLSL is NLopt's multi-level single linkage with low-discrepancy starts (G_MLSL_LDS): its
// starts are a Sobol sequence, so the seed changes nothing (measured: the same history at seeds
// 1 and 7), unlike ISRES, CRS2, ESCH and DIRECT_L_RAND.
constexpr std::array<NloptAlgorithmInfo, 12> kTable = {{
    // name, nlopt_name, global, constraints, needs_local, random, tune, feasibility
    {"GN_ISRES", "GN_ISRES", true, true, false, true, true, true},
    {"GN_DIRECT_L", "GN_DIRECT_L", true, false, false, false, true, true},
    {"GN_DIRECT_L_RAND", "GN_DIRECT_L_RAND", true, false, false, true, false, true},
    {"GN_CRS2_LM", "GN_CRS2_LM", true, false, false, true, true, true},
    {"GN_ESCH", "GN_ESCH", true, false, false, true, false, true},
    {"GN_MLSL", "G_MLSL_LDS", true, false, true, false, true, false},
    {"LN_COBYLA", "LN_COBYLA", false, true, false, false, true, true},
    {"LN_BOBYQA", "LN_BOBYQA", false, false, false, false, true, true},
    {"LN_SBPLX", "LN_SBPLX", false, false, false, false, true, true},
    {"LN_NELDERMEAD", "LN_NELDERMEAD", false, false, false, false, true, true},
    {"LN_NEWUOA_BOUND", "LN_NEWUOA_BOUND", false, false, false, false, false, true},
    {"AUGLAG", "AUGLAG", false, true, true, false, true, false},
}};

template <class Keep>
std::vector<std::string> Names(Keep keep) {
  std::vector<std::string> out;
  for (const NloptAlgorithmInfo& a : kTable) {
    if (keep(a)) out.emplace_back(a.name);
  }
  return out;
}

}  // namespace

std::span<const NloptAlgorithmInfo> NloptAlgorithms() { return kTable; }

const NloptAlgorithmInfo* FindNloptAlgorithm(const std::string& name) {
  for (const NloptAlgorithmInfo& a : kTable) {
    if (name == a.name) return &a;
  }
  return nullptr;
}

std::vector<std::string> NloptTuneAlgorithms() {
  return Names([](const NloptAlgorithmInfo& a) { return a.tune; });
}

std::vector<std::string> NloptFeasibilityAlgorithms(bool global) {
  return Names([global](const NloptAlgorithmInfo& a) {
    return a.feasibility && a.global == global && !a.needs_local;
  });
}

std::vector<std::string> NloptLocalAlgorithms() {
  return Names([](const NloptAlgorithmInfo& a) { return a.tune && !a.global && !a.needs_local; });
}

}  // namespace fotune::tuning
