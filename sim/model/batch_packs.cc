#include "sim/model/batch_packs.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace fotune::model::internal {

namespace {

// Pack p's coefficients: lane q's LoopCoefficients<double> in lane q of every LanePack.
void GatherCoefficients(const std::vector<LoopCoefficients<double>>& lane, int p, Pack& k) {
  using C = LoopCoefficients<double>;
  using CP = LoopCoefficients<LanePack>;
  auto gather = [&](LaneVector<double> C::*m, LaneVector<LanePack> CP::*out) {
    const size_t size = (lane[0].*m).size();
    (k.coefficients.*out).resize(size);
    for (size_t i = 0; i < size; ++i) {
      for (int q = 0; q < kLanePack; ++q) {
        (k.coefficients.*out)[i][q] = (lane[static_cast<size_t>(p * kLanePack + q)].*m)[i];
      }
    }
  };
  gather(&C::centres, &CP::centres);
  gather(&C::a, &CP::a);
  gather(&C::c, &CP::c);
  gather(&C::r, &CP::r);
  gather(&C::zeta, &CP::zeta);
  gather(&C::zeta1, &CP::zeta1);
  gather(&C::zetab1, &CP::zetab1);
  gather(&C::etab, &CP::etab);
  gather(&C::tau_s_gain, &CP::tau_s_gain);
  gather(&C::xi_gain, &CP::xi_gain);
  for (int q = 0; q < kLanePack; ++q) {
    const C& c = lane[static_cast<size_t>(p * kLanePack + q)];
    k.coefficients.inv_width[q] = c.inv_width;
    k.coefficients.omega[q] = c.omega;
    k.coefficients.tau1_gain[q] = c.tau1_gain;
    k.coefficients.u_lo[q] = c.u_lo;
    k.coefficients.u_hi[q] = c.u_hi;
  }
  // One observer input per pack (the lanes of a batch come from one case).
  k.coefficients.observer_applied = lane[static_cast<size_t>(p * kLanePack)].observer_applied;
  for (int q = 1; q < kLanePack; ++q) {
    if (lane[static_cast<size_t>(p * kLanePack + q)].observer_applied !=
        k.coefficients.observer_applied) {
      throw std::invalid_argument(
          "actuator.observer_input: the loops of one batch must share the observer input");
    }
  }
}

// The right-hand side of one pack at its X (time terms already set) with the basis' `exp`.
template <class Exp>
FOTUNE_LANE_INLINE void PackRhsWith(const Layout& L, FilterKind filter, Pack& k, const Exp& exp) {
  const LanePack* kp = k.p;
  const LoopPoint<LanePack> point = ComputeLoop(
      L, filter, k.coefficients, k.X.data(), k.y_d, k.dy_d, k.d.data(),
      [kp](const LanePack* x, LanePack* f) __attribute__((always_inline)) {
        // docs/model.md (46), as Plant::Nonlinearities.
        f[0] = kp[0] * (x[0] - x[0] * x[0] * x[0]);
        f[1] = kp[1] * x[0] - kp[2] * x[1];
        f[2] = -kp[3] * x[1];
      },
      exp, k.dX.data(), k.scratch);
  k.u = point.u;
  k.u_applied = point.u_applied;
  k.s1 = k.scratch.S[0];
}

bool Within(LanePack v) {
  for (int q = 0; q < kLanePack; ++q) {
    if (!(std::abs(v[q]) <= kLaneTrigLimit)) return false;
  }
  return true;
}

}  // namespace

Packs MakePacks(const BatchLanes& lanes, const std::vector<Eigen::VectorXd>& x0,
                Eigen::VectorXd& X0) {
  const Layout& L = lanes.loop(0).layout();
  const int D = L.dim;
  X0.resize(lanes.lanes * D);
  std::vector<LoopCoefficients<double>> coefficients(static_cast<size_t>(lanes.lanes));
  for (int lane = 0; lane < lanes.lanes; ++lane) {
    const ClosedLoop& loop = lanes.loop(lane);
    const Eigen::VectorXd X = loop.InitialState(x0[static_cast<size_t>(lanes.source(lane))]);
    const int p = lane / kLanePack, q = lane % kLanePack;
    for (int c = 0; c < D; ++c) X0[p * kLanePack * D + c * kLanePack + q] = X[c];
    FillCoefficients(loop.gains(), loop.plant().actuator(),
                     coefficients[static_cast<size_t>(lane)]);
  }
  Packs packs(static_cast<size_t>(lanes.packs));
  for (int p = 0; p < lanes.packs; ++p) {
    Pack& k = packs[static_cast<size_t>(p)];
    GatherCoefficients(coefficients, p, k);
    for (int q = 0; q < kLanePack; ++q) {
      const std::vector<double>& parameters = lanes.loop(p * kLanePack + q).plant().parameters();
      for (int j = 0; j < 4; ++j) k.p[j][q] = parameters[static_cast<size_t>(j)];
    }
    k.scratch.Resize(L.n, L.rules);
    k.X.resize(static_cast<size_t>(D));
    k.dX.resize(static_cast<size_t>(D));
    k.d.resize(static_cast<size_t>(L.n));
  }
  return packs;
}

