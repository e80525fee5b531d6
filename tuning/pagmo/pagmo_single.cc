// The single-objective evolutions of libfotune_pagmo.so (tuning/internal/pagmo_module.h): pso_gen
// and gaco with fotune's batch as their bfe, cmaes, xnes and sade one generation at a time with
// their points asked on a probe copy first and then served from one batch.
#include "tuning/pagmo/pagmo_single.h"

#include <cstring>
#include <limits>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/algorithms/gaco.hpp>
#include <pagmo/algorithms/pso_gen.hpp>
#include <pagmo/algorithms/sade.hpp>
#include <pagmo/algorithms/xnes.hpp>
#include <pagmo/bfe.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <stdexcept>

namespace fotune::tuning::internal {

namespace {

// The fitness a generation's points get: recorded (the probe pass, every value the largest
// double, so that no probe point looks good), or served from the batch in order (the real pass).
struct Oracle {
  const PagmoSingleRequest* request = nullptr;
  bool probing = false;
  std::vector<std::vector<double>> asked;  // the probe's points, in order
  std::vector<double> served;              // their fitness, concatenated
  size_t next = 0;                         // the next point the real pass should ask
};

size_t FitnessSize(const PagmoSingleRequest& r) { return 1 + r.inequality_constraints; }

struct OracleProblem {
  Oracle* oracle = nullptr;

  pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    Oracle& o = *oracle;
    const size_t nf = FitnessSize(*o.request);
    if (o.probing) {
      o.asked.push_back(x);
      return pagmo::vector_double(nf, std::numeric_limits<double>::max());
    }
    if (o.next < o.asked.size() && o.asked[o.next].size() == x.size() &&
        std::memcmp(o.asked[o.next].data(), x.data(), x.size() * sizeof(double)) == 0) {
      const auto first = o.served.begin() + static_cast<std::ptrdiff_t>(o.next * nf);
      ++o.next;
      return {first, first + static_cast<std::ptrdiff_t>(nf)};
    }
    o.next = o.asked.size();  // off the probe's path: every later point is evaluated alone
    return o.request->batch_fitness(x);
  }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {oracle->request->lower, oracle->request->upper};
  }
  pagmo::vector_double::size_type get_nic() const {
    return oracle->request->inequality_constraints;
  }
  std::string get_name() const { return "fotune tuning problem"; }
};

struct OracleBatch {
  const PagmoSingleRequest* request = nullptr;
  pagmo::vector_double operator()(const pagmo::problem&, const pagmo::vector_double& dvs) const {
    return request->batch_fitness(dvs);
  }
};

double Knob(const PagmoSingleRequest& r, const char* name) {
  for (const auto& [k, v] : r.knobs) {
    if (k == name) return v;
  }
  throw std::logic_error(std::string("pagmo module: the request has no knob ") + name);
}

unsigned Whole(const PagmoSingleRequest& r, const char* name) {
  return static_cast<unsigned>(Knob(r, name));
}

pagmo::population Population(const pagmo::problem& prob, const std::vector<std::vector<double>>& x,
                             const std::vector<std::vector<double>>& f, unsigned seed) {
  pagmo::population pop(prob, 0u, seed);
  for (size_t k = 0; k < x.size(); ++k) pop.push_back(x[k], f[k]);
  return pop;
}

// cmaes, xnes, sade: `algorithm` has memory and one generation per evolve.
template <class Algorithm>
unsigned EvolveProbed(const PagmoSingleRequest& r, Algorithm algorithm) {
  Oracle oracle;
  oracle.request = &r;
  const pagmo::problem prob{OracleProblem{&oracle}};
  std::vector<std::vector<double>> x = r.population, f = r.fitness;
  const size_t n = r.lower.size();
  for (unsigned g = 0; g < r.generations; ++g) {
    oracle.probing = true;
    oracle.asked.clear();
    Algorithm probe = algorithm;  // the same random state and memory
    probe.evolve(Population(prob, x, f, r.seed));
    std::vector<double> flat;
    flat.reserve(oracle.asked.size() * n);
    for (const auto& p : oracle.asked) flat.insert(flat.end(), p.begin(), p.end());
    oracle.served = oracle.asked.empty() ? std::vector<double>{} : r.batch_fitness(flat);
    oracle.probing = false;
    oracle.next = 0;
    const pagmo::population next = algorithm.evolve(Population(prob, x, f, r.seed));
    x = next.get_x();
    f = next.get_f();
    if (oracle.asked.empty()) return g;  // the algorithm stopped before sampling
  }
  return r.generations;
}

template <class Algorithm>
unsigned EvolveBatched(const PagmoSingleRequest& r, Algorithm algorithm) {
  Oracle oracle;  // never probing: pagmo's single evaluations are evaluated alone
  oracle.request = &r;
  const pagmo::problem prob{OracleProblem{&oracle}};
  algorithm.set_bfe(pagmo::bfe{OracleBatch{&r}});
  algorithm.evolve(Population(prob, r.population, r.fitness, r.seed));
  return r.generations;
}

}  // namespace

unsigned EvolveSingle(const PagmoSingleRequest& r) {
  const unsigned s = r.seed;
  // pagmo's ftol and xtol stops are off (0): a run spends its generations. sade adapts F and CR
  // as jDE (variant_adptv 1): its trials depend on nothing of their own generation.
  if (r.algorithm == "cmaes") {
    return EvolveProbed(
        r, pagmo::cmaes(1u, Knob(r, "cc"), Knob(r, "cs"), Knob(r, "c1"), Knob(r, "cmu"),
                        Knob(r, "sigma0"), 0.0, 0.0, true, true, s));
  }
  if (r.algorithm == "xnes") {
    return EvolveProbed(r,
                        pagmo::xnes(1u, Knob(r, "eta_mu"), Knob(r, "eta_sigma"), Knob(r, "eta_b"),
                                    Knob(r, "sigma0"), 0.0, 0.0, true, true, s));
  }
  if (r.algorithm == "sade") {
    return EvolveProbed(r, pagmo::sade(1u, Whole(r, "variant"), 1u, 0.0, 0.0, true, s));
  }
  if (r.algorithm == "pso_gen") {
    return EvolveBatched(
        r, pagmo::pso_gen(r.generations, Knob(r, "omega"), Knob(r, "eta1"), Knob(r, "eta2"),
                          Knob(r, "max_vel"), Whole(r, "variant"), Whole(r, "neighb_type"),
                          Whole(r, "neighb_param"), false, s));
  }
  if (r.algorithm == "gaco") {
    return EvolveBatched(
        r, pagmo::gaco(r.generations, Whole(r, "ker"), Knob(r, "q"), Knob(r, "oracle"),
                       Knob(r, "acc"), Whole(r, "threshold"), Whole(r, "n_gen_mark"), 100000u,
                       100000u, Knob(r, "focus"), false, s));
  }
  throw std::logic_error("pagmo module: unknown algorithm " + r.algorithm);
}

}  // namespace fotune::tuning::internal
