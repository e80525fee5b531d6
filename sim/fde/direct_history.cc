#include "sim/fde/direct_history.h"

namespace fotune::fde {

DirectHistory::DirectHistory(std::vector<std::vector<double>> kernels, int num_steps, int dim)
    : History(std::move(kernels), num_steps, dim) {
  const size_t rows = static_cast<size_t>(num_steps) + 1;
  values_.assign(rows * static_cast<size_t>(dim), 0.0);
  for (const auto& w : this->kernels()) {
    reversed_.emplace_back(w.rbegin() + (w.size() - rows), w.rend());
  }
}

void DirectHistory::Append(int j, const double* f) {
  const size_t rows = static_cast<size_t>(num_steps()) + 1;
  for (int i = 0; i < dim(); ++i) values_[static_cast<size_t>(i) * rows + j] = f[i];
}

void DirectHistory::Sum(int k, double* out) const {
  for (int i = 0; i < dim(); ++i) out[i] = PartialSum(k, i, 0);
}

}  // namespace fotune::fde
