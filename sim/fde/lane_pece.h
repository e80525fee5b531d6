// The pece method with the sum-of-exponentials history for a batch vector whose lanes have their
// own fractional order alpha: used by the batched simulation (sim/model/batch_simulation.h) when
// its loops differ in alpha. The one-alpha path (FdeSolver, PeceStepper, SoeHistory) is not
// changed by it.
//
// Layout: the vector holds `groups` groups of kLaneGroup lanes; group g has `blocks` blocks of
// kLaneGroup components, and component (g * blocks + b) * kLaneGroup + q belongs to lane
// g * kLaneGroup + q (the batch's packs: b is the state component). Every quantity alpha changes
// is kept per lane and applied as one kLaneGroup-wide vector per group: h^a, the near weights of
// both kernels (lags 1..15), a_0 and h^a a_0, the start correction at_n - a_n of every step, and
// the exponential modes of the far lags (e^-lambda, e^(-16 lambda) and the two kernels' mode
// weights, MakeSoeModes). Lanes with fewer modes than the largest count of the batch are padded
// with modes of zero decay, inflow and weights.
//
// Same bits: per component, LanePece performs the operations of PeceStepper and SoeHistory with
// its lane's alpha (FdeOptions::alpha = that alpha), in their order, so a lane's X_n are bitwise
// those of a one-at-a-time FdeSolver run. A padded mode keeps that: its value starts at +0 and
// stays +0 (0 * (+0) + 0 * f = +0 for a finite pushed f: +0 + -0 is +0), so it adds 0 * (+0) = +0
// to the lane's far sum, which started at +0 and, in round-to-nearest, is never -0 (x + y = 0
// gives +0 unless both are -0), so that adding +0 leaves it unchanged. Pushed values must be
// finite (the batch pushes zeros for a stopped lane).
//
// The loops are built for AVX-512, AVX2 and the baseline ISA like SoeHistory's (element-wise
// operations, no FMA: the same bits on every x86-64 machine).
//
// Thread safety: an instance holds per-run scratch; one thread at a time.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <new>
#include <vector>

#include "sim/fde/step_loop.h"

namespace fotune::fde {

inline constexpr int kLaneGroup = 8;

class LanePece final : public StepEngine {
 public:
  // `options` as FdeSolver's (validated; method pece, history soe, no component_alpha;
  // options.alpha is not used),
  // `alphas` one per lane (groups * kLaneGroup entries, each in (0, 1]), `blocks` >= 1 blocks per
  // group. Throws std::invalid_argument otherwise.
  LanePece(const FdeOptions& options, std::vector<double> alphas, int blocks);
  ~LanePece();

  int dim() const { return dim_; }
  const std::vector<double>& alphas() const { return alphas_; }
  // The largest number of exponential modes of a lane (the padded count).
  int num_modes() const { return modes_; }

  // Forgets every pushed value (as History::Reset).
  void Begin() override;
  // Appends f_j, j = the number pushed so far (dim() finite values); at most NumSteps() + 1.
  void Push(const double* f) override;
  // X_n at t = n h from X_{n-1} in `x`, as PeceStepper::Step with each lane's alpha: the
  // rectangle predictor, then corrector_passes trapezoidal corrections through system.rhs.
  // Each lane has its own h^a. Counts the evaluations in `summary`; never
  // fails (nullopt).
  std::optional<std::string> Step(const RunInputs& run, int n, double t, Eigen::VectorXd& x,
                                  SolveSummary& summary) override;

 private:
  // Writes kernel k's C^k_n (n = pushed values) into out.
  void Sum(int k, double* out) const;
  void UpdateModes(int n);

  int dim_ = 0, groups_ = 0, blocks_ = 0, num_steps_ = 0, passes_ = 0, modes_ = 0;
  int pushed_ = 0;
  std::vector<double> alphas_;
  // 64-byte aligned storage (whole kLaneGroup blocks never straddle a cache line).
  template <class T>
  struct Aligned {
    using value_type = T;
    Aligned() = default;
    template <class U>
    Aligned(const Aligned<U>&) {}
    T* allocate(size_t n) {
      return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64)));
    }
    void deallocate(T* p, size_t) { ::operator delete(p, std::align_val_t(64)); }
    template <class U>
    bool operator==(const Aligned<U>&) const {
      return true;
    }
  };
  using Values = std::vector<double, Aligned<double>>;
  // Per group, kLaneGroup values each: ha_, hab_ (h^a a_0); near_[k] 16 per group (lags 0..15);
  // mode_coefficients_ per group and mode four blocks: e^-lambda, e^(-16 lambda), gamma^0,
  // gamma^1 (zero for a lane's padded modes).
  Values ha_, hab_, near_[2], mode_coefficients_;
  // Per lane, the index into start_ of its alpha's at_m - a_m (m = 0..N).
  std::vector<int> start_of_lane_;
  std::vector<std::vector<double>> start_;
  Values recent_, modes_values_, far_;
  Eigen::VectorXd base_, hist_, f_;
  Values start_block_;  // per group, at_n - a_n at the current step
};

}  // namespace fotune::fde
