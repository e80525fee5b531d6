#include "sim/model/batch_simulation.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "sim/fde/lane_pece.h"
#include "sim/fde/steppers.h"
#include "sim/model/loop_kernel.h"
#include "util/cancel.h"

namespace fotune::model {

using internal::kLanePack;
using internal::LanePack;

std::string BatchRefusal(const std::vector<const ClosedLoop*>& loops,
                         const fde::FdeOptions& solver_options) {
  if (loops.empty()) return "batch: no loops to simulate";
  if (solver_options.method != fde::Method::kPece) {
    return fmt::format("solver.method: '{}' is not batched (only pece)",
                       fde::MethodName(solver_options.method));
  }
  if (solver_options.history != fde::HistoryAlgorithm::kSumOfExponentials) {
    return fmt::format("solver.history: '{}' is not batched (only soe)",
                       fde::HistoryAlgorithmName(solver_options.history));
  }
  const ClosedLoop& first = *loops.front();
  if (first.alpha() != solver_options.alpha) {
    return fmt::format(
        "batch lane 0: alpha {} differs from the solver's {} (the solver options are lane 0's; "
        "every lane runs at its own loop's alpha)",
        first.alpha(), solver_options.alpha);
  }
  for (size_t k = 0; k < loops.size(); ++k) {
    const ClosedLoop& loop = *loops[k];
    if (!loop.plant().is_builtin()) {
      return fmt::format(
          "batch lane {}: an expression plant is not batched (only the built-in "
          "Chua-Hartley plant)",
          k);
    }
    if (loop.order() != first.order() || loop.layout().rules != first.layout().rules) {
      return fmt::format("batch lane {}: order {} with {} rules differs from lane 0's {} with {}",
                         k, loop.order(), loop.layout().rules, first.order(), first.layout().rules);
    }
    if (loop.filter() != first.filter()) {
      return fmt::format("batch lane {}: filter '{}' differs from lane 0's '{}'", k,
                         FilterKindName(loop.filter()), FilterKindName(first.filter()));
    }
  }
  return "";
}

struct BatchSimulator::Workspace {
  fde::FdeOptions options;
  int dim = 0;  // of the whole batch vector
  std::unique_ptr<fde::History> history;
  std::unique_ptr<fde::Stepper> stepper;
  // Lanes of more than one alpha: the per-lane pece and history (lane_pece.h) instead.
  std::unique_ptr<fde::LanePece> lanes;
};

BatchSimulator::BatchSimulator(BatchOptions options) : options_(options) {}
BatchSimulator::~BatchSimulator() = default;

namespace {

// The per-pack data of one pass: coefficients, plant parameters, time terms and scratch.
struct Pack {
  internal::LoopCoefficients<LanePack> coefficients;
  LanePack p[4];  // the Chua-Hartley parameters
  internal::LoopScratch<LanePack> scratch;
  internal::LaneVector<LanePack> X, dX;  // aligned copies of the pack's part of the batch vector
  LanePack y_d{}, dy_d{};
  internal::LaneVector<LanePack> d;
  LanePack u{}, s1{};  // at the last evaluation
};

// The right-hand side of one pack at its X (time terms already set) with the basis' `exp`.
template <class Exp>
FOTUNE_LANE_INLINE void PackRhsWith(const Layout& L, FilterKind filter, Pack& k, const Exp& exp) {
  const LanePack* kp = k.p;
  const internal::LoopPoint<LanePack> point = internal::ComputeLoop(
      L, filter, k.coefficients, k.X.data(), k.y_d, k.dy_d, k.d.data(),
      [kp](const LanePack* x, LanePack* f) __attribute__((always_inline)) {
        // docs/model.md (46), as Plant::Nonlinearities.
        f[0] = kp[0] * (x[0] - x[0] * x[0] * x[0]);
        f[1] = kp[1] * x[0] - kp[2] * x[1];
        f[2] = -kp[3] * x[1];
      },
      exp, k.dX.data(), k.scratch);
  k.u = point.u;
  k.s1 = k.scratch.S[0];
}

// The right-hand side of one pack at its X (time terms already set): loop_kernel.h on 8-lane
// vectors, built for AVX-512, AVX2 and the baseline ISA like the history's loops (the same
// element-wise operations in every build, no FMA: the same bits on every x86-64 machine).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(FOTUNE_NO_VECTOR_CLONES)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void PackRhs(const Layout& L, FilterKind filter, bool vector_exp, Pack& k) {
  if (vector_exp) {
    PackRhsWith(
        L, filter, k,
        [](LanePack v) __attribute__((always_inline)) { return internal::LaneVectorExp(v); });
  } else {
    PackRhsWith(
        L, filter, k,
        [](LanePack v) __attribute__((always_inline)) { return internal::LaneExp(v); });
  }
}

// Whether any of v[0..size) is not finite or has |v| > bound (a NaN compares false).
bool AnyOutside(const double* v, int size, double bound) {
  bool outside = false;
  for (int i = 0; i < size; ++i) outside |= !(std::abs(v[i]) <= bound);
  return outside;
}

}  // namespace

