// The memory term of product-integration rules: lagged convolutions computed as the data arrive.
//
// For K kernels w^k (k = 0..K-1) and a sequence of vectors f_0, f_1, ... in R^dim that becomes
// known one step at a time, a History delivers
//
//   C^k_n = sum_{j=0}^{n-1} w^k_{n-j} f_j,      n = 1 .. num_steps,
//
// as soon as f_0 .. f_{n-1} have been pushed. Three algorithms, chosen by name ("direct",
// "fast", "soe") through one table (HistoryAlgorithms()) and built by MakeHistory:
//
//  - "direct" (DirectHistory, direct_history.h): the O(N^2) sum, evaluated at each request.
//    The reference.
//  - "fast" (FastHistory, fast_history.h): nested FFT blocks, O(N log^2 N); differs from
//    "direct" by FFT rounding only (about 1e-15 relative).
//  - "soe" (SoeHistory, soe_history.h): the far lags from a sum of exponentials of the Caputo
//    kernel, O(N); every far weight within 3e-12 relative of the exact one. Needs to know where
//    the kernels come from (KernelOrigin).
//
// Thread safety: an instance is used by one thread at a time; distinct instances may live in
// distinct threads (FFTW planning is serialised internally).
#pragma once

#include <memory>
#include <span>
#include <string>
#include <vector>

namespace fotune::fde {

enum class HistoryAlgorithm { kDirect, kFast, kSumOfExponentials };

class History;
struct KernelOrigin;

// One row of the table of history algorithms.
struct HistoryAlgorithmInfo {
  const char* name;  // as written in the case file's solver.history and --history
  HistoryAlgorithm algorithm;
  // Builds the history (arguments as MakeHistory's).
  std::unique_ptr<History> (*make)(std::vector<std::vector<double>> kernels, int num_steps, int dim,
                                   const KernelOrigin* origin);
};

// The table, in the order its names are listed in messages and help texts: fast, direct, soe.
std::span<const HistoryAlgorithmInfo> HistoryAlgorithms();
// The names of the table, in its order.
std::vector<std::string> HistoryAlgorithmNames();
// A name of the table; throws std::invalid_argument listing the valid names otherwise.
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

class History {
 public:
  virtual ~History();
  History(const History&) = delete;
  History& operator=(const History&) = delete;

  // Forgets every pushed value; plans and kernel transforms are kept for the next run.
  void Reset();

  // Appends f_j (dim values), j = number of values pushed so far; at most num_steps + 1.
  // Throws std::logic_error past that.
  void Push(const double* f);

  // Writes C^k_n for n = pushed() (1 <= n <= num_steps) into out[0..dim).
  virtual void Sum(int k, double* out) const = 0;

  virtual HistoryAlgorithm algorithm() const = 0;
  int pushed() const { return pushed_; }
  int num_steps() const { return num_steps_; }
  int dim() const { return dim_; }
  int num_kernels() const { return static_cast<int>(kernels_.size()); }

 protected:
  // kernels[k][m] is w^k_m for lags m = 0 .. num_steps (entry 0 is never used); each kernel must
  // have at least num_steps + 1 entries. Throws std::invalid_argument otherwise, or when
  // num_steps < 1 or dim < 1.
  History(std::vector<std::vector<double>> kernels, int num_steps, int dim);

  // Stores f_j, j = pushed() (the count is raised after the call).
  virtual void Append(int j, const double* f) = 0;
  // Clears what the algorithm accumulated (pushed() is already 0).
  virtual void Clear() = 0;

  const std::vector<std::vector<double>>& kernels() const { return kernels_; }

 private:
  std::vector<std::vector<double>> kernels_;
  int num_steps_;
  int dim_;
  int pushed_ = 0;
};

// The history of the given algorithm over `kernels` (see History's constructor). "soe" needs
// `origin` (alpha and one basis per kernel) and uses the given weights for the near lags only;
// the others ignore it. Throws std::invalid_argument on bad arguments.
std::unique_ptr<History> MakeHistory(HistoryAlgorithm algorithm,
                                     std::vector<std::vector<double>> kernels, int num_steps,
                                     int dim, const KernelOrigin* origin = nullptr);

}  // namespace fotune::fde
