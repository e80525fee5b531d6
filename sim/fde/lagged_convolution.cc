#include "sim/fde/lagged_convolution.h"

#include <fftw3.h>
#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <complex>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include "sim/fde/exponential_sum.h"

namespace fotune::fde {

namespace {

// FFTW's planner is not thread-safe; executing a plan on new arrays is.
std::mutex& PlannerMutex() {
  static std::mutex mutex;
  return mutex;
}

template <typename T>
struct FftwDeleter {
  void operator()(T* p) const { fftw_free(p); }
};
template <typename T>
using FftwBuffer = std::unique_ptr<T[], FftwDeleter<T>>;

FftwBuffer<double> AllocReal(size_t n) { return FftwBuffer<double>(fftw_alloc_real(n)); }
FftwBuffer<fftw_complex> AllocComplex(size_t n) {
  return FftwBuffer<fftw_complex>(fftw_alloc_complex(n));
}

// Base block length r: sums within a block are direct. Chosen with bench/fde_bench
// (docs/performance.md): 32, 64 and 128 are within a few per cent of each other.
#ifndef FOTUNE_BASE_BLOCK
#define FOTUNE_BASE_BLOCK 64
#endif
constexpr int kBaseBlock = FOTUNE_BASE_BLOCK;

// The per-step loops of kSumOfExponentials, over components (contiguous). Built twice, for AVX2
// and for the baseline ISA, chosen at load time. Each component sees the same multiplies and
// adds in the same order in both builds (no FMA is enabled, no reassociation), so the results
// are bitwise identical on every x86-64 machine (checked on the paper's case: the same trace
// bits with -DFOTUNE_NO_VECTOR_CLONES, which builds the baseline only).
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

HistoryAlgorithm HistoryAlgorithmFromName(const std::string& name) {
  if (name == "direct") return HistoryAlgorithm::kDirect;
  if (name == "fast") return HistoryAlgorithm::kFast;
  if (name == "soe") return HistoryAlgorithm::kSumOfExponentials;
  throw std::invalid_argument(
      fmt::format("history: unknown algorithm '{}' (valid: fast, direct, soe)", name));
}

const char* HistoryAlgorithmName(HistoryAlgorithm algorithm) {
  switch (algorithm) {
    case HistoryAlgorithm::kDirect:
      return "direct";
    case HistoryAlgorithm::kFast:
      return "fast";
    case HistoryAlgorithm::kSumOfExponentials:
      return "soe";
  }
  return "?";
}

// One binary level: convolution of L sources with lags 1..2L-1 by FFTs of size 2L, on
// component-major buffers (one row of 2L reals, or L+1 bins, per component).
struct LaggedConvolution::Level {
  int length = 0;  // L
  fftw_plan forward = nullptr;
  fftw_plan backward = nullptr;
  std::vector<FftwBuffer<fftw_complex>> kernel_spectra;  // per kernel, L+1 bins, scaled by 1/2L

