// The pagmo2 algorithms fotune uses (NSGA-II's generation, the exact hypervolume and the
// single-objective evolutions of tuning/pagmo_algorithms.h), behind a table of functions loaded at
// run time from the module libfotune_pagmo.so (tuning/pagmo/).
//
// Why a module: libpagmo's static initialisers (the data tables of its CEC benchmark problems)
// cost about 50 ms and 4,000 page faults at every process start, more than a whole paper-case
// simulation, so a process that links it pays that even for `fotune --version`. Loaded with
// dlopen on first use, only Pareto studies and hypervolumes pay it.
//
// The table holds plain C++ types only (std::vector, std::function): the module calls nothing of
// fotune's and fotune nothing of pagmo's. Thread safety: Pagmo() may be called from any thread
// (the load happens once); the functions are as thread-safe as pagmo's (the batch fitness is
// called on the calling thread).
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace fotune::tuning::internal {

// One NSGA-II generation (pagmo::nsga2 with one generation) from a full parent population.
struct PagmoNsga2Request {
  std::vector<double> lower, upper;          // box of the decision vector
  size_t objectives = 2;                     // fitness vectors hold this many values
  std::vector<std::vector<double>> parents;  // population members
  std::vector<std::vector<double>> parent_fitness;
  double crossover_probability = 0.95, crossover_eta = 10.0;
  double mutation_probability = 0.1, mutation_eta = 50.0;
  unsigned seed = 0;
  // Fitness of the points in `flat` (concatenated decision vectors), concatenated the same way.
  std::function<std::vector<double>(const std::vector<double>& flat)> batch_fitness;
};

// A single-objective evolution (pagmo::cmaes, xnes, sade, pso_gen or gaco) from an evaluated
// population. Every fitness goes through batch_fitness: pso_gen and gaco hand it each generation
// as their batch evaluator (bfe); cmaes, xnes and sade, which pagmo evaluates one point at a time,
// run one generation per evolve with memory, first on a copy whose fitness only records the points
// asked (their sampling does not depend on this generation's values), then for real with those
// points evaluated as one batch and served in order (a point not served so is evaluated alone).
struct PagmoSingleRequest {
  std::string algorithm;              // "cmaes", "xnes", "sade", "pso_gen", "gaco"
  std::vector<double> lower, upper;   // box of the decision vector
  size_t inequality_constraints = 0;  // gaco only: fitness = objective, then c_k <= 0
  std::vector<std::vector<double>> population, fitness;  // the evaluated first population
  std::vector<std::pair<std::string, double>> knobs;     // every knob of the algorithm, resolved
  unsigned generations = 1;
  unsigned seed = 0;
  // Fitness of the points in `flat` (concatenated decision vectors), concatenated the same way.
  std::function<std::vector<double>(const std::vector<double>& flat)> batch_fitness;
};

struct PagmoApi {
  int version = 2;
  // Runs one generation; writes the next population and its fitness. Throws what pagmo throws.
  void (*nsga2_generation)(const PagmoNsga2Request& request, std::vector<std::vector<double>>* next,
                           std::vector<std::vector<double>>* next_fitness) = nullptr;
  // The hypervolume of `points` (all strictly below `reference`, minimisation) by pagmo.
  double (*hypervolume)(const std::vector<std::vector<double>>& points,
                        const std::vector<double>& reference) = nullptr;
  // Evolves request.population for request.generations; returns the generations run (an
  // algorithm may stop early: gaco's improvement stop). Throws what pagmo throws.
  unsigned (*evolve_single)(const PagmoSingleRequest& request) = nullptr;
};

// The module's entry point, `extern "C"` so that dlsym finds it by this name.
inline constexpr const char* kPagmoApiSymbol = "fotune_pagmo_api_v2";

// Loads the module on first call and returns its table. Looks for libfotune_pagmo.so at, in
// order: $FOTUNE_PAGMO_MODULE; beside the executable or library holding this code, its
// ../lib/fotune/ and ../../fotune/ (the install layout of bin/ and of the Python module); the
// build tree's path. Throws std::runtime_error naming every path tried when none loads.
const PagmoApi& Pagmo();

}  // namespace fotune::tuning::internal