// Reference::FractionalDerivative's Weyl form A w^a cos(w t + p + a pi/2) with its constant
// factors A w^a and a pi/2 computed once (the same values, so the same bits).
TimeTerms::TimeTerms(const BatchLanes& lanes, bool vector_trig)
    : lanes_(lanes), vector_trig_(vector_trig), n_(lanes.loop(0).layout().n) {
  const size_t count = static_cast<size_t>(lanes.lanes), n = static_cast<size_t>(n_);
  d_.resize(n);
  weyl_factor_.resize(count);
  weyl_shift_.resize(count);
  constants_.resize(static_cast<size_t>(lanes.packs));
  for (int lane = 0; lane < lanes.lanes; ++lane) {
    const ClosedLoop& loop = lanes.loop(lane);
    const Reference& ref = loop.reference();
    const size_t l = static_cast<size_t>(lane);
    weyl_factor_[l] = ref.amplitude * std::pow(ref.frequency_rad_s, loop.alpha());
    weyl_shift_[l] = loop.alpha() * std::numbers::pi / 2.0;
    Constants& c = constants_[static_cast<size_t>(lane / kLanePack)];
    const int q = lane % kLanePack;
    c.a[q] = ref.amplitude;
    c.w[q] = ref.frequency_rad_s;
    c.p[q] = ref.phase_rad;
    c.offset[q] = ref.offset;
    c.weyl_factor[q] = weyl_factor_[l];
    c.weyl_shift[q] = weyl_shift_[l];
    c.da.resize(n);
    c.dw.resize(n);
    c.dp.resize(n);
    c.doffset.resize(n);
    bool scalar = ref.derivative != ReferenceDerivative::kWeyl;
    for (size_t i = 0; i < n; ++i) {
      const DisturbanceTerm& term = loop.plant().disturbances()[i];
      scalar = scalar || term.is_expression();
      c.da[i][q] = term.amplitude;
      c.dw[i][q] = term.frequency_rad_s;
      c.dp[i][q] = term.phase_rad;
      c.doffset[i][q] = term.offset;
    }
    if (scalar) c.scalar_lanes.push_back(q);
  }
}

void TimeTerms::Scalar(int lane, double t, Packs& packs) {
  const ClosedLoop& loop = lanes_.loop(lane);
  Pack& k = packs[static_cast<size_t>(lane / kLanePack)];
  const int q = lane % kLanePack;
  const Reference& ref = loop.reference();
  k.y_d[q] = ref.Value(t);
  k.dy_d[q] = ref.derivative == ReferenceDerivative::kWeyl
                  ? weyl_factor_[static_cast<size_t>(lane)] *
                        std::cos(ref.frequency_rad_s * t + ref.phase_rad +
                                 weyl_shift_[static_cast<size_t>(lane)])
                  : ref.FractionalDerivative(t, loop.alpha());
  loop.plant().Disturbances(t, d_.data());
  for (int i = 0; i < n_; ++i) k.d[static_cast<size_t>(i)][q] = d_[static_cast<size_t>(i)];
}

void TimeTerms::At(double t, Packs& packs) {
  if (t == t_) return;
  for (int p = 0; p < lanes_.packs; ++p) {
    Pack& k = packs[static_cast<size_t>(p)];
    const Constants& c = constants_[static_cast<size_t>(p)];
    // The arguments as the scalar functions form them.
    const LanePack reference_arg = c.w * t + c.p;
    const LanePack weyl_arg = c.w * t + c.p + c.weyl_shift;
    bool vector = vector_trig_ && Within(reference_arg) && Within(weyl_arg);
    for (int i = 0; i < n_ && vector; ++i) {
      vector = Within(c.dw[static_cast<size_t>(i)] * t + c.dp[static_cast<size_t>(i)]);
    }
    if (!vector) {
      for (int q = 0; q < kLanePack; ++q) Scalar(p * kLanePack + q, t, packs);
      continue;
    }
    LanePack sin_x, cos_x;
    LaneVectorSinCos(reference_arg, &sin_x, &cos_x);
    k.y_d = c.a * cos_x + c.offset;
    LaneVectorSinCos(weyl_arg, &sin_x, &cos_x);
    k.dy_d = c.weyl_factor * cos_x;
    for (int i = 0; i < n_; ++i) {
      const size_t j = static_cast<size_t>(i);
      LaneVectorSinCos(c.dw[j] * t + c.dp[j], &sin_x, &cos_x);
      k.d[j] = c.da[j] * sin_x + c.doffset[j];
    }
    for (const int q : c.scalar_lanes) Scalar(p * kLanePack + q, t, packs);
  }
  t_ = t;
}

// loop_kernel.h on 8-lane vectors, built for AVX-512, AVX2 and the baseline ISA like the
// history's loops (the same element-wise operations in every build, no FMA: the same bits on
// every x86-64 machine).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(FOTUNE_NO_VECTOR_CLONES)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void PackRhs(const Layout& L, FilterKind filter, bool vector_exp, Pack& k) {
  if (vector_exp) {
    PackRhsWith(
        L, filter, k, [](LanePack v) __attribute__((always_inline)) { return LaneVectorExp(v); });
  } else {
    PackRhsWith(
        L, filter, k, [](LanePack v) __attribute__((always_inline)) { return LaneExp(v); });
  }
}

}  // namespace fotune::model::internal