std::vector<SimulationResult> BatchSimulator::Simulate(const std::vector<const ClosedLoop*>& loops,
                                                       const std::vector<Eigen::VectorXd>& x0,
                                                       const fde::FdeOptions& solver_options,
                                                       const SimulationOptions& options) {
  if (const std::string refusal = BatchRefusal(loops, solver_options); !refusal.empty()) {
    throw std::invalid_argument(refusal);
  }
  if (x0.size() != loops.size()) {
    throw std::invalid_argument(
        fmt::format("batch: {} initial states for {} loops", x0.size(), loops.size()));
  }
  if (options.record_trace) {
    throw std::invalid_argument("batch: records no trace (SimulationOptions::record_trace)");
  }
  if (const util::Problems problems = solver_options.Validate(); !problems.empty()) {
    throw std::invalid_argument(problems.Lines());
  }
  const auto start = std::chrono::steady_clock::now();
  const int K = static_cast<int>(loops.size());
  const int packs = (K + kLanePack - 1) / kLanePack;
  const int lanes = packs * kLanePack;
  const ClosedLoop& first = *loops.front();
  const Layout& L = first.layout();
  const int D = L.dim, n = L.n, R = L.rules;
  const int total = lanes * D;
  // Lane k >= K is a copy of its pack's first lane.
  auto source = [&](int lane) { return lane < K ? lane : lane / kLanePack * kLanePack; };

  // One alpha: the pece stepper and soe history of FdeSolver on the whole vector; several: the
  // per-lane variant, with each lane's alpha (the padding lanes' their source's).
  std::vector<double> alphas(static_cast<size_t>(lanes));
  bool one_alpha = true;
  for (int lane = 0; lane < lanes; ++lane) {
    alphas[static_cast<size_t>(lane)] = loops[static_cast<size_t>(source(lane))]->alpha();
    one_alpha = one_alpha && alphas[static_cast<size_t>(lane)] == first.alpha();
  }
  if (!workspace_ || workspace_->dim != total || !(workspace_->options == solver_options) ||
      (one_alpha ? workspace_->history == nullptr
                 : workspace_->lanes == nullptr || workspace_->lanes->alphas() != alphas)) {
    auto w = std::make_unique<Workspace>();
    w->options = solver_options;
    w->dim = total;
    const int N = solver_options.NumSteps();
    if (one_alpha) {
      fde::MethodKernels kernels =
          fde::MakeMethodKernels(solver_options.method, solver_options.alpha, N);
      w->stepper = fde::MakeStepper(solver_options.method, solver_options, kernels, total);
      w->history = fde::MakeHistory(solver_options.history, std::move(kernels.kernels), N, total,
                                    &kernels.origin);
    } else {
      w->lanes = std::make_unique<fde::LanePece>(solver_options, alphas, D);
    }
    workspace_ = std::move(w);
  }
  fde::LanePece* lane_pece = one_alpha ? nullptr : workspace_->lanes.get();

  // Initial states (each lane's loop, as model::Simulate) and the packs' coefficients.
  Eigen::VectorXd X0(total);
  std::vector<internal::LoopCoefficients<double>> lane_coefficients(static_cast<size_t>(lanes));
  for (int lane = 0; lane < lanes; ++lane) {
    const ClosedLoop& loop = *loops[static_cast<size_t>(source(lane))];
    const Eigen::VectorXd X = loop.InitialState(x0[static_cast<size_t>(source(lane))]);
    const int p = lane / kLanePack, q = lane % kLanePack;
    for (int c = 0; c < D; ++c) X0[p * kLanePack * D + c * kLanePack + q] = X[c];
    internal::FillCoefficients(loop.gains(), lane_coefficients[static_cast<size_t>(lane)]);
  }
  std::vector<Pack, internal::LaneAllocator<Pack>> pack(static_cast<size_t>(packs));
  for (int p = 0; p < packs; ++p) {
    Pack& k = pack[static_cast<size_t>(p)];
    auto gather_vector =
        [&](internal::LaneVector<double> internal::LoopCoefficients<double>::*m,
            internal::LaneVector<LanePack> internal::LoopCoefficients<LanePack>::*out) {
          const size_t size = (lane_coefficients[0].*m).size();
          (k.coefficients.*out).resize(size);
          for (size_t i = 0; i < size; ++i) {
            for (int q = 0; q < kLanePack; ++q) {
              (k.coefficients.*out)[i][q] =
                  (lane_coefficients[static_cast<size_t>(p * kLanePack + q)].*m)[i];
            }
          }
        };
    using C = internal::LoopCoefficients<double>;
    using CP = internal::LoopCoefficients<LanePack>;
    gather_vector(&C::centres, &CP::centres);
    gather_vector(&C::a, &CP::a);
    gather_vector(&C::c, &CP::c);
    gather_vector(&C::r, &CP::r);
    gather_vector(&C::zeta, &CP::zeta);
    gather_vector(&C::zeta1, &CP::zeta1);
    gather_vector(&C::zetab1, &CP::zetab1);
    gather_vector(&C::etab, &CP::etab);
    gather_vector(&C::tau_s_gain, &CP::tau_s_gain);
    gather_vector(&C::xi_gain, &CP::xi_gain);
    for (int q = 0; q < kLanePack; ++q) {
      const C& c = lane_coefficients[static_cast<size_t>(p * kLanePack + q)];
      k.coefficients.inv_width[q] = c.inv_width;
      k.coefficients.omega[q] = c.omega;
      k.coefficients.tau1_gain[q] = c.tau1_gain;
      const std::vector<double>& parameters =
          loops[static_cast<size_t>(source(p * kLanePack + q))]->plant().parameters();
      for (int j = 0; j < 4; ++j) k.p[j][q] = parameters[static_cast<size_t>(j)];
    }
    k.scratch.Resize(n, R);
    k.X.resize(static_cast<size_t>(D));
    k.dX.resize(static_cast<size_t>(D));
    k.d.resize(static_cast<size_t>(n));
  }

  // The time terms of every lane at t (each lane's own reference and disturbances).
  // Reference::FractionalDerivative's Weyl form A w^a cos(w t + p + a pi/2) with its constant
  // factors A w^a and a pi/2 computed once (the same values, so the same bits).
  double time_terms_t = NAN;
  std::vector<double> d(static_cast<size_t>(n));
  std::vector<double> weyl_factor(static_cast<size_t>(lanes)),
      weyl_shift(static_cast<size_t>(lanes));
  for (int lane = 0; lane < lanes; ++lane) {
    const ClosedLoop& loop = *loops[static_cast<size_t>(source(lane))];
    const Reference& ref = loop.reference();
    weyl_factor[static_cast<size_t>(lane)] =
        ref.amplitude * std::pow(ref.frequency_rad_s, loop.alpha());
    weyl_shift[static_cast<size_t>(lane)] = loop.alpha() * std::numbers::pi / 2.0;
  }
  // Per pack, the time terms' constants, for vector_trig: the reference's A, w, p, offset and
  // Weyl factors; per disturbance term amplitude, frequency, phase, offset. A lane whose
  // reference is Caputo or one of whose disturbance terms is an expression gets the scalar
  // values (`scalar_lane`).
  struct TimeConstants {
    LanePack a, w, p, offset, weyl_factor, weyl_shift;
    std::vector<LanePack> da, dw, dp, doffset;
    std::vector<int> scalar_lanes;
  };
  std::vector<TimeConstants> time_constants(static_cast<size_t>(packs));
  for (int lane = 0; lane < lanes; ++lane) {
    const ClosedLoop& loop = *loops[static_cast<size_t>(source(lane))];
    TimeConstants& c = time_constants[static_cast<size_t>(lane / kLanePack)];
    const int q = lane % kLanePack;
    const Reference& ref = loop.reference();
    c.a[q] = ref.amplitude;
    c.w[q] = ref.frequency_rad_s;
    c.p[q] = ref.phase_rad;
    c.offset[q] = ref.offset;
    c.weyl_factor[q] = weyl_factor[static_cast<size_t>(lane)];
    c.weyl_shift[q] = weyl_shift[static_cast<size_t>(lane)];
    c.da.resize(static_cast<size_t>(n));
    c.dw.resize(static_cast<size_t>(n));
    c.dp.resize(static_cast<size_t>(n));
    c.doffset.resize(static_cast<size_t>(n));
    bool scalar = ref.derivative != ReferenceDerivative::kWeyl;
    for (int i = 0; i < n; ++i) {
      const DisturbanceTerm& term = loop.plant().disturbances()[static_cast<size_t>(i)];
      scalar = scalar || term.is_expression();
      c.da[static_cast<size_t>(i)][q] = term.amplitude;
      c.dw[static_cast<size_t>(i)][q] = term.frequency_rad_s;
      c.dp[static_cast<size_t>(i)][q] = term.phase_rad;
      c.doffset[static_cast<size_t>(i)][q] = term.offset;
    }
    if (scalar) c.scalar_lanes.push_back(q);
  }
  // The time terms of one lane with the scalar functions (Reference::Value, the Weyl form above
  // or Reference::FractionalDerivative, Plant::Disturbances).
  auto scalar_time_terms = [&](int lane, double t) {
    const ClosedLoop& loop = *loops[static_cast<size_t>(source(lane))];
    Pack& k = pack[static_cast<size_t>(lane / kLanePack)];
    const int q = lane % kLanePack;
    const Reference& ref = loop.reference();
    k.y_d[q] = ref.Value(t);
    k.dy_d[q] = ref.derivative == ReferenceDerivative::kWeyl
                    ? weyl_factor[static_cast<size_t>(lane)] *
                          std::cos(ref.frequency_rad_s * t + ref.phase_rad +
                                   weyl_shift[static_cast<size_t>(lane)])
                    : ref.FractionalDerivative(t, loop.alpha());
    loop.plant().Disturbances(t, d.data());
    for (int i = 0; i < n; ++i) k.d[static_cast<size_t>(i)][q] = d[static_cast<size_t>(i)];
  };
  auto within = [](LanePack v) {
    for (int q = 0; q < kLanePack; ++q) {
      if (!(std::abs(v[q]) <= internal::kLaneTrigLimit)) return false;
    }
    return true;
  };
  auto time_terms_at = [&](double t) {
    if (t == time_terms_t) return;
    for (int p = 0; p < packs; ++p) {
      Pack& k = pack[static_cast<size_t>(p)];
      const TimeConstants& c = time_constants[static_cast<size_t>(p)];
      // The arguments as the scalar functions form them.
      const LanePack reference_arg = c.w * t + c.p;
      const LanePack weyl_arg = c.w * t + c.p + c.weyl_shift;
      bool vector = options_.vector_trig && within(reference_arg) && within(weyl_arg);
      for (int i = 0; i < n && vector; ++i) {
        vector = within(c.dw[static_cast<size_t>(i)] * t + c.dp[static_cast<size_t>(i)]);
      }
      if (!vector) {
        for (int q = 0; q < kLanePack; ++q) scalar_time_terms(p * kLanePack + q, t);
        continue;
      }
      LanePack sin_x, cos_x;
      internal::LaneVectorSinCos(reference_arg, &sin_x, &cos_x);
      k.y_d = c.a * cos_x + c.offset;
      internal::LaneVectorSinCos(weyl_arg, &sin_x, &cos_x);
      k.dy_d = c.weyl_factor * cos_x;
      for (int i = 0; i < n; ++i) {
        const size_t j = static_cast<size_t>(i);
        internal::LaneVectorSinCos(c.dw[j] * t + c.dp[j], &sin_x, &cos_x);
        k.d[j] = c.da[j] * sin_x + c.doffset[j];
      }
      for (const int q : c.scalar_lanes) scalar_time_terms(p * kLanePack + q, t);
    }
    time_terms_t = t;
  };
  const FilterKind filter = first.filter();
  fde::FdeSystem system;
  system.dim = total;
  system.rhs = [&](double t, const Eigen::VectorXd& X, Eigen::VectorXd& dX) {
    time_terms_at(t);
    for (int p = 0; p < packs; ++p) {
      Pack& k = pack[static_cast<size_t>(p)];
      const size_t offset = static_cast<size_t>(p) * kLanePack * D;
      std::memcpy(k.X.data(), X.data() + offset, sizeof(LanePack) * static_cast<size_t>(D));
      PackRhs(L, filter, options_.vector_exp, k);
      std::memcpy(dX.data() + offset, k.dX.data(), sizeof(LanePack) * static_cast<size_t>(D));
    }
  };

  // The loop of fde::FdeSolver::Solve, with a status per lane.
  const double h = solver_options.step_s;
  const double ha = std::pow(h, solver_options.alpha);
  const int N = solver_options.NumSteps();
  const long passes = solver_options.corrector_passes;
  std::vector<SimulationResult> results(static_cast<size_t>(K));
  std::vector<char> active(static_cast<size_t>(lanes), 1);
  for (SimulationResult& r : results) r.series.Reserve(n, static_cast<size_t>(N) + 1);
  auto at = [&](int lane, int c) {
    return static_cast<size_t>(lane / kLanePack * kLanePack * D + c * kLanePack + lane % kLanePack);
  };
  Eigen::VectorXd x(total), f0(total), f(total);
  auto observe = [&](int step, double t, const Eigen::VectorXd& X) {
    if (step % util::kCancelPollSteps == 0) util::ThrowIfCancelled(options.cancel);
    for (int lane = 0; lane < K; ++lane) {
      if (!active[static_cast<size_t>(lane)]) continue;
      const Pack& k = pack[static_cast<size_t>(lane / kLanePack)];
      const int q = lane % kLanePack;
      GridSeries& s = results[static_cast<size_t>(lane)].series;
      s.t.push_back(t);
      s.s1.push_back(k.s1[q]);
      s.u.push_back(k.u[q]);
      s.y_d.push_back(k.y_d[q]);
      for (int i = 0; i < n; ++i) {
        s.observer_error[static_cast<size_t>(i)].push_back(X[at(lane, L.x + i)] -
                                                           X[at(lane, L.xh + i)]);
      }
    }
  };
  int remaining = lanes;
  // Lane `lane` failed at step `step` (t) after `rhs_evaluations` evaluations: the summary
  // model::Simulate gives (steps and the last time are the previous step's).
  auto freeze = [&](int lane, fde::SolveStatus status, double t, std::string message, int step,
                    long rhs_evaluations) {
    active[static_cast<size_t>(lane)] = 0;
    --remaining;
    if (lane >= K) return;
    fde::SolveSummary& s = results[static_cast<size_t>(lane)].solve;
    s.status = status;
    s.failure_time_s = t;
    s.message = std::move(message);
    s.steps = step - 1;
    s.last_time_s = (step - 1) * h;
    s.rhs_evaluations = rhs_evaluations;
  };

  auto push = [&](const Eigen::VectorXd& v) {
    if (lane_pece) {
      lane_pece->Push(v.data());
    } else {
      workspace_->history->Push(v.data());
    }
  };
  if (lane_pece) {
    lane_pece->Reset();
  } else {
    workspace_->history->Reset();
    workspace_->stepper->Begin();
  }
  system.rhs(0.0, X0, f0);
  push(f0);
  observe(0, 0.0, X0);
  x = X0;
  const fde::RunInputs run{system, X0, f0, ha};
  fde::SolveSummary unused;
  const double bound = solver_options.divergence_bound;
  for (int step = 1; step <= N && remaining > 0; ++step) {
    const double t = step * h;
    if (lane_pece) {
      lane_pece->Step(run, step, t, x, unused);
    } else {
      workspace_->stepper->Step(run, step, t, *workspace_->history, x, unused);  // never fails
    }
    // The checks of fde::FdeSolver::Solve per lane, after one scan of the whole vector.
    if (AnyOutside(x.data(), total, std::min(bound, std::numeric_limits<double>::max()))) {
      for (int lane = 0; lane < lanes; ++lane) {
        if (!active[static_cast<size_t>(lane)]) continue;
        for (int c = 0; c < D; ++c) {
          const double v = x[static_cast<Eigen::Index>(at(lane, c))];
          if (!std::isfinite(v) || std::abs(v) > bound) {
            freeze(
                lane, fde::SolveStatus::kDiverged, t,
                fmt::format("diverged at t = {:.6g} s: state {} = {} (bound {:g})", t, c, v, bound),
                step, 1 + (step - 1) * (passes + 1) + passes);
            break;
          }
        }
      }
    }
    system.rhs(t, x, f);
    if (AnyOutside(f.data(), total, std::numeric_limits<double>::max())) {
      for (int lane = 0; lane < lanes; ++lane) {
        if (!active[static_cast<size_t>(lane)]) continue;
        for (int c = 0; c < D; ++c) {
          if (!std::isfinite(f[static_cast<Eigen::Index>(at(lane, c))])) {
            freeze(lane, fde::SolveStatus::kDiverged, t,
                   fmt::format("diverged at t = {:.6g} s: the right-hand side is not finite", t),
                   step, 1 + step * (passes + 1));
            break;
          }
        }
      }
    }
    // A frozen lane adds nothing more to its history: its values stay finite and ignored.
    if (remaining < lanes) {
      for (int lane = 0; lane < lanes; ++lane) {
        if (active[static_cast<size_t>(lane)]) continue;
        for (int c = 0; c < D; ++c) f[static_cast<Eigen::Index>(at(lane, c))] = 0.0;
      }
    }
    push(f);
    observe(step, t, x);
  }
  for (int lane = 0; lane < K; ++lane) {
    if (!active[static_cast<size_t>(lane)]) continue;
    fde::SolveSummary& s = results[static_cast<size_t>(lane)].solve;
    s.steps = N;
    s.last_time_s = N * h;
    s.rhs_evaluations = 1 + N * (passes + 1);
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (SimulationResult& r : results) {
    r.solve.wall_time_s = wall / K;
    internal::FinishRun(r, solver_options.final_time_s);
  }
  return results;
}

}  // namespace fotune::model
