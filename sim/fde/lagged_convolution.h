// The memory term of product-integration rules: lagged convolutions computed as the data arrive.
//
// For K kernels w^k (k = 0..K-1) and a sequence of vectors f_0, f_1, ... in R^dim that becomes
// known one step at a time, LaggedConvolution delivers
//
//   C^k_n = sum_{j=0}^{n-1} w^k_{n-j} f_j,      n = 1 .. num_steps,
//
// as soon as f_0 .. f_{n-1} have been pushed. Three algorithms; the first two compute exactly the
// same sums:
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
//  - kSumOfExponentials: lags below kSoeNearLags = 16 are summed directly; the weights of the
//             longer lags are rebuilt from an exponential sum of the Caputo kernel
//             (exponential_sum.h), w_m = sum_i gamma_i e^(-lambda_i m), so that the far part is
//             sum_i gamma_i E_i(n) with modes E_i(n) = sum_{j <= n-16} e^(-lambda_i (n-j)) f_j,
//             each updated by one multiply-add per step: O(N) time, O(dim * modes) memory for
//             the modes. It needs to know where the kernels come from (KernelOrigin). Every far
//             weight is within ExponentialSum::kRelativeErrorBound (3e-12) of the exact one,
//             so |C_soe - C_direct| <= 3e-12 sum_m w_m |f_{n-m}| up to rounding.
//
// Thread safety: an instance is used by one thread at a time. FFTW plan creation and
// destruction are serialised internally, so distinct instances may live in distinct threads.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace fotune::fde {

enum class HistoryAlgorithm { kDirect, kFast, kSumOfExponentials };

// "direct" | "fast" | "soe"; throws std::invalid_argument listing the valid names otherwise.
HistoryAlgorithm HistoryAlgorithmFromName(const std::string& name);
const char* HistoryAlgorithmName(HistoryAlgorithm algorithm);

// Where product-integration weights come from: w_m = int phi(s - m) g(s) ds with the Caputo
// kernel g(s) = s^(a-1) / Gamma(a) and a basis function phi.
enum class KernelBasis {
  kBox,  // phi = 1 on [-1, 0]: w_m = b_{m-1}, the lagged rectangle weights
  kHat,  // phi = 1 - |u| on [-1, 1]: w_m = a_m, the trapezoidal weights
};
struct KernelOrigin {
  double alpha = 1.0;
  std::vector<KernelBasis> bases;  // one per kernel
};

// Lags below this are summed directly by kSumOfExponentials.
inline constexpr int kSoeNearLags = 16;

class LaggedConvolution {
 public:
  // kernels[k][m] is w^k_m for lags m = 0 .. num_steps (entry 0 is never used). Each kernel
  // must have at least num_steps + 1 entries. kSumOfExponentials needs `origin` (one basis per
  // kernel) and uses the given weights for the lags below kSoeNearLags only.
  LaggedConvolution(HistoryAlgorithm algorithm, std::vector<std::vector<double>> kernels,
                    int num_steps, int dim, const KernelOrigin* origin = nullptr);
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
  // Number of exponential modes (kSumOfExponentials; 0 otherwise).
  int num_modes() const { return static_cast<int>(mode_decay_.size()); }

 private:
  struct Level;
  struct Scratch;
  void PropagateBlock(int end);
  void InitExponentialModes(const KernelOrigin* origin);
  void UpdateExponentialModes();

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
  // kSumOfExponentials: per mode e^-lambda and e^(-lambda kSoeNearLags); per kernel the mode
  // weights gamma^k_i; the modes E_i(n), modes x dim (component fastest).
  std::vector<double> mode_decay_;
  std::vector<double> mode_inflow_;
  std::vector<std::vector<double>> mode_weights_;
  std::vector<double> modes_;
  std::vector<double> recent_;  // ring of the last 16 pushed values, 16 x dim (f_j in j mod 16)
  std::vector<double> far_;     // kernels x dim: far sums at the current n
};

}  // namespace fotune::fde
