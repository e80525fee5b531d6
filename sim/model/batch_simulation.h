// Batched simulation: K closed loops of the same structure advanced together in one solver pass
// (a robust objective's scenarios, a Monte Carlo study's samples, a population of gain sets).
//
// What the lanes share, and what may differ:
//   shared     plant order and kind (the built-in Chua-Hartley plant), number of fuzzy rules,
//              filter kind, the solver options but alpha (method "pece", history "soe", T, h)
//   per lane   alpha, plant parameters, disturbance terms, reference, gains (any values), x(0)
// BatchRefusal() says why a set of loops cannot be batched (an expression plant, another method
// or history, loops that differ in order, rules or filter, a solver alpha other than lane 0's,
// a multi-order plant whose states' orders are not all its loop's alpha, or solver options with
// component_alpha: a lane has one order);
// Simulate() then throws with that reason, and callers run those loops one at a time
// (model::Simulate).
//
// Layout: the lanes are rounded up to whole packs of kLanePack (8) loops, the missing ones
// filled with copies of the pack's first lane (whose results are dropped); state component c of
// lane p*8 + q is entry p*8*dim + c*8 + q of one vector of dimension 8 * packs * dim. When every
// lane has the same alpha, the pece stepper and the soe history (sim/fde) run on that vector as
// on any other: their arithmetic is element by element. When lanes differ in alpha, the per-lane
// variant of both (sim/fde/lane_pece.h) runs on it instead: each lane's own h^a, weights and
// exponential modes, one 8-lane vector of them per pack (lanes with fewer modes padded with zero
// modes, which change no bit). The right-hand side is loop_kernel.h's, instantiated on 8-lane
// vectors (alpha enters it only through each lane's reference derivative).
//
// Same bits (BatchOptions::vector_exp and vector_trig false): every operation a lane sees is the
// operation the one-at-a-time path (model::Simulate with the same solver options and the lane's
// alpha) performs on that loop, in the same order, so a lane's series, metrics and status are
// bitwise those of model::Simulate, with one alpha or several. With the defaults (vector_exp,
// vector_trig: exponentials, sines and cosines within 2 ulp of libm's) a lane's metrics differ
// from model::Simulate's by rounding (the bound measured is in docs/performance.md). Either way
// a lane's result is independent of K, of its position and of its neighbours (their alphas
// included), and the same on every x86-64 machine (tests/tuning/batch_test.cc): lanes never
// interact.
//
// Divergence: a lane whose state leaves the divergence bound (or turns non-finite), or whose
// right-hand side turns non-finite, is frozen at that step with its own status, failure time
// and message (those model::Simulate reports); its later values are pushed to the history as
// zeros and ignored, and the other lanes go on. The pass ends when every lane is done.
//
// Thread safety: a BatchSimulator holds the solver workspace (rebuilt when the solver options,
// the lane count or, with several alphas, the lanes' alphas change); one thread at a time.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "sim/fde/solver.h"
#include "sim/fde/step_loop.h"
#include "sim/model/closed_loop.h"
#include "sim/model/simulation.h"

namespace fotune::model {

// Why `loops` cannot run as one batch with `solver_options` (one line naming the field), or
// empty when they can. An empty list cannot.
std::string BatchRefusal(const std::vector<const ClosedLoop*>& loops,
                         const fde::FdeOptions& solver_options);

struct BatchOptions {
  // The exponentials of the fuzzy basis (15 per evaluation of the paper's loop, the largest cost
  // of a batched right-hand side) in vector arithmetic (loop_kernel.h, LaneVectorExp: within a
  // few ulp of std::exp) instead of std::exp lane by lane. true: faster, and a lane differs
  // from its one-at-a-time run by rounding (the measured bound is in docs/performance.md,
  // "Batched simulation"); false: every lane has the bits of its one-at-a-time run.
  bool vector_exp = true;
  // The reference y_d = A cos(w t + p) + offset, its Weyl derivative and the sinusoidal
  // disturbances (5 sines and cosines per step of the paper's loop) in vector arithmetic
  // (loop_kernel.h, LaneVectorSinCos: within 2 ulp of std::sin and std::cos) instead of the
  // scalar functions lane by lane. Lanes with a Caputo reference or an expression disturbance,
  // and packs with an argument beyond 1e5 rad, use the scalar functions.
  bool vector_trig = true;
};

class BatchSimulator {
 public:
  explicit BatchSimulator(BatchOptions options = {});
  ~BatchSimulator();

  // Runs loops[k] from plant state x0[k], every lane in one pass; result k is lane k's, as
  // model::Simulate would give it with solver_options at loops[k]->alpha() and without a trace
  // (solver_options.alpha must be loops[0]->alpha(); options.record_trace must be false;
  // options.cancel is polled as Simulate polls it). SolveSummary::wall_time_s of each lane is the
  // pass's wall time divided by the lane count. Throws std::invalid_argument with BatchRefusal's
  // reason, on a size mismatch, on a bad x0 (as ClosedLoop::InitialState) or with a trace.
  std::vector<SimulationResult> Simulate(const std::vector<const ClosedLoop*>& loops,
                                         const std::vector<Eigen::VectorXd>& x0,
                                         const fde::FdeOptions& solver_options,
                                         const SimulationOptions& options);

 private:
  struct Workspace;
  // The step engine for these options and lanes, the workspace's when it fits (else made anew).
  fde::StepEngine& Engine(const fde::FdeOptions& solver_options, int total, int lane_dim,
                          const std::vector<double>& alphas, bool one_alpha);
  BatchOptions options_;
  std::unique_ptr<Workspace> workspace_;
};

}  // namespace fotune::model
