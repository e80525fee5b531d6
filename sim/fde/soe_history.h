// The sum-of-exponentials history (history.h): O(N) time over a run.
//
// Lags below kSoeNearLags = 16 are summed directly with the given weights; the weights of the
// longer lags are rebuilt from an exponential sum of the Caputo kernel (exponential_sum.h),
// w_m = sum_i gamma_i e^(-lambda_i m), so that the far part is sum_i gamma_i E_i(n) with modes
// E_i(n) = sum_{j <= n-16} e^(-lambda_i (n-j)) f_j, each updated by one multiply-add per step:
// O(dim * modes) memory for the modes. Every far weight is within
// ExponentialSum::kRelativeErrorBound (3e-12) of the exact one, so
// |C_soe - C_direct| <= 3e-12 sum_m w_m |f_{n-m}| up to rounding.
//
// The per-step loops are built for AVX-512, AVX2 and the baseline ISA, chosen at load time, with
// the same operations in the same order: bitwise identical results on every x86-64 machine.
//
// Thread safety: as History.
#pragma once

#include <vector>

#include "sim/fde/history.h"

namespace fotune::fde {

// Lags below this are summed directly by SoeHistory.
inline constexpr int kSoeNearLags = 16;

// The exponential modes of SoeHistory for kernels of `origin` (one basis per kernel) over lags
// kSoeNearLags .. num_steps: per mode its rate lambda_i, e^-lambda_i and e^(-lambda_i
// kSoeNearLags), and per kernel k the mode weights gamma^k_i. Empty when num_steps <
// kSoeNearLags. SoeHistory and the per-lane batch history (lane_pece.h) use these values.
struct SoeModes {
  std::vector<double> rates, decay, inflow;
  std::vector<std::vector<double>> weights;  // [kernel][mode]
};
SoeModes MakeSoeModes(const KernelOrigin& origin, int num_steps);

class SoeHistory : public History {
 public:
  // Arguments as History's constructor; `origin` must hold one basis per kernel and describe
  // the kernels (checked at the first and the last far lag to 1e-9 relative): throws
  // std::invalid_argument otherwise.
  SoeHistory(std::vector<std::vector<double>> kernels, int num_steps, int dim,
             const KernelOrigin& origin);

  void Sum(int k, double* out) const override;
  HistoryAlgorithm algorithm() const override { return HistoryAlgorithm::kSumOfExponentials; }
  // Number of exponential modes (0 when num_steps < kSoeNearLags: every lag is near).
  int num_modes() const { return static_cast<int>(mode_decay_.size()); }

 protected:
  void Append(int j, const double* f) override;
  void Clear() override;

 private:
  void UpdateModes(int n);

  // Arrays over components have stride_ entries per row: dim rounded up to the vector block,
  // the padding zero.
  int stride_ = 0;
  // Per mode e^-lambda and e^(-lambda kSoeNearLags); per kernel the mode weights gamma^k_i; the
  // modes E_i(n), modes x stride (component fastest).
  std::vector<double> mode_decay_;
  std::vector<double> mode_inflow_;
  std::vector<std::vector<double>> mode_weights_;
  std::vector<double> modes_;
  std::vector<double> recent_;  // ring of the last 16 pushed values, 16 x stride (f_j in j mod 16)
  std::vector<double> far_;     // kernels x stride: far sums at the current n
  mutable std::vector<double> sum_;  // stride: Sum's result before it is copied out
};

}  // namespace fotune::fde
