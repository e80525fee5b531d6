// libfotune_pagmo.so: pagmo2's NSGA-II generation, hypervolume and single-objective evolutions
// (pagmo_single.cc) behind the table of tuning/internal/pagmo_module.h, loaded by fotune with
// dlopen on first use.
#include "tuning/internal/pagmo_module.h"

#include <pagmo/algorithms/nsga2.hpp>
#include <pagmo/bfe.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <pagmo/utils/hypervolume.hpp>

#include "tuning/pagmo/pagmo_single.h"

namespace {

using fotune::tuning::internal::PagmoApi;
using fotune::tuning::internal::PagmoNsga2Request;

// The problem as pagmo sees it (pagmo wants a default-constructible, copyable UDP): a pointer
// to the request, which outlives the generation.
struct RequestProblem {
  const PagmoNsga2Request* request = nullptr;

  pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    return request->batch_fitness(x);
  }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {request->lower, request->upper};
  }
  pagmo::vector_double::size_type get_nobj() const { return request->objectives; }
  std::string get_name() const { return "fotune tuning problem"; }
};

// The batch evaluator nsga2 hands a generation's offspring to (a pagmo UDBFE).
struct RequestBatch {
  const PagmoNsga2Request* request = nullptr;

  pagmo::vector_double operator()(const pagmo::problem&, const pagmo::vector_double& dvs) const {
    return request->batch_fitness(dvs);
  }
};

void Nsga2Generation(const PagmoNsga2Request& request, std::vector<std::vector<double>>* next,
                     std::vector<std::vector<double>>* next_fitness) {
  const pagmo::problem prob{RequestProblem{&request}};
  pagmo::population pop(prob, 0u, request.seed);
  for (size_t k = 0; k < request.parents.size(); ++k) {
    pop.push_back(request.parents[k], request.parent_fitness[k]);
  }
  pagmo::nsga2 algorithm(1u, request.crossover_probability, request.crossover_eta,
                         request.mutation_probability, request.mutation_eta, request.seed);
  algorithm.set_bfe(pagmo::bfe{RequestBatch{&request}});
  pop = algorithm.evolve(pop);
  *next = pop.get_x();
  *next_fitness = pop.get_f();
}

double Hypervolume(const std::vector<std::vector<double>>& points,
                   const std::vector<double>& reference) {
  return pagmo::hypervolume(points, true).compute(reference);
}

}  // namespace

extern "C" __attribute__((visibility("default"))) const PagmoApi* fotune_pagmo_api_v2() {
  static const PagmoApi api{2, &Nsga2Generation, &Hypervolume,
                            &fotune::tuning::internal::EvolveSingle};
  return &api;
}
