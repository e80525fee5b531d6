// The closed loop's right-hand side as one template over the value type of a lane: `double` for
// one loop (ClosedLoop::Compute) or LanePack, kLanePack loops in the lanes of a GCC vector
// (batch_simulation.h). Both instantiations perform the same IEEE operations in the same order
// per lane (element-wise vector arithmetic; exp, sqrt and fabs lane by lane with the scalar
// functions), so a lane's values are bitwise those of the scalar path given the same inputs.
// Internal to sim/model: docs/model.md's equations are documented in closed_loop.h/.cc.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>
#include <vector>

#include "sim/model/closed_loop.h"

namespace fotune::model::internal {

inline constexpr int kLanePack = 8;
// kLanePack loops' values of one quantity (GCC/Clang vector extension; aligned to its size, so
// arrays of it live in LaneVector).
typedef double LanePack __attribute__((vector_size(kLanePack * sizeof(double))));

// std::allocator with 64-byte alignment (LanePack's; harmless for double).
template <class T>
struct LaneAllocator {
  using value_type = T;
  LaneAllocator() = default;
  template <class U>
  LaneAllocator(const LaneAllocator<U>&) {}
  T* allocate(size_t count) {
    return static_cast<T*>(::operator new(count * sizeof(T), std::align_val_t(64)));
  }
  void deallocate(T* p, size_t) { ::operator delete(p, std::align_val_t(64)); }
  template <class U>
  bool operator==(const LaneAllocator<U>&) const {
    return true;
  }
};
template <class V>
using LaneVector = std::vector<V, LaneAllocator<V>>;

// Everything below is inlined into its caller, so that each ISA build of a caller (target_clones)
// holds its own copy: the vectors never cross a call between code built for different ISAs (their
// calling conventions differ: GCC's -Wpsabi).
#define FOTUNE_LANE_INLINE inline __attribute__((always_inline))

FOTUNE_LANE_INLINE double LaneExp(double v) { return std::exp(v); }
FOTUNE_LANE_INLINE double LaneSqrt(double v) { return std::sqrt(v); }
FOTUNE_LANE_INLINE double LaneAbs(double v) { return std::abs(v); }
FOTUNE_LANE_INLINE double LaneMax(double a, double b) { return std::max(a, b); }
FOTUNE_LANE_INLINE LanePack LaneExp(LanePack v) {
  LanePack r;
  for (int l = 0; l < kLanePack; ++l) r[l] = std::exp(v[l]);
  return r;
}
FOTUNE_LANE_INLINE LanePack LaneSqrt(LanePack v) {
  LanePack r;
  for (int l = 0; l < kLanePack; ++l) r[l] = std::sqrt(v[l]);
  return r;
}
FOTUNE_LANE_INLINE LanePack LaneAbs(LanePack v) {
  LanePack r;
  for (int l = 0; l < kLanePack; ++l) r[l] = std::abs(v[l]);
  return r;
}
// e^v lane by lane in vector arithmetic (BatchOptions::vector_exp): v = k ln2 + r with
// k = round(v / ln2) and |r| <= ln2/2 (Cody-Waite, fdlibm's two-part ln2), e^r by its Taylor
// polynomial of degree 12 (truncation below 2e-16 relative) in Horner form, times 2^k built in
// the exponent bits. Within a few ulp of std::exp (tests/tuning/batch_test.cc measures the
// metrics it moves); below -708 it gives 0 (std::exp: subnormals down to -745), above 709 +inf;
// NaN stays NaN. Plain multiplies and adds (no FMA): the same bits in every ISA build.
FOTUNE_LANE_INLINE LanePack LaneVectorExp(LanePack v) {
  typedef long long LaneInt __attribute__((vector_size(kLanePack * sizeof(long long))));
  const LanePack zero = LanePack{} + 0.0;
  const LanePack low = zero - 708.0, high = zero + 709.0;
  LanePack x = v < low ? low : v;
  x = x > high ? high : x;
  x = x == x ? x : zero;  // NaN: computed as 0 (no NaN reaches the integer conversion) ...
  const double magic = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to an integer
  const LanePack k = (x * 1.4426950408889634 + magic) - magic;
  const LanePack r = (x - k * 6.93147180369123816490e-01) - k * 1.90821492927058770002e-10;
  LanePack p = zero + 1.0 / 479001600.0;  // 1/12!
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  const LaneInt bits = (__builtin_convertvector(k, LaneInt) + 1023) << 52;
  LanePack scale;
  std::memcpy(&scale, &bits, sizeof scale);
  LanePack out = p * scale;
  out = v < low ? zero : out;
  out = v > high ? zero + INFINITY : out;
  out = v == v ? out : v;  // ... and given back as NaN
  return out;
}

// sin x and cos x lane by lane in vector arithmetic (BatchOptions::vector_trig), for |x| <=
// kLaneTrigLimit: x = k pi/2 + r with k = round(2x/pi) and r by Cody-Waite reduction with
// fdlibm's pi/2 in three parts (exact products for |k| < 2^20), fdlibm's kernel polynomials of
// sin and cos on [-pi/4, pi/4], and the quadrant k mod 4. Within a few ulp of std::sin and
// std::cos (absolutely within 1e-16 near their zeros). Plain multiplies and adds (no FMA): the
// same bits in every ISA build. NaN stays NaN; the caller handles |x| > kLaneTrigLimit.
inline constexpr double kLaneTrigLimit = 1e5;
FOTUNE_LANE_INLINE void LaneVectorSinCos(LanePack x, LanePack* sin_x, LanePack* cos_x) {
  typedef long long LaneInt __attribute__((vector_size(kLanePack * sizeof(long long))));
  const double magic = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to an integer
  const LanePack k = (x * 6.36619772367581382433e-01 + magic) - magic;
  const LanePack r = ((x - k * 1.57079632673412561417e+00) - k * 6.07710050630396597660e-11) -
                     k * 2.02226624879595063154e-21;
  const LanePack z = r * r;
  const LanePack s =
      r + (r * z) *
              (-1.66666666666666324348e-01 +
               z * (8.33333333332248946124e-03 +
                    z * (-1.98412698298579493134e-04 +
                         z * (2.75573137070700676789e-06 + z * (-2.50507602534068634195e-08 +
                                                                z * 1.58969099521155010221e-10)))));
  const LanePack c =
      (1.0 - 0.5 * z) +
      (z * z) *
          (4.16666666666666019037e-02 +
           z * (-1.38888888888741095749e-03 +
                z * (2.48015872894767294178e-05 +
                     z * (-2.75573143513906633035e-07 +
                          z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11)))));
  const LaneInt q = __builtin_convertvector(k, LaneInt) & 3;
  const LanePack minus_s = -s, minus_c = -c;
  *sin_x = q == 0 ? s : (q == 1 ? c : (q == 2 ? minus_s : minus_c));
  *cos_x = q == 0 ? c : (q == 1 ? minus_s : (q == 2 ? minus_c : s));
}

