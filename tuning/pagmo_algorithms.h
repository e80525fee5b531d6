// The single-objective pagmo2 algorithms fotune offers (`pagmo:NAME`), in one table: what each
// needs of the population, whether it takes hard constraints natively, and its knobs (the
// "algorithm_options" of a study, `--algorithm-option` of tune) with pagmo's defaults and ranges.
// Adding an algorithm is one row here and one branch in tuning/pagmo/pagmo_single.cc.
//
//   PagmoOptions o;  o.algorithm = "cmaes";  o.population = 16;  o.max_evaluations = 200;
//   util::Problems p = o.Validate();   // "population: 4 must be >= 5 (pagmo:cmaes' minimum)"
//   o.Generations();                   // (200 - 16) / 16 = 11
#pragma once

#include <map>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "util/validation.h"

namespace fotune::tuning {

struct PagmoKnob {
  const char* name;
  double fallback;  // the value when not given (pagmo's default, or fotune's `automatic` rule)
  double lo, hi;    // the allowed range: [lo, hi], or (lo, hi] with lo_open
  bool lo_open;
  bool integer;    // must be a whole number
  bool automatic;  // -1 is allowed too: pagmo (or fotune, for gaco's ker) picks the value
  const char* what;
};

struct PagmoAlgorithmInfo {
  const char* name;                  // fotune's name (pagmo:NAME), pagmo's class
  int min_population;                // pagmo's minimum (gaco: ker, checked apart)
  bool takes_constraints;            // gaco: hard constraints go to pagmo as inequalities
  std::span<const PagmoKnob> knobs;  // in the order they are listed
};

// The table, in the order names are listed in messages.
std::span<const PagmoAlgorithmInfo> PagmoAlgorithms();
// The row of `name`, or null.
const PagmoAlgorithmInfo* FindPagmoAlgorithm(const std::string& name);
std::vector<std::string> PagmoAlgorithmNames();

// The settings of one pagmo run. Each generation evaluates `population` points (all five
// algorithms), after a first population of `population` points.
struct PagmoOptions {
  std::string algorithm = "cmaes";
  int population = 16;        // >= the algorithm's minimum, <= 100000
  int generations = 0;        // >= 1; 0: as many as max_evaluations allows
  int max_evaluations = 200;  // >= 1; the run never exceeds it
  unsigned seed = 1;
  std::map<std::string, double> knobs;  // the knobs given; the others take their fallback

  // Every problem ({"population", ...}, {"algorithm_options.sigma0", ...}), empty when valid.
  util::Problems Validate() const;
  // The generations the run evolves: `generations`, or (max_evaluations - population) /
  // population.
  int Generations() const;
  // Every knob of the algorithm in table order, given or not (gaco's automatic ker resolved).
  std::vector<std::pair<std::string, double>> ResolvedKnobs() const;
};

}  // namespace fotune::tuning
