// The nested-block history of Hairer, Lubich and Schlichte (SIAM J. Sci. Stat. Comput. 6, 1985),
// as used in Garrappa's FDE codes (history.h).
//
// Time is cut into base blocks of r steps (r = 64, FOTUNE_BASE_BLOCK); sums within the current
// block are direct. The interaction of every pair of earlier blocks with the block being
// computed is added ahead of time, in one FFT convolution (FFTW) per binary level: when the base
// block ending at step e finishes, with l = ctz(e / r) and L = r 2^l, the L values
// f_{e-L} .. f_{e-1} are convolved with lags 1 .. 2L-1 into targets e .. e+L-1 (one component at
// a time, so its buffers stay in cache). Each (source block, target block) pair is visited
// exactly once, at the level where their block indices first differ in binary. Cost
// O(N log^2 N); the result differs from DirectHistory by FFT rounding only (about 1e-15
// relative). FFTW_ESTIMATE plans: the same numbers on every run.
//
// Thread safety: as History. FFTW plan creation and destruction are serialised internally.
#pragma once

#include <memory>
#include <vector>

#include "sim/fde/direct_history.h"

namespace fotune::fde {

class FastHistory : public DirectHistory {
 public:
  // Arguments as History's constructor.
  FastHistory(std::vector<std::vector<double>> kernels, int num_steps, int dim);
  ~FastHistory() override;

  void Sum(int k, double* out) const override;
  HistoryAlgorithm algorithm() const override { return HistoryAlgorithm::kFast; }

 protected:
  void Append(int j, const double* f) override;
  void Clear() override;

 private:
  struct Level;
  struct Scratch;
  void PropagateBlock(int end);

  int block_;                                 // base block length r
  std::vector<std::vector<double>> pending_;  // per kernel, dim x (num_steps+1): far-history sums
  std::vector<std::unique_ptr<Level>> levels_;
  std::unique_ptr<Scratch> scratch_;
};

}  // namespace fotune::fde
