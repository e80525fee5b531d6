// The reference history: C^k_n = sum_{j<n} w^k_{n-j} f_j evaluated in full at every request,
// O(n dim) per kernel and step, O(N^2) over a run (history.h).
//
// Thread safety: as History.
#pragma once

#include <vector>

#include "sim/fde/history.h"

namespace fotune::fde {

class DirectHistory : public History {
 public:
  // Arguments as History's constructor.
  DirectHistory(std::vector<std::vector<double>> kernels, int num_steps, int dim);

  void Sum(int k, double* out) const override;
  HistoryAlgorithm algorithm() const override { return HistoryAlgorithm::kDirect; }

 protected:
  void Append(int j, const double* f) override;
  void Clear() override {}

  // sum_{j = first}^{n-1} w^k_{n-j} f_j of one component, n = pushed(), in four partial sums of
  // a fixed order (vectorisable, the same bits on every run).
  double PartialSum(int k, int component, int first) const {
    const int n = pushed();
    const int num_steps = this->num_steps();
    const size_t rows = static_cast<size_t>(num_steps) + 1;
    // reversed[q] = w_{N-q}, so w_{n-j} = reversed[N-n+j]: both operands run forward in j.
    const double* w = reversed_[static_cast<size_t>(k)].data() + (num_steps - n);
    const double* f = values_.data() + static_cast<size_t>(component) * rows;
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int j = first;
    for (; j + 4 <= n; j += 4) {
      s0 += w[j] * f[j];
      s1 += w[j + 1] * f[j + 1];
      s2 += w[j + 2] * f[j + 2];
      s3 += w[j + 3] * f[j + 3];
    }
    for (; j < n; ++j) s0 += w[j] * f[j];
    return (s0 + s1) + (s2 + s3);
  }

  // f_j of component i is values()[i * (num_steps + 1) + j].
  const std::vector<double>& values() const { return values_; }

 private:
  std::vector<double> values_;                 // dim x (num_steps+1), component-major
  std::vector<std::vector<double>> reversed_;  // kernels reversed over lags 0..num_steps
};

}  // namespace fotune::fde
