// The registry of study kinds: adding a kind is one entry here (see kind.h).
#include "studies/kinds/kind.h"

namespace fotune::studies {

const std::vector<StudyKind>& StudyKinds() {
  static const std::vector<StudyKind> kinds = {
      {"multistart", LoadMultistart}, {"sweep", LoadSweep},   {"montecarlo", LoadMonteCarlo},
      {"compare", LoadCompare},       {"pareto", LoadPareto},
  };
  return kinds;
}

std::vector<std::string> StudyKindNames() {
  std::vector<std::string> names;
  for (const StudyKind& kind : StudyKinds()) names.emplace_back(kind.name);
  return names;
}

}  // namespace fotune::studies
