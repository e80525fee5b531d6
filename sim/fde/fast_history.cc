#include "sim/fde/fast_history.h"

#include <fftw3.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <mutex>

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

// One binary level: convolution of L sources with lags 1..2L-1 by FFTs of size 2L, on
// component-major buffers (one row of 2L reals, or L+1 bins, per component).
struct FastHistory::Level {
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
struct FastHistory::Scratch {
  FftwBuffer<double> signal;
  FftwBuffer<fftw_complex> spectrum;
  FftwBuffer<fftw_complex> product;
};

FastHistory::FastHistory(std::vector<std::vector<double>> kernels, int num_steps, int dim)
    : DirectHistory(std::move(kernels), num_steps, dim), block_(kBaseBlock) {
  const size_t rows = static_cast<size_t>(num_steps) + 1;
  pending_.assign(this->kernels().size(),
                  std::vector<double>(rows * static_cast<size_t>(dim), 0.0));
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
    for (const auto& w : this->kernels()) {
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

FastHistory::~FastHistory() = default;

void FastHistory::Clear() {
  for (auto& p : pending_) std::fill(p.begin(), p.end(), 0.0);
}

void FastHistory::Append(int j, const double* f) {
  DirectHistory::Append(j, f);
  const int pushed = j + 1;
  if (pushed % block_ == 0 && pushed <= num_steps()) PropagateBlock(pushed);
}

void FastHistory::PropagateBlock(int end) {
  const unsigned blocks = static_cast<unsigned>(end / block_);
  const int level_index = std::countr_zero(blocks);
  Level& level = *levels_[static_cast<size_t>(level_index)];
  const int length = level.length;
  const int size = 2 * length;
  const int bins = length + 1;
  const size_t rows = static_cast<size_t>(num_steps()) + 1;
  const int targets = std::min(length, num_steps() + 1 - end);

  // One component at a time (copy, forward, products, inverses, scatter), so that its buffers
  // stay in cache: measured 10-15% faster than one FFTW call over all components.
  double* signal = scratch_->signal.get();
  fftw_complex* spectrum = scratch_->spectrum.get();
  fftw_complex* product = scratch_->product.get();
  for (int i = 0; i < dim(); ++i) {
    std::memcpy(signal, values().data() + static_cast<size_t>(i) * rows + (end - length),
                sizeof(double) * length);
    std::fill(signal + length, signal + size, 0.0);
    fftw_execute_dft_r2c(level.forward, signal, spectrum);
    for (size_t k = 0; k < pending_.size(); ++k) {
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

void FastHistory::Sum(int k, double* out) const {
  const int n = pushed();
  const size_t rows = static_cast<size_t>(num_steps()) + 1;
  const int first = (n / block_) * block_;
  const std::vector<double>& far = pending_[static_cast<size_t>(k)];
  for (int i = 0; i < dim(); ++i) {
    out[i] = far[static_cast<size_t>(i) * rows + n] + PartialSum(k, i, first);
  }
}

}  // namespace fotune::fde
