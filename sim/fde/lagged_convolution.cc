#include "sim/fde/lagged_convolution.h"

#include <fftw3.h>
#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <complex>
#include <cstring>
#include <mutex>
#include <stdexcept>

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

}  // namespace

HistoryAlgorithm HistoryAlgorithmFromName(const std::string& name) {
  if (name == "direct") return HistoryAlgorithm::kDirect;
  if (name == "fast") return HistoryAlgorithm::kFast;
  throw std::invalid_argument(
      fmt::format("history: unknown algorithm '{}' (valid: fast, direct)", name));
}

const char* HistoryAlgorithmName(HistoryAlgorithm algorithm) {
  return algorithm == HistoryAlgorithm::kDirect ? "direct" : "fast";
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
                                     int dim)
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

LaggedConvolution::~LaggedConvolution() = default;

void LaggedConvolution::Reset() {
  pushed_ = 0;
  for (auto& p : pending_) std::fill(p.begin(), p.end(), 0.0);
}

void LaggedConvolution::Push(const double* f) {
  if (pushed_ > num_steps_) throw std::logic_error("LaggedConvolution: pushed past num_steps");
  const size_t rows = static_cast<size_t>(num_steps_) + 1;
  for (int i = 0; i < dim_; ++i) values_[static_cast<size_t>(i) * rows + pushed_] = f[i];
  ++pushed_;
  if (algorithm_ == HistoryAlgorithm::kFast && pushed_ % block_ == 0 && pushed_ <= num_steps_) {
    PropagateBlock(pushed_);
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