// std::max(a, b) lane by lane: (a < b) ? b : a.
FOTUNE_LANE_INLINE LanePack LaneMax(LanePack a, LanePack b) { return a < b ? b : a; }

// The gains as Compute reads them, with the quotients it multiplies by computed once per gain
// set (ClosedLoop::SetDerivedGains: the same divisions).
template <class V>
struct LoopCoefficients {
  LaneVector<V> centres;                    // R
  V inv_width{};                            // 1 / fuzzy.width
  LaneVector<V> a, c, r;                    // n
  LaneVector<V> zeta, zeta1, zetab1;        // n - 1
  LaneVector<V> etab, tau_s_gain, xi_gain;  // n
  V omega{}, tau1_gain{};
  // The actuator (actuator.h): u_a = clamp(u, u_lo, u_hi), -inf/+inf without saturation; whether
  // the observers (11) and (28) see u_a instead of u.
  V u_lo{}, u_hi{};
  bool observer_applied = false;
};

// The coefficients of one gain set and actuator (closed_loop.cc).
void FillCoefficients(const GainSet& gains, const Actuator& actuator,
                      LoopCoefficients<double>& out);

// Scratch for one evaluation (sized by Resize).
template <class V>
struct LoopScratch {
  LaneVector<V> psi;   // n x R, row-major
  LaneVector<V> logw;  // R
  LaneVector<V> f, fh, Dh, S, tau, vt, dtheta;
  void Resize(int n, int R) {
    psi.resize(static_cast<size_t>(n * R));
    logw.resize(static_cast<size_t>(R));
    for (auto* v : {&f, &fh, &Dh, &S, &tau}) v->resize(static_cast<size_t>(n));
    for (auto* v : {&vt, &dtheta}) v->resize(static_cast<size_t>(n - 1));
  }
};

// What ComputeLoop yields besides dX.
template <class V>
struct LoopPoint {
  V u{}, ey{}, u_applied{};  // the commanded u = tau_n and the applied clamp(u, u_lo, u_hi)
};

// clamp(u, lo, hi) lane by lane (the actuator, actuator.h): NaN stays NaN, and infinite bounds give
// u bit for bit.
template <class V>
FOTUNE_LANE_INLINE V LaneClamp(V u, V lo, V hi) {
  const V low = u < lo ? lo : u;
  return low > hi ? hi : low;
}

