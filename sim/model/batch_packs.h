// The lanes of a batched simulation (batch_simulation.h) as data: the per-pack coefficients,
// plant parameters, time terms and scratch that the batch's right-hand side reads, and the
// right-hand side of one pack. Internal to sim/model.
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "sim/model/closed_loop.h"
#include "sim/model/loop_kernel.h"

namespace fotune::model::internal {

// The per-pack data of one pass: coefficients, plant parameters, time terms and scratch.
struct Pack {
  LoopCoefficients<LanePack> coefficients;
  LanePack p[4];  // the Chua-Hartley parameters
  LoopScratch<LanePack> scratch;
  LaneVector<LanePack> X, dX;  // aligned copies of the pack's part of the batch vector
  LanePack y_d{}, dy_d{};
  LaneVector<LanePack> d;
  LanePack u{}, u_applied{}, s1{};  // at the last evaluation
};
using Packs = std::vector<Pack, LaneAllocator<Pack>>;

// The loops of a pass, lanes rounded up to whole packs: lane k >= K is a copy of its pack's
// first lane (whose results are dropped).
struct BatchLanes {
  const std::vector<const ClosedLoop*>& loops;
  int K = 0, packs = 0, lanes = 0;
  int source(int lane) const { return lane < K ? lane : lane / kLanePack * kLanePack; }
  const ClosedLoop& loop(int lane) const { return *loops[static_cast<size_t>(source(lane))]; }
};

// The packs of the pass (coefficients, parameters, scratch) and the batch vector's X0 (each
// lane's ClosedLoop::InitialState from its x0).
Packs MakePacks(const BatchLanes& lanes, const std::vector<Eigen::VectorXd>& x0,
                Eigen::VectorXd& X0);

// The time terms of every lane (reference, its derivative, disturbances) written into the packs
// at t; computed once per t.
class TimeTerms {
 public:
  TimeTerms(const BatchLanes& lanes, bool vector_trig);
  void At(double t, Packs& packs);

 private:
  // Per pack, for vector_trig: the reference's A, w, p, offset and Weyl factors; per
  // disturbance term amplitude, frequency, phase, offset. A lane whose reference is Caputo or
  // one of whose disturbance terms is an expression gets the scalar values (scalar_lanes).
  struct Constants {
    LanePack a, w, p, offset, weyl_factor, weyl_shift;
    std::vector<LanePack> da, dw, dp, doffset;
    std::vector<int> scalar_lanes;
  };
  // The time terms of one lane with the scalar functions (Reference::Value, the Weyl form or
  // Reference::FractionalDerivative, Plant::Disturbances).
  void Scalar(int lane, double t, Packs& packs);

  const BatchLanes& lanes_;
  bool vector_trig_;
  int n_;
  double t_ = NAN;
  std::vector<double> d_, weyl_factor_, weyl_shift_;
  std::vector<Constants> constants_;
};

// The right-hand side of pack k at its X (time terms already set).
void PackRhs(const Layout& L, FilterKind filter, bool vector_exp, Pack& k);

}  // namespace fotune::model::internal