  ~Level() {
    std::lock_guard<std::mutex> lock(PlannerMutex());
    if (forward) fftw_destroy_plan(forward);
    if (backward) fftw_destroy_plan(backward);
  }
};

// FFT scratch shared by the levels and components: 2L reals (signal) and L+1 bins, longest L.
struct LaggedConvolution::Scratch {
  FftwBuffer<double> signal;
  FftwBuffer<fftw_complex> spectrum;
  FftwBuffer<fftw_complex> product;
};

LaggedConvolution::LaggedConvolution(HistoryAlgorithm algorithm,
                                     std::vector<std::vector<double>> kernels, int num_steps,
                                     int dim, const KernelOrigin* origin)
    : algorithm_(algorithm),
      kernels_(std::move(kernels)),
      num_steps_(num_steps),
      dim_(dim),
      block_(kBaseBlock) {
  if (num_steps < 1) throw std::invalid_argument("LaggedConvolution: num_steps must be >= 1");
  if (dim < 1) throw std::invalid_argument("LaggedConvolution: dim must be >= 1");
  for (const auto& w : kernels_) {
    if (w.size() < static_cast<size_t>(num_steps) + 1) {
      throw std::invalid_argument("LaggedConvolution: a kernel is shorter than num_steps + 1");
    }
  }
  if (algorithm_ == HistoryAlgorithm::kSumOfExponentials) {
    InitExponentialModes(origin);
    return;
  }
  const size_t rows = static_cast<size_t>(num_steps) + 1;
  values_.assign(rows * static_cast<size_t>(dim), 0.0);
  for (const auto& w : kernels_) reversed_.emplace_back(w.rbegin() + (w.size() - rows), w.rend());
  if (algorithm_ == HistoryAlgorithm::kDirect) return;

  pending_.assign(kernels_.size(), std::vector<double>(rows * static_cast<size_t>(dim), 0.0));
  // One set of scratch buffers, sized for the longest level, serves every level (one level runs
  // at a time); plans are made on it, so the arrays always match the plans' alignment.
  int longest = 0;
  for (int length = block_; length <= num_steps; length *= 2) longest = length;
  if (longest > 0) {
    const size_t reals = 2 * static_cast<size_t>(longest);
    const size_t complexes = static_cast<size_t>(longest) + 1;
    scratch_ = std::make_unique<Scratch>();
    scratch_->signal = AllocReal(reals);
    scratch_->spectrum = AllocComplex(complexes);
    scratch_->product = AllocComplex(complexes);
    // Touch the buffers now: the first run should not pay for page faults.
    std::fill(scratch_->signal.get(), scratch_->signal.get() + reals, 0.0);
    std::memset(scratch_->spectrum.get(), 0, sizeof(fftw_complex) * complexes);
    std::memset(scratch_->product.get(), 0, sizeof(fftw_complex) * complexes);
  }
  for (int length = block_; length <= num_steps; length *= 2) {
    auto level = std::make_unique<Level>();
    level->length = length;
    const int size = 2 * length;
    const int bins = length + 1;
    std::lock_guard<std::mutex> lock(PlannerMutex());
    level->forward =
        fftw_plan_dft_r2c_1d(size, scratch_->signal.get(), scratch_->spectrum.get(), FFTW_ESTIMATE);
    level->backward =
        fftw_plan_dft_c2r_1d(size, scratch_->product.get(), scratch_->signal.get(), FFTW_ESTIMATE);
    FftwBuffer<double> lags = AllocReal(static_cast<size_t>(size));
    fftw_plan kernel_plan = fftw_plan_dft_r2c_1d(size, lags.get(), nullptr, FFTW_ESTIMATE);
    for (const auto& w : kernels_) {
      auto spectrum = AllocComplex(static_cast<size_t>(bins));
      for (int m = 0; m < size; ++m) {
        lags[m] = m >= 1 && m <= num_steps ? w[static_cast<size_t>(m)] : 0.0;
      }
      fftw_execute_dft_r2c(kernel_plan, lags.get(), spectrum.get());
      for (int q = 0; q < bins; ++q) {
        spectrum[q][0] /= size;
        spectrum[q][1] /= size;
      }
      level->kernel_spectra.push_back(std::move(spectrum));
    }
    fftw_destroy_plan(kernel_plan);
    levels_.push_back(std::move(level));
  }
}

// Far weight of lag m >= kSoeNearLags: int phi(s - m) sum_i c_i e^(-lambda_i s) ds
// = sum_i c_i Phi(lambda_i) e^(-lambda_i m) with Phi(x) = int phi(u) e^(-x u) du:
// (e^x - 1) / x for the box on [-1, 0], (sinh(x/2) / (x/2))^2 for the hat on [-1, 1].
void LaggedConvolution::InitExponentialModes(const KernelOrigin* origin) {
  if (origin == nullptr || origin->bases.size() != kernels_.size()) {
    throw std::invalid_argument(
        "LaggedConvolution: history 'soe' needs the kernels' origin (alpha and one basis per "
        "kernel)");
  }
  const size_t dim = static_cast<size_t>(dim_);
  recent_.assign(kSoeNearLags * dim, 0.0);
  far_.assign(kernels_.size() * dim, 0.0);
  mode_weights_.assign(kernels_.size(), {});
  if (num_steps_ < kSoeNearLags) return;  // every lag is near
  // Lag m uses g on [m - 1, m + 1]; m runs from kSoeNearLags to num_steps.
  const ExponentialSum sum =
      CaputoKernelExponentialSum(origin->alpha, kSoeNearLags - 1.0, num_steps_ + 1.0);
  for (int i = 0; i < sum.size(); ++i) {
    const double x = sum.rates[static_cast<size_t>(i)];
    const double c = sum.weights[static_cast<size_t>(i)];
    mode_decay_.push_back(std::exp(-x));
    mode_inflow_.push_back(std::exp(-x * kSoeNearLags));
    for (size_t k = 0; k < kernels_.size(); ++k) {
      double phi = 1.0;
      if (origin->bases[k] == KernelBasis::kBox) {
        phi = x > 0.0 ? std::expm1(x) / x : 1.0;
      } else {
        const double sinhc = x > 0.0 ? std::sinh(0.5 * x) / (0.5 * x) : 1.0;
        phi = sinhc * sinhc;
      }
      mode_weights_[k].push_back(c * phi);
    }
  }
  modes_.assign(mode_decay_.size() * dim, 0.0);
  // The near weights are the caller's, the far ones are rebuilt from `origin`: they must describe
  // the same kernel. Compare at the first and the last far lag.
  for (size_t k = 0; k < kernels_.size(); ++k) {
    for (const int m : {kSoeNearLags, num_steps_}) {
      double rebuilt = 0.0;
      for (size_t i = 0; i < mode_decay_.size(); ++i) {
        rebuilt += mode_weights_[k][i] * std::exp(-sum.rates[i] * m);
      }
      const double given = kernels_[k][static_cast<size_t>(m)];
      if (!(std::abs(rebuilt - given) <= 1e-9 * std::abs(given))) {
        throw std::invalid_argument(fmt::format(
            "LaggedConvolution: kernel {} has w_{} = {:.17g}, but alpha = {} and its basis give "
            "{:.17g}: the origin does not describe the kernels",
            k, m, given, origin->alpha, rebuilt));
      }
    }
  }
}

LaggedConvolution::~LaggedConvolution() = default;

void LaggedConvolution::Reset() {
  pushed_ = 0;
  for (auto& p : pending_) std::fill(p.begin(), p.end(), 0.0);
  std::fill(modes_.begin(), modes_.end(), 0.0);
  std::fill(far_.begin(), far_.end(), 0.0);
}

void LaggedConvolution::Push(const double* f) {
  if (pushed_ > num_steps_) throw std::logic_error("LaggedConvolution: pushed past num_steps");
  if (algorithm_ == HistoryAlgorithm::kSumOfExponentials) {
    const size_t dim = static_cast<size_t>(dim_);
    std::memcpy(recent_.data() + static_cast<size_t>(pushed_ % kSoeNearLags) * dim, f,
                sizeof(double) * dim);
    ++pushed_;
    if (pushed_ >= kSoeNearLags && !modes_.empty()) UpdateExponentialModes();
    return;
  }
  const size_t rows = static_cast<size_t>(num_steps_) + 1;
  for (int i = 0; i < dim_; ++i) values_[static_cast<size_t>(i) * rows + pushed_] = f[i];
  ++pushed_;
  if (algorithm_ == HistoryAlgorithm::kFast && pushed_ % block_ == 0 && pushed_ <= num_steps_) {
    PropagateBlock(pushed_);
  }
}

// E_i(n) = e^-lambda_i E_i(n-1) + e^(-lambda_i 16) f_{n-16} for n = pushed, and in the same
// sweep the far sums sum_i gamma^k_i E_i(n) of every kernel. f_{n-16} is in slot n mod 16 of
// the ring of recent values (f_{n-1} was just written to slot (n-1) mod 16).
void LaggedConvolution::UpdateExponentialModes() {
  const size_t dim = static_cast<size_t>(dim_);
  const double* inflow = recent_.data() + static_cast<size_t>(pushed_ % kSoeNearLags) * dim;
  std::fill(far_.begin(), far_.end(), 0.0);
  const int modes = num_modes();
  if (kernels_.size() == 2) {
    UpdateModesTwoKernels(modes, dim_, mode_decay_.data(), mode_inflow_.data(),
                          mode_weights_[0].data(), mode_weights_[1].data(), inflow, modes_.data(),
                          far_.data(), far_.data() + dim);
  } else {
    for (size_t k = 0; k < kernels_.size(); ++k) {
      UpdateModesOneKernel(modes, dim_, mode_decay_.data(), mode_inflow_.data(),
                           mode_weights_[k].data(), inflow, k == 0, modes_.data(),
                           far_.data() + k * dim);
    }
  }
}

void LaggedConvolution::PropagateBlock(int end) {
  const unsigned blocks = static_cast<unsigned>(end / block_);
  const int level_index = std::countr_zero(blocks);
  Level& level = *levels_[static_cast<size_t>(level_index)];
  const int length = level.length;
  const int size = 2 * length;
  const int bins = length + 1;
  const size_t rows = static_cast<size_t>(num_steps_) + 1;
  const int targets = std::min(length, num_steps_ + 1 - end);

  // One component at a time (copy, forward, products, inverses, scatter), so that its buffers
  // stay in cache: measured 10-15% faster than one FFTW call over all components.
  double* signal = scratch_->signal.get();
  fftw_complex* spectrum = scratch_->spectrum.get();
  fftw_complex* product = scratch_->product.get();
  for (int i = 0; i < dim_; ++i) {
    std::memcpy(signal, values_.data() + static_cast<size_t>(i) * rows + (end - length),
                sizeof(double) * length);
    std::fill(signal + length, signal + size, 0.0);
    fftw_execute_dft_r2c(level.forward, signal, spectrum);
    for (size_t k = 0; k < kernels_.size(); ++k) {
      const fftw_complex* w = level.kernel_spectra[k].get();
      for (int q = 0; q < bins; ++q) {
        product[q][0] = w[q][0] * spectrum[q][0] - w[q][1] * spectrum[q][1];
        product[q][1] = w[q][0] * spectrum[q][1] + w[q][1] * spectrum[q][0];
      }
      fftw_execute_dft_c2r(level.backward, product, signal);
      double* out = pending_[k].data() + static_cast<size_t>(i) * rows + end;
      for (int t = 0; t < targets; ++t) out[t] += signal[length + t];
    }
  }
}

void LaggedConvolution::History(int k, double* out) const {
  const int n = pushed_;
  if (algorithm_ == HistoryAlgorithm::kSumOfExponentials) {
    // Far sums (zero before lag 16 is reached), then the near lags 1 .. min(15, n) in order.
    const size_t dim = static_cast<size_t>(dim_);
    std::memcpy(out, far_.data() + static_cast<size_t>(k) * dim, sizeof(double) * dim);
    const std::vector<double>& w = kernels_[static_cast<size_t>(k)];
    const int near = std::min(kSoeNearLags - 1, n);
    for (int m = 1; m <= near; ++m) {
      AddScaled(dim_, w[static_cast<size_t>(m)],
                recent_.data() + static_cast<size_t>((n - m) % kSoeNearLags) * dim, out);
    }
    return;
  }
  const size_t rows = static_cast<size_t>(num_steps_) + 1;
  // reversed[q] = w_{N-q}, so w_{n-j} = reversed[N-n+j]: both operands run forward in j.
  const double* w = reversed_[static_cast<size_t>(k)].data() + (num_steps_ - n);
  const bool fast = algorithm_ == HistoryAlgorithm::kFast;
  const int first = fast ? (n / block_) * block_ : 0;
  for (int i = 0; i < dim_; ++i) {
    const double* f = values_.data() + static_cast<size_t>(i) * rows;
    // Four partial sums in a fixed order: vectorisable and the same bits on every run.
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int j = first;
    for (; j + 4 <= n; j += 4) {
      s0 += w[j] * f[j];
      s1 += w[j + 1] * f[j + 1];
      s2 += w[j + 2] * f[j + 2];
      s3 += w[j + 3] * f[j + 3];
    }
    for (; j < n; ++j) s0 += w[j] * f[j];
    const double sum = (s0 + s1) + (s2 + s3);
    out[i] = fast ? pending_[static_cast<size_t>(k)][static_cast<size_t>(i) * rows + n] + sum : sum;
  }
}

}  // namespace fotune::fde