// The signals and (dX not null) the right-hand side at X, given the time terms y_d, D^a y_d and
// d (n values) at t. `nonlinearities(x, f)` writes the plant's f_i(x). docs/model.md 3's order.
// `exp` is the exponential of the fuzzy basis (LaneExp: std::exp in every lane).
template <class V, class Nonlinearities, class Exp>
FOTUNE_LANE_INLINE LoopPoint<V> ComputeLoop(const Layout& L, FilterKind filter_kind,
                                            const LoopCoefficients<V>& g, const V* X, V y_d, V dy_d,
                                            const V* d, const Nonlinearities& nonlinearities,
                                            const Exp& exp, V* dX, LoopScratch<V>& s) {
  const int n = L.n, R = L.rules;
  const V* x = X + L.x;
  const V* xh = X + L.xh;
  const V* phi = X + L.phi;
  const V* xi = X + L.xi;
  const V* theta = X + L.theta;
  const V* Mh = X + L.Mh;
  V* psi = s.psi.data();
  V* logw = s.logw.data();

  // docs/model.md (9): psi_i(xh_1..xh_i), normalised products of Gaussian memberships, in log form.
  const V inv_width = g.inv_width;
  for (int l = 0; l < R; ++l) logw[l] = V{} + 0.0;
  for (int i = 0; i < n; ++i) {
    V top = V{} - INFINITY;
    for (int l = 0; l < R; ++l) {
      const V z = xh[i] - g.centres[static_cast<size_t>(l)];
      logw[l] -= z * z * inv_width;
      top = LaneMax(top, logw[l]);
    }
    V sum = V{} + 0.0;
    for (int l = 0; l < R; ++l) {
      const V w = exp(logw[l] - top);
      psi[i * R + l] = w;
      sum += w;
    }
    V dot = V{} + 0.0;
    for (int l = 0; l < R; ++l) {
      psi[i * R + l] /= sum;  // (9)
      dot += xi[i * R + l] * psi[i * R + l];
    }
    s.fh[i] = dot / g.a[i];
    // docs/model.md (28): the disturbance estimate Dh_i = phi_i + a_i xh_i.
    s.Dh[i] = phi[i] + g.a[i] * xh[i];  // (28)
  }

  // docs/model.md (22): the error surfaces, then (24) the virtual controls with the filter.
  const V y = x[0];
  const V ey = y - xh[0];
  s.S[0] = y - y_d;                                           // (22)
  for (int i = 1; i < n; ++i) s.S[i] = xh[i] - theta[i - 1];  // (22)
  // docs/model.md (20)/(25): the filter rate D^a theta_i = -vt_i/zeta_i [- S_i - Mh_i^2 vt_i /
  // sqrt(Mh_i^2 vt_i^2 + omega^2) when nonlinear, docs/model.md 3.5].
  auto filter = [&](int i) {
    const V v = s.vt[i];
    V rate = -v / g.zeta[i];
    if (filter_kind == FilterKind::kNonlinear) {
      const V m2 = Mh[i] * Mh[i];
      rate -= s.S[i] + m2 * v / LaneSqrt(m2 * v * v + g.omega * g.omega);  // (20)/(39)
    }
    return rate;
  };
  // docs/model.md (24): tau_1 = -c_1 S_1 - fh_1 - Dh_1 + D^a y_d - tau1_gain S_1.
  s.tau[0] = -g.c[0] * s.S[0] - s.fh[0] - s.Dh[0] + dy_d - g.tau1_gain * s.S[0];  // (24)
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      // docs/model.md (24): tau_i = -c_i S_i - r_i ey - S_{i-1} - fh_i - Dh_i - b_i4/(2 a_i^2) S_i
      // + D^a theta_{i-1}.
      s.tau[i] = -g.c[i] * s.S[i] - g.r[i] * ey - s.S[i - 1] - s.fh[i] - s.Dh[i] -
                 g.tau_s_gain[i] * s.S[i] + s.dtheta[i - 1];  // (24)
    }
    if (i < n - 1) {
      s.vt[i] = theta[i] - s.tau[i];  // docs/model.md (22)
      s.dtheta[i] = filter(i);
    }
  }
  const V u = s.tau[n - 1];  // docs/model.md (24): u = tau_n
  // docs/model.md 3.7: the plant receives the applied input; the observers see u or u_a.
  const V u_applied = LaneClamp(u, g.u_lo, g.u_hi);
  const V u_observed = g.observer_applied ? u_applied : u;

  if (dX != nullptr) {
    // docs/model.md (8) and 3.6: the right-hand sides.
    nonlinearities(x, s.f.data());
    for (int i = 0; i < n; ++i) {
      const V next_x = i + 1 < n ? x[i + 1] : u_applied;
      const V next_xh = i + 1 < n ? xh[i + 1] : u_observed;
      dX[L.x + i] = next_x + s.f[i] + d[i];                                     // (8)
      dX[L.xh + i] = next_xh + s.fh[i] + s.Dh[i] + g.r[i] * ey;                 // (11)
      dX[L.phi + i] = -g.a[i] * (next_xh + s.fh[i] + phi[i] + g.a[i] * xh[i]);  // (28)
      const V gain = g.xi_gain[i] * s.S[i];
      for (int l = 0; l < R; ++l) {
        dX[L.xi + i * R + l] = gain * psi[i * R + l] - g.etab[i] * xi[i * R + l];  // (26)
      }
    }
    for (int i = 0; i < n - 1; ++i) {
      dX[L.theta + i] = s.dtheta[i];                                       // (20)/(25)
      dX[L.Mh + i] = g.zeta1[i] * LaneAbs(s.vt[i]) - g.zetab1[i] * Mh[i];  // (21)
    }
  }
  return {u, ey, u_applied};
}

}  // namespace fotune::model::internal
