#include "sim/fde/soe_history.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "sim/fde/exponential_sum.h"

namespace fotune::fde {

namespace {

// The per-step loops, over components (contiguous). Built twice, for AVX2 and for the baseline
// ISA, chosen at load time. Each component sees the same multiplies and adds in the same order
// in both builds (no FMA is enabled, no reassociation), so the results are bitwise identical on
// every x86-64 machine (checked on the paper's case: the same trace bits with
// -DFOTUNE_NO_VECTOR_CLONES, which builds the baseline only).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(FOTUNE_NO_VECTOR_CLONES)
#define FOTUNE_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define FOTUNE_VECTOR_CLONES
#endif

FOTUNE_VECTOR_CLONES
void UpdateModesTwoKernels(int modes, int dim, const double* decay, const double* inflow_weight,
                           const double* gamma0, const double* gamma1,
                           const double* __restrict inflow, double* __restrict e,
                           double* __restrict far0, double* __restrict far1) {
  for (int i = 0; i < modes; ++i, e += dim) {
    const double d = decay[i], g = inflow_weight[i], w0 = gamma0[i], w1 = gamma1[i];
    for (int c = 0; c < dim; ++c) {
      const double v = d * e[c] + g * inflow[c];
      e[c] = v;
      far0[c] += w0 * v;
      far1[c] += w1 * v;
    }
  }
}

// As above for one kernel; `advance` false leaves the modes as they are (later kernels).
FOTUNE_VECTOR_CLONES
void UpdateModesOneKernel(int modes, int dim, const double* decay, const double* inflow_weight,
                          const double* gamma, const double* __restrict inflow, bool advance,
                          double* __restrict e, double* __restrict far) {
  for (int i = 0; i < modes; ++i, e += dim) {
    const double d = decay[i], g = inflow_weight[i], w = gamma[i];
    if (advance) {
      for (int c = 0; c < dim; ++c) e[c] = d * e[c] + g * inflow[c];
    }
    for (int c = 0; c < dim; ++c) far[c] += w * e[c];
  }
}

// out += w * f.
FOTUNE_VECTOR_CLONES
void AddScaled(int dim, double w, const double* __restrict f, double* __restrict out) {
  for (int c = 0; c < dim; ++c) out[c] += w * f[c];
}

}  // namespace

// Far weight of lag m >= kSoeNearLags: int phi(s - m) sum_i c_i e^(-lambda_i s) ds
// = sum_i c_i Phi(lambda_i) e^(-lambda_i m) with Phi(x) = int phi(u) e^(-x u) du:
// (e^x - 1) / x for the box on [-1, 0], (sinh(x/2) / (x/2))^2 for the hat on [-1, 1].
SoeHistory::SoeHistory(std::vector<std::vector<double>> kernels, int num_steps, int dim,
                       const KernelOrigin& origin)
    : History(std::move(kernels), num_steps, dim) {
  const std::vector<std::vector<double>>& w = this->kernels();
  if (origin.bases.size() != w.size()) {
    throw std::invalid_argument(fmt::format(
        "SoeHistory: the kernels' origin has {} bases for {} kernels (one basis per kernel)",
        origin.bases.size(), w.size()));
  }
  const size_t components = static_cast<size_t>(dim);
  recent_.assign(kSoeNearLags * components, 0.0);
  far_.assign(w.size() * components, 0.0);
  mode_weights_.assign(w.size(), {});
  if (num_steps < kSoeNearLags) return;  // every lag is near
  // Lag m uses g on [m - 1, m + 1]; m runs from kSoeNearLags to num_steps.
  const ExponentialSum sum =
      CaputoKernelExponentialSum(origin.alpha, kSoeNearLags - 1.0, num_steps + 1.0);
  for (int i = 0; i < sum.size(); ++i) {
    const double x = sum.rates[static_cast<size_t>(i)];
    const double c = sum.weights[static_cast<size_t>(i)];
    mode_decay_.push_back(std::exp(-x));
    mode_inflow_.push_back(std::exp(-x * kSoeNearLags));
    for (size_t k = 0; k < w.size(); ++k) {
      double phi = 1.0;
      if (origin.bases[k] == KernelBasis::kBox) {
        phi = x > 0.0 ? std::expm1(x) / x : 1.0;
      } else {
        const double sinhc = x > 0.0 ? std::sinh(0.5 * x) / (0.5 * x) : 1.0;
        phi = sinhc * sinhc;
      }
      mode_weights_[k].push_back(c * phi);
    }
  }
  modes_.assign(mode_decay_.size() * components, 0.0);
  // The near weights are the caller's, the far ones are rebuilt from `origin`: they must describe
  // the same kernel. Compare at the first and the last far lag.
  for (size_t k = 0; k < w.size(); ++k) {
    for (const int m : {kSoeNearLags, num_steps}) {
      double rebuilt = 0.0;
      for (size_t i = 0; i < mode_decay_.size(); ++i) {
        rebuilt += mode_weights_[k][i] * std::exp(-sum.rates[i] * m);
      }
      const double given = w[k][static_cast<size_t>(m)];
      if (!(std::abs(rebuilt - given) <= 1e-9 * std::abs(given))) {
        throw std::invalid_argument(fmt::format(
            "SoeHistory: kernel {} has w_{} = {:.17g}, but alpha = {} and its basis give "
            "{:.17g}: the origin does not describe the kernels",
            k, m, given, origin.alpha, rebuilt));
      }
    }
  }
}

void SoeHistory::Clear() {
  std::fill(modes_.begin(), modes_.end(), 0.0);
  std::fill(far_.begin(), far_.end(), 0.0);
}

void SoeHistory::Append(int j, const double* f) {
  const size_t dim = static_cast<size_t>(this->dim());
  std::memcpy(recent_.data() + static_cast<size_t>(j % kSoeNearLags) * dim, f,
              sizeof(double) * dim);
  const int n = j + 1;
  if (n >= kSoeNearLags && !modes_.empty()) UpdateModes(n);
}

// E_i(n) = e^-lambda_i E_i(n-1) + e^(-lambda_i 16) f_{n-16}, and in the same sweep the far sums
// sum_i gamma^k_i E_i(n) of every kernel. f_{n-16} is in slot n mod 16 of the ring of recent
// values (f_{n-1} was just written to slot (n-1) mod 16).
void SoeHistory::UpdateModes(int n) {
  const size_t dim = static_cast<size_t>(this->dim());
  const double* inflow = recent_.data() + static_cast<size_t>(n % kSoeNearLags) * dim;
  std::fill(far_.begin(), far_.end(), 0.0);
  const int modes = num_modes();
  const size_t kernels = mode_weights_.size();
  if (kernels == 2) {
    UpdateModesTwoKernels(modes, this->dim(), mode_decay_.data(), mode_inflow_.data(),
                          mode_weights_[0].data(), mode_weights_[1].data(), inflow, modes_.data(),
                          far_.data(), far_.data() + dim);
  } else {
    for (size_t k = 0; k < kernels; ++k) {
      UpdateModesOneKernel(modes, this->dim(), mode_decay_.data(), mode_inflow_.data(),
                           mode_weights_[k].data(), inflow, k == 0, modes_.data(),
                           far_.data() + k * dim);
    }
  }
}

// Far sums (zero before lag 16 is reached), then the near lags 1 .. min(15, n) in order.
void SoeHistory::Sum(int k, double* out) const {
  const int n = pushed();
  const size_t dim = static_cast<size_t>(this->dim());
  std::memcpy(out, far_.data() + static_cast<size_t>(k) * dim, sizeof(double) * dim);
  const std::vector<double>& w = kernels()[static_cast<size_t>(k)];
  const int near = std::min(kSoeNearLags - 1, n);
  for (int m = 1; m <= near; ++m) {
    AddScaled(this->dim(), w[static_cast<size_t>(m)],
              recent_.data() + static_cast<size_t>((n - m) % kSoeNearLags) * dim, out);
  }
}

}  // namespace fotune::fde
