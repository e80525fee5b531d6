#include "sim/fde/soe_history.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "sim/fde/exponential_sum.h"

namespace fotune::fde {

namespace {

// The per-step loops, over blocks of kLanes contiguous components (the arrays are padded to a
// multiple of kLanes with zeros, which stay zero): a block's accumulators stay in registers for
// the whole sweep over the modes. Built for AVX-512, AVX2 and the baseline ISA, chosen at load
// time. Each component sees the same multiplies and adds in the same order in every build (no
// FMA: fotune_sim is compiled with -ffp-contract=off, and no reassociation), so the results are
// bitwise identical on every x86-64 machine (checked on the paper's case: the same trace bits
// with -DFOTUNE_NO_VECTOR_CLONES, which builds the baseline only).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(FOTUNE_NO_VECTOR_CLONES)
#define FOTUNE_VECTOR_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define FOTUNE_VECTOR_CLONES
#endif

constexpr int kLanes = 8;
// kLanes doubles as one value (GCC/Clang vector extension): element-wise IEEE multiplies and
// adds, lowered to one AVX-512 register, two AVX2 or four SSE2 registers by each clone.
typedef double Block __attribute__((vector_size(kLanes * sizeof(double))));

#define FOTUNE_LOAD_BLOCK(block, pointer) std::memcpy(&(block), (pointer), sizeof(Block))
#define FOTUNE_STORE_BLOCK(pointer, block) std::memcpy((pointer), &(block), sizeof(Block))

int PaddedDim(int dim) { return (dim + kLanes - 1) / kLanes * kLanes; }

// E_i = d_i E_i + g_i inflow and far^k = sum_i gamma^k_i E_i (k = 0, 1) for `stride` components
// (a multiple of kLanes); e is modes x stride. Two blocks at a time where there are two, so that
// four independent sums are in flight (a block's sums are chains of adds).
FOTUNE_VECTOR_CLONES
void UpdateModesTwoKernels(int modes, int stride, const double* decay, const double* inflow_weight,
                           const double* gamma0, const double* gamma1,
                           const double* __restrict inflow, double* __restrict e,
                           double* __restrict far0, double* __restrict far1) {
  int c0 = 0;
  for (; c0 + 2 * kLanes <= stride; c0 += 2 * kLanes) {
    Block in, jn, a0 = {}, a1 = {}, b0 = {}, b1 = {};
    FOTUNE_LOAD_BLOCK(in, inflow + c0);
    FOTUNE_LOAD_BLOCK(jn, inflow + c0 + kLanes);
    double* ec = e + c0;
    for (int i = 0; i < modes; ++i, ec += stride) {
      Block v, u;
      FOTUNE_LOAD_BLOCK(v, ec);
      FOTUNE_LOAD_BLOCK(u, ec + kLanes);
      v = decay[i] * v + inflow_weight[i] * in;
      u = decay[i] * u + inflow_weight[i] * jn;
      FOTUNE_STORE_BLOCK(ec, v);
      FOTUNE_STORE_BLOCK(ec + kLanes, u);
      a0 += gamma0[i] * v;
      a1 += gamma1[i] * v;
      b0 += gamma0[i] * u;
      b1 += gamma1[i] * u;
    }
    FOTUNE_STORE_BLOCK(far0 + c0, a0);
    FOTUNE_STORE_BLOCK(far1 + c0, a1);
    FOTUNE_STORE_BLOCK(far0 + c0 + kLanes, b0);
    FOTUNE_STORE_BLOCK(far1 + c0 + kLanes, b1);
  }
  for (; c0 < stride; c0 += kLanes) {
    Block in, a0 = {}, a1 = {};
    FOTUNE_LOAD_BLOCK(in, inflow + c0);
    double* ec = e + c0;
    for (int i = 0; i < modes; ++i, ec += stride) {
      Block v;
      FOTUNE_LOAD_BLOCK(v, ec);
      v = decay[i] * v + inflow_weight[i] * in;
      FOTUNE_STORE_BLOCK(ec, v);
      a0 += gamma0[i] * v;
      a1 += gamma1[i] * v;
    }
    FOTUNE_STORE_BLOCK(far0 + c0, a0);
    FOTUNE_STORE_BLOCK(far1 + c0, a1);
  }
}

// As above for one kernel; `advance` false leaves the modes as they are (later kernels).
FOTUNE_VECTOR_CLONES
void UpdateModesOneKernel(int modes, int stride, const double* decay, const double* inflow_weight,
                          const double* gamma, const double* __restrict inflow, bool advance,
                          double* __restrict e, double* __restrict far) {
  for (int c0 = 0; c0 < stride; c0 += kLanes) {
    Block in, a = {};
    FOTUNE_LOAD_BLOCK(in, inflow + c0);
    double* ec = e + c0;
    for (int i = 0; i < modes; ++i, ec += stride) {
      Block v;
      FOTUNE_LOAD_BLOCK(v, ec);
      if (advance) {
        v = decay[i] * v + inflow_weight[i] * in;
        FOTUNE_STORE_BLOCK(ec, v);
      }
      a += gamma[i] * v;
    }
    FOTUNE_STORE_BLOCK(far + c0, a);
  }
}

// out = far + sum_{m=1..near} w[m] f_{n-m} for `stride` components (a multiple of kLanes), the
// lags added in order m = 1, 2, ...; f_{n-m} is in slot (n - m) mod kSoeNearLags of `recent`.
// Every block at once for up to four blocks (32 components), so that their chains of adds overlap.
FOTUNE_VECTOR_CLONES
void NearSum(int stride, int n, int near, const double* w, const double* __restrict far,
             const double* __restrict recent, double* __restrict out) {
  int c0 = 0;
  for (; c0 + 4 * kLanes <= stride; c0 += 4 * kLanes) {
    Block a, b, c, d;
    FOTUNE_LOAD_BLOCK(a, far + c0);
    FOTUNE_LOAD_BLOCK(b, far + c0 + kLanes);
    FOTUNE_LOAD_BLOCK(c, far + c0 + 2 * kLanes);
    FOTUNE_LOAD_BLOCK(d, far + c0 + 3 * kLanes);
    for (int m = 1; m <= near; ++m) {
      const double* f = recent + static_cast<size_t>((n - m) % kSoeNearLags) * stride + c0;
      Block fa, fb, fc, fd;
      FOTUNE_LOAD_BLOCK(fa, f);
      FOTUNE_LOAD_BLOCK(fb, f + kLanes);
      FOTUNE_LOAD_BLOCK(fc, f + 2 * kLanes);
      FOTUNE_LOAD_BLOCK(fd, f + 3 * kLanes);
      a += w[m] * fa;
      b += w[m] * fb;
      c += w[m] * fc;
      d += w[m] * fd;
    }
    FOTUNE_STORE_BLOCK(out + c0, a);
    FOTUNE_STORE_BLOCK(out + c0 + kLanes, b);
    FOTUNE_STORE_BLOCK(out + c0 + 2 * kLanes, c);
    FOTUNE_STORE_BLOCK(out + c0 + 3 * kLanes, d);
  }
  for (; c0 < stride; c0 += kLanes) {
    Block a;
    FOTUNE_LOAD_BLOCK(a, far + c0);
    for (int m = 1; m <= near; ++m) {
      Block f;
      FOTUNE_LOAD_BLOCK(f, recent + static_cast<size_t>((n - m) % kSoeNearLags) * stride + c0);
      a += w[m] * f;
    }
    FOTUNE_STORE_BLOCK(out + c0, a);
  }
}

#undef FOTUNE_LOAD_BLOCK
#undef FOTUNE_STORE_BLOCK

}  // namespace

SoeModes MakeSoeModes(const KernelOrigin& origin, int num_steps) {
  SoeModes out;
  out.weights.assign(origin.bases.size(), {});
  if (num_steps < kSoeNearLags) return out;  // every lag is near
  // Lag m uses g on [m - 1, m + 1]; m runs from kSoeNearLags to num_steps.
  const ExponentialSum sum =
      CaputoKernelExponentialSum(origin.alpha, kSoeNearLags - 1.0, num_steps + 1.0);
  out.rates = sum.rates;
  for (int i = 0; i < sum.size(); ++i) {
    const double x = sum.rates[static_cast<size_t>(i)];
    const double c = sum.weights[static_cast<size_t>(i)];
    out.decay.push_back(std::exp(-x));
    out.inflow.push_back(std::exp(-x * kSoeNearLags));
    for (size_t k = 0; k < origin.bases.size(); ++k) {
      double phi = 1.0;
      if (origin.bases[k] == KernelBasis::kBox) {
        phi = x > 0.0 ? std::expm1(x) / x : 1.0;
      } else {
        const double sinhc = x > 0.0 ? std::sinh(0.5 * x) / (0.5 * x) : 1.0;
        phi = sinhc * sinhc;
      }
      out.weights[k].push_back(c * phi);
    }
  }
  return out;
}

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
  stride_ = PaddedDim(dim);
  const size_t components = static_cast<size_t>(stride_);
  recent_.assign(kSoeNearLags * components, 0.0);
  sum_.assign(components, 0.0);
  far_.assign(w.size() * components, 0.0);
  mode_weights_.assign(w.size(), {});
  if (num_steps < kSoeNearLags) return;  // every lag is near
  SoeModes modes = MakeSoeModes(origin, num_steps);
  mode_decay_ = std::move(modes.decay);
  mode_inflow_ = std::move(modes.inflow);
  mode_weights_ = std::move(modes.weights);
  const std::vector<double>& rates = modes.rates;
  modes_.assign(mode_decay_.size() * components, 0.0);
  // The near weights are the caller's, the far ones are rebuilt from `origin`: they must describe
  // the same kernel. Compare at the first and the last far lag.
  for (size_t k = 0; k < w.size(); ++k) {
    for (const int m : {kSoeNearLags, num_steps}) {
      double rebuilt = 0.0;
      for (size_t i = 0; i < mode_decay_.size(); ++i) {
        rebuilt += mode_weights_[k][i] * std::exp(-rates[i] * m);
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
  std::fill(recent_.begin(), recent_.end(), 0.0);
  std::fill(modes_.begin(), modes_.end(), 0.0);
  std::fill(far_.begin(), far_.end(), 0.0);
}

void SoeHistory::Append(int j, const double* f) {
  std::memcpy(recent_.data() + static_cast<size_t>(j % kSoeNearLags) * stride_, f,
              sizeof(double) * static_cast<size_t>(this->dim()));
  const int n = j + 1;
  if (n >= kSoeNearLags && !modes_.empty()) UpdateModes(n);
}

// E_i(n) = e^-lambda_i E_i(n-1) + e^(-lambda_i 16) f_{n-16}, and in the same sweep the far sums
// sum_i gamma^k_i E_i(n) of every kernel. f_{n-16} is in slot n mod 16 of the ring of recent
// values (f_{n-1} was just written to slot (n-1) mod 16).
void SoeHistory::UpdateModes(int n) {
  const size_t stride = static_cast<size_t>(stride_);
  const double* inflow = recent_.data() + static_cast<size_t>(n % kSoeNearLags) * stride;
  const int modes = num_modes();
  const size_t kernels = mode_weights_.size();
  if (kernels == 2) {
    UpdateModesTwoKernels(modes, stride_, mode_decay_.data(), mode_inflow_.data(),
                          mode_weights_[0].data(), mode_weights_[1].data(), inflow, modes_.data(),
                          far_.data(), far_.data() + stride);
  } else {
    for (size_t k = 0; k < kernels; ++k) {
      UpdateModesOneKernel(modes, stride_, mode_decay_.data(), mode_inflow_.data(),
                           mode_weights_[k].data(), inflow, k == 0, modes_.data(),
                           far_.data() + k * stride);
    }
  }
}

// Far sums (zero before lag 16 is reached), then the near lags 1 .. min(15, n) in order.
void SoeHistory::Sum(int k, double* out) const {
  const int n = pushed();
  const std::vector<double>& w = kernels()[static_cast<size_t>(k)];
  const int near = std::min(kSoeNearLags - 1, n);
  NearSum(stride_, n, near, w.data(), far_.data() + static_cast<size_t>(k) * stride_,
          recent_.data(), sum_.data());
  std::memcpy(out, sum_.data(), sizeof(double) * static_cast<size_t>(this->dim()));
}

}  // namespace fotune::fde
