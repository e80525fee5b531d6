#include "sim/fde/lane_pece.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <stdexcept>

#include "sim/fde/soe_history.h"
#include "sim/fde/steppers.h"

namespace fotune::fde {

namespace {

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(FOTUNE_NO_VECTOR_CLONES)
#define FOTUNE_LANE_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define FOTUNE_LANE_CLONES
#endif

constexpr int kNear = kSoeNearLags;
typedef double Block __attribute__((vector_size(kLaneGroup * sizeof(double))));

#define FOTUNE_LOAD(block, pointer) std::memcpy(&(block), (pointer), sizeof(Block))
#define FOTUNE_STORE(pointer, block) std::memcpy((pointer), &(block), sizeof(Block))

// `NB` consecutive blocks of one group from c0: E_i = d_i E_i + w_i inflow, far^k += gamma^k_i E_i,
// the coefficient blocks (kLaneGroup values: the group's lanes) loaded once for the NB blocks.
template <int NB>
inline __attribute__((always_inline)) void LaneModesOf(size_t c0, size_t stride, int modes,
                                                       const double* coefficients,
                                                       const double* __restrict inflow,
                                                       double* __restrict e,
                                                       double* __restrict far0,
                                                       double* __restrict far1) {
  Block in[NB], a0[NB], a1[NB];
  for (int j = 0; j < NB; ++j) {
    FOTUNE_LOAD(in[j], inflow + c0 + j * kLaneGroup);
    a0[j] = Block{};
    a1[j] = Block{};
  }
  double* ec = e + c0;
  const double* k = coefficients;
  for (int i = 0; i < modes; ++i, ec += stride, k += 4 * kLaneGroup) {
    Block d, w, q0, q1;
    FOTUNE_LOAD(d, k);
    FOTUNE_LOAD(w, k + kLaneGroup);
    FOTUNE_LOAD(q0, k + 2 * kLaneGroup);
    FOTUNE_LOAD(q1, k + 3 * kLaneGroup);
    for (int j = 0; j < NB; ++j) {
      Block v;
      FOTUNE_LOAD(v, ec + j * kLaneGroup);
      v = d * v + w * in[j];
      FOTUNE_STORE(ec + j * kLaneGroup, v);
      a0[j] += q0 * v;
      a1[j] += q1 * v;
    }
  }
  for (int j = 0; j < NB; ++j) {
    FOTUNE_STORE(far0 + c0 + j * kLaneGroup, a0[j]);
    FOTUNE_STORE(far1 + c0 + j * kLaneGroup, a1[j]);
  }
}

// SoeHistory's UpdateModesTwoKernels with per-group coefficients: group g's blocks use the
// coefficient blocks at coefficients + (g * modes + i) * 4 * kLaneGroup: e^-lambda_i,
// e^(-16 lambda_i), gamma^0_i, gamma^1_i (kLaneGroup values each). Four blocks at a time where
// there are four.
FOTUNE_LANE_CLONES
void LaneUpdateModes(int groups, int blocks, int modes, const double* coefficients,
                     const double* __restrict inflow, double* __restrict e, double* __restrict far0,
                     double* __restrict far1) {
  const size_t stride = static_cast<size_t>(groups) * blocks * kLaneGroup;
  for (int g = 0; g < groups; ++g) {
    const double* kg = coefficients + static_cast<size_t>(g) * modes * 4 * kLaneGroup;
    const size_t first = static_cast<size_t>(g) * blocks * kLaneGroup;
    int b = 0;
    for (; b + 4 <= blocks; b += 4) {
      LaneModesOf<4>(first + static_cast<size_t>(b) * kLaneGroup, stride, modes, kg, inflow, e,
                     far0, far1);
    }
    for (; b < blocks; ++b) {
      LaneModesOf<1>(first + static_cast<size_t>(b) * kLaneGroup, stride, modes, kg, inflow, e,
                     far0, far1);
    }
  }
}

// SoeHistory's NearSum with per-group weights w[(g * kNear + m) * kLaneGroup ..].
FOTUNE_LANE_CLONES
void LaneNearSum(int groups, int blocks, int n, int near, const double* w,
                 const double* __restrict far, const double* __restrict recent,
                 double* __restrict out) {
  const size_t stride = static_cast<size_t>(groups) * blocks * kLaneGroup;
  for (int g = 0; g < groups; ++g) {
    const double* wg = w + static_cast<size_t>(g) * kNear * kLaneGroup;
    const size_t first = static_cast<size_t>(g) * blocks * kLaneGroup;
    int b = 0;
    for (; b + 4 <= blocks; b += 4) {
      const size_t c0 = first + static_cast<size_t>(b) * kLaneGroup;
      Block a, bb, c, d;
      FOTUNE_LOAD(a, far + c0);
      FOTUNE_LOAD(bb, far + c0 + kLaneGroup);
      FOTUNE_LOAD(c, far + c0 + 2 * kLaneGroup);
      FOTUNE_LOAD(d, far + c0 + 3 * kLaneGroup);
      for (int m = 1; m <= near; ++m) {
        const double* f = recent + static_cast<size_t>((n - m) % kNear) * stride + c0;
        Block wm, fa, fb, fc, fd;
        FOTUNE_LOAD(wm, wg + m * kLaneGroup);
        FOTUNE_LOAD(fa, f);
        FOTUNE_LOAD(fb, f + kLaneGroup);
        FOTUNE_LOAD(fc, f + 2 * kLaneGroup);
        FOTUNE_LOAD(fd, f + 3 * kLaneGroup);
        a += wm * fa;
        bb += wm * fb;
        c += wm * fc;
        d += wm * fd;
      }
      FOTUNE_STORE(out + c0, a);
      FOTUNE_STORE(out + c0 + kLaneGroup, bb);
      FOTUNE_STORE(out + c0 + 2 * kLaneGroup, c);
      FOTUNE_STORE(out + c0 + 3 * kLaneGroup, d);
    }
    for (; b < blocks; ++b) {
      const size_t c0 = first + static_cast<size_t>(b) * kLaneGroup;
      Block a;
      FOTUNE_LOAD(a, far + c0);
      for (int m = 1; m <= near; ++m) {
        Block wm, f;
        FOTUNE_LOAD(wm, wg + m * kLaneGroup);
        FOTUNE_LOAD(f, recent + static_cast<size_t>((n - m) % kNear) * stride + c0);
        a += wm * f;
      }
      FOTUNE_STORE(out + c0, a);
    }
  }
}

// out = x0 + s * (hist + c * f0) (c null: x0 + s * hist), per group's s and c.
FOTUNE_LANE_CLONES
void LaneAffine(int groups, int blocks, const double* s, const double* c, const double* x0,
                const double* hist, const double* f0, double* out) {
  for (int g = 0; g < groups; ++g) {
    Block sg, cg;
    FOTUNE_LOAD(sg, s + static_cast<size_t>(g) * kLaneGroup);
    if (c != nullptr) FOTUNE_LOAD(cg, c + static_cast<size_t>(g) * kLaneGroup);
    for (int b = 0; b < blocks; ++b) {
      const size_t c0 = (static_cast<size_t>(g) * blocks + b) * kLaneGroup;
      Block x, h, f;
      FOTUNE_LOAD(x, x0 + c0);
      FOTUNE_LOAD(h, hist + c0);
      if (c != nullptr) {
        FOTUNE_LOAD(f, f0 + c0);
        h = h + cg * f;
      }
      x = x + sg * h;
      FOTUNE_STORE(out + c0, x);
    }
  }
}

#undef FOTUNE_LOAD
#undef FOTUNE_STORE

}  // namespace

LanePece::LanePece(const FdeOptions& options, std::vector<double> alphas, int blocks)
    : alphas_(std::move(alphas)) {
  if (const util::Problems problems = options.Validate(); !problems.empty()) {
    throw std::invalid_argument(problems.Lines());
  }
  if (options.method != Method::kPece || options.history != HistoryAlgorithm::kSumOfExponentials) {
    throw std::invalid_argument("LanePece: needs solver.method 'pece' and solver.history 'soe'");
  }
  if (!options.component_alpha.empty()) {
    throw std::invalid_argument("LanePece: a lane has one order (component_alpha must be empty)");
  }
  if (alphas_.empty() || alphas_.size() % kLaneGroup != 0 || blocks < 1) {
    throw std::invalid_argument(
        fmt::format("LanePece: {} alphas for groups of {} lanes, {} blocks per group",
                    alphas_.size(), kLaneGroup, blocks));
  }
  for (size_t l = 0; l < alphas_.size(); ++l) {
    if (!(alphas_[l] > 0.0 && alphas_[l] <= 1.0)) {
      throw std::invalid_argument(
          fmt::format("alpha: lane {} has {}, outside the allowed range (0, 1]", l, alphas_[l]));
    }
  }
  groups_ = static_cast<int>(alphas_.size()) / kLaneGroup;
  blocks_ = blocks;
  dim_ = groups_ * blocks_ * kLaneGroup;
  num_steps_ = options.NumSteps();
  passes_ = options.corrector_passes;
  const double h = options.step_s;

  // Per distinct alpha, the values FdeSolver builds (MakeMethodKernels, MakeSoeModes, h^a).
  struct OfAlpha {
    MethodKernels kernels;
    SoeModes modes;
    double ha = 0.0;
    int start = 0;
  };
  std::map<double, OfAlpha> of_alpha;
  for (const double a : alphas_) {
    if (of_alpha.count(a)) continue;
    OfAlpha& o = of_alpha[a];
    o.kernels = MakeMethodKernels(Method::kPece, a, num_steps_);
    o.modes = MakeSoeModes(o.kernels.origin, num_steps_);
    o.ha = std::pow(h, a);
    o.start = static_cast<int>(start_.size());
    start_.push_back(o.kernels.start_correction);
    modes_ = std::max(modes_, static_cast<int>(o.modes.decay.size()));
  }
  const size_t G = static_cast<size_t>(groups_), Q = kLaneGroup;
  const size_t M = static_cast<size_t>(modes_);
  ha_.assign(G * Q, 0.0);
  hab_.assign(G * Q, 0.0);
  for (auto& v : near_) v.assign(G * kNear * Q, 0.0);
  mode_coefficients_.assign(G * M * 4 * Q, 0.0);
  start_of_lane_.resize(alphas_.size());
  for (size_t l = 0; l < alphas_.size(); ++l) {
    const OfAlpha& o = of_alpha.at(alphas_[l]);
    const size_t g = l / Q, q = l % Q;
    ha_[g * Q + q] = o.ha;
    hab_[g * Q + q] = o.ha * o.kernels.a0;  // as ComponentWeights: h^a * a0
    const int kernel_of[2] = {o.kernels.rectangle, o.kernels.trapezoid};
    for (int k = 0; k < 2; ++k) {
      const std::vector<double>& w = o.kernels.kernels[static_cast<size_t>(kernel_of[k])];
      for (int m = 0; m < kNear && m < static_cast<int>(w.size()); ++m) {
        near_[k][(g * kNear + static_cast<size_t>(m)) * Q + q] = w[static_cast<size_t>(m)];
      }
      const std::vector<double>& gamma = o.modes.weights[static_cast<size_t>(kernel_of[k])];
      for (size_t i = 0; i < gamma.size(); ++i) {
        mode_coefficients_[((g * M + i) * 4 + 2 + static_cast<size_t>(k)) * Q + q] = gamma[i];
      }
    }
    for (size_t i = 0; i < o.modes.decay.size(); ++i) {
      mode_coefficients_[((g * M + i) * 4 + 0) * Q + q] = o.modes.decay[i];
      mode_coefficients_[((g * M + i) * 4 + 1) * Q + q] = o.modes.inflow[i];
    }
    start_of_lane_[l] = o.start;
  }
  const size_t D = static_cast<size_t>(dim_);
  recent_.assign(kNear * D, 0.0);
  modes_values_.assign(M * D, 0.0);
  far_.assign(2 * D, 0.0);
  start_block_.assign(G * Q, 0.0);
  base_.resize(dim_);
  hist_.resize(dim_);
  f_.resize(dim_);
}

LanePece::~LanePece() = default;

void LanePece::Begin() {
  pushed_ = 0;
  std::fill(recent_.begin(), recent_.end(), 0.0);
  std::fill(modes_values_.begin(), modes_values_.end(), 0.0);
  std::fill(far_.begin(), far_.end(), 0.0);
}

void LanePece::Push(const double* f) {
  if (pushed_ > num_steps_) throw std::logic_error("LanePece: pushed past num_steps");
  const int j = pushed_++;
  std::memcpy(recent_.data() + static_cast<size_t>(j % kNear) * dim_, f,
              sizeof(double) * static_cast<size_t>(dim_));
  const int n = j + 1;
  if (n >= kNear && modes_ > 0) UpdateModes(n);
}

void LanePece::UpdateModes(int n) {
  const double* inflow = recent_.data() + static_cast<size_t>(n % kNear) * dim_;
  // Kernel 0 is the rectangle's, 1 the trapezoid's (MakeMethodKernels' order for pece).
  LaneUpdateModes(groups_, blocks_, modes_, mode_coefficients_.data(), inflow, modes_values_.data(),
                  far_.data(), far_.data() + dim_);
}

void LanePece::Sum(int k, double* out) const {
  const int near = std::min(kNear - 1, pushed_);
  LaneNearSum(groups_, blocks_, pushed_, near, near_[k].data(),
              far_.data() + static_cast<size_t>(k) * dim_, recent_.data(), out);
}

std::optional<std::string> LanePece::Step(const RunInputs& run, int n, double t, Eigen::VectorXd& x,
                                          SolveSummary& summary) {
  // PeceStepper::Step: base = X0 + h^a (C^trap_n + (at_n - a_n) f_0), X = X0 + h^a C^rect_n,
  // then X = base + (h^a a_0) F(t, X) corrector_passes times.
  Sum(1, hist_.data());
  for (size_t l = 0; l < start_of_lane_.size(); ++l) {
    start_block_[l] = start_[static_cast<size_t>(start_of_lane_[l])][static_cast<size_t>(n)];
  }
  LaneAffine(groups_, blocks_, ha_.data(), start_block_.data(), run.x0.data(), hist_.data(),
             run.f0.data(), base_.data());
  Sum(0, hist_.data());
  LaneAffine(groups_, blocks_, ha_.data(), nullptr, run.x0.data(), hist_.data(), nullptr, x.data());
  for (int pass = 0; pass < passes_; ++pass) {
    run.system.rhs(t, x, f_);
    ++summary.rhs_evaluations;
    LaneAffine(groups_, blocks_, hab_.data(), nullptr, base_.data(), f_.data(), nullptr, x.data());
  }
  return std::nullopt;
}

}  // namespace fotune::fde
