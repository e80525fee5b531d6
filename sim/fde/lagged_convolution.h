// The memory term of product-integration rules: lagged convolutions computed as the data arrive.
//
// For K kernels w^k (k = 0..K-1) and a sequence of vectors f_0, f_1, ... in R^dim that becomes
// known one step at a time, LaggedConvolution delivers
//
//   C^k_n = sum_{j=0}^{n-1} w^k_{n-j} f_j,      n = 1 .. num_steps,
//
// as soon as f_0 .. f_{n-1} have been pushed. Two algorithms compute exactly the same sums:
//
//  - kDirect: the O(N^2) sum, evaluated at each request. The reference.
//  - kFast:   the nested-block scheme of Hairer, Lubich and Schlichte (SIAM J. Sci. Stat.
//             Comput. 6, 1985), as used in Garrappa's FDE codes. Time is cut into base blocks of
//             r steps; the interaction of every pair of earlier blocks with the block being
//             computed is added ahead of time, in one FFT convolution (FFTW) per binary level:
//             when the base block ending at step e finishes, with l = ctz(e / r) and L = r 2^l,
//             the L values f_{e-L} .. f_{e-1} are convolved with lags 1 .. 2L-1 into targets
//             e .. e+L-1 (one component at a time, so its buffers stay in cache). Each
//             (source block, target block) pair is visited exactly once, at the
//             level where their block indices first differ in binary. Cost O(N log^2 N); the
//             result differs from kDirect by FFT rounding only (about 1e-15 relative).
//
// Thread safety: an instance is used by one thread at a time. FFTW plan creation and
// destruction are serialised internally, so distinct instances may live in distinct threads.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace fotune::fde {

enum class HistoryAlgorithm { kDirect, kFast };

// "direct" | "fast"; throws std::invalid_argument listing the valid names otherwise.
HistoryAlgorithm HistoryAlgorithmFromName(const std::string& name);
const char* HistoryAlgorithmName(HistoryAlgorithm algorithm);

class LaggedConvolution {
 public:
  // kernels[k][m] is w^k_m for lags m = 0 .. num_steps (entry 0 is never used). Each kernel
  // must have at least num_steps + 1 entries.
  LaggedConvolution(HistoryAlgorithm algorithm, std::vector<std::vector<double>> kernels,
                    int num_steps, int dim);
  ~LaggedConvolution();
  LaggedConvolution(const LaggedConvolution&) = delete;
  LaggedConvolution& operator=(const LaggedConvolution&) = delete;

  // Forgets every pushed value; plans and kernel transforms are kept for the next run.
  void Reset();

  // Appends f_j (dim values), j = number of values pushed so far; at most num_steps + 1.
  void Push(const double* f);

  // Writes C^k_n for n = number of values pushed so far (1 <= n <= num_steps) into out[0..dim).
  void History(int k, double* out) const;

  int pushed() const { return pushed_; }
  int num_steps() const { return num_steps_; }
  int dim() const { return dim_; }
  HistoryAlgorithm algorithm() const { return algorithm_; }

 private:
  struct Level;
  struct Scratch;
  void PropagateBlock(int end);

  HistoryAlgorithm algorithm_;
  std::vector<std::vector<double>> kernels_;
  std::vector<std::vector<double>> reversed_;  // kernels_ reversed over lags 0..num_steps
  int num_steps_;
  int dim_;
  int block_;  // base block length r (fast only)
  int pushed_ = 0;
  std::vector<double> values_;                // dim x (num_steps+1), component-major
  std::vector<std::vector<double>> pending_;  // per kernel, dim x (num_steps+1): far-history sums
  std::vector<std::unique_ptr<Level>> levels_;
  std::unique_ptr<Scratch> scratch_;
};

}  // namespace fotune::fde
