// ComputeMetrics (sim/model/metrics.cc) on series whose values are known in closed form: the
// time-weighted itae and itse, and the control-effort and settling metrics (tv_u, max_abs_du_dt,
// overshoot, max_abs_s1_after, settling_time_s) on a step, a ramp and constants. Then the metric
// table against docs/model.md. For the time-weighted metrics: The code applies the trapezoidal rule
// on the grid it is given: sum_k (t_k - t_{k-1}) (g(t_{k-1}) + g(t_k)) / 2 with g = t |S_1| (itae)
// and g = t S_1^2 (itse).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "sim/model/simulation.h"

namespace fotune::model {
namespace {

// S_1 = error(t) on the grid t_k = grid(k), k = 0..N; u = 0, no observer blocks.
GridSeries Series(int N, const std::function<double(int)>& grid,
                  const std::function<double(double)>& error) {
  GridSeries s;
  for (int k = 0; k <= N; ++k) {
    const double t = grid(k);
    s.t.push_back(t);
    s.s1.push_back(error(t));
    s.u.push_back(0.0);
  }
  return s;
}

// Constant S_1 = e: t |e| and t e^2 are linear, so the rule is exact on any grid:
// itae = |e| T^2 / 2, itse = e^2 T^2 / 2.
TEST(Metrics, ItaeAndItseOfAConstantErrorOnAnyGrid) {
  const double T = 2.0, e = -0.7;
  const int N = 200;
  const auto uniform = [&](int k) { return T * k / N; };
  const auto graded = [&](int k) { return T * (double(k) / N) * (double(k) / N); };
  for (const auto& grid :
       {std::function<double(int)>(uniform), std::function<double(int)>(graded)}) {
    const Metrics m = ComputeMetrics(Series(N, grid, [&](double) { return e; }), T);
    EXPECT_NEAR(m.itae, std::abs(e) * T * T / 2.0, 1e-13);
    EXPECT_NEAR(m.itse, e * e * T * T / 2.0, 1e-13);
    EXPECT_NEAR(m.iae, std::abs(e) * T, 1e-13);
    EXPECT_NEAR(m.ise, e * e * T, 1e-13);
  }
}

// S_1 = b t on t_k = k h, T = N h. The trapezoidal sums (not the integrals) are
//   itae: |b| sum_k h/2 (t_{k-1}^2 + t_k^2) = |b| (T^3/3 + T h^2 / 6),
//   itse: b^2 sum_k h/2 (t_{k-1}^3 + t_k^3) = b^2 (T^4/4 + T^2 h^2 / 4)   (sum k^3 = (N(N+1)/2)^2),
// so the h^2 terms tell the trapezoidal rule from the exact integral and from other rules.
TEST(Metrics, ItaeAndItseOfALinearErrorAreTheTrapezoidalSums) {
  const double T = 2.0, b = -1.5;
  const int N = 40;
  const double h = T / N;
  const Metrics m =
      ComputeMetrics(Series(
                         N, [&](int k) { return k * h; }, [&](double t) { return b * t; }),
                     T);
  const double itae = std::abs(b) * (T * T * T / 3.0 + T * h * h / 6.0);
  const double itse = b * b * (T * T * T * T / 4.0 + T * T * h * h / 4.0);
  EXPECT_NEAR(m.itae, itae, 1e-12);
  EXPECT_NEAR(m.itse, itse, 1e-12);
  // The h^2 terms are far above the tolerance: the exact integrals would fail.
  ASSERT_GT(std::abs(b) * T * h * h / 6.0, 1e-5);
  ASSERT_GT(b * b * T * T * h * h / 4.0, 1e-5);
}

// A grid of exact binary fractions (h = 1/8) on [0, 10], with y_d, S_1 and u given as functions.
GridSeries Signals(const std::function<double(double)>& y_d, const std::function<double(double)>& y,
                   const std::function<double(double)>& u) {
  GridSeries s;
  for (int k = 0; k <= 80; ++k) {
    const double t = k / 8.0;
    s.t.push_back(t);
    s.y_d.push_back(y_d(t));
    s.s1.push_back(y(t) - y_d(t));
    s.u.push_back(u(t));
  }
  return s;
}

// A step response: y_d = 1; y = 0 before t = 1, 1.25 on [1, 3), 1.03125 after; u steps from 0
// to 2 at t = 1. Overshoot 0.25, |S_1| = 1, 0.25, 0.03125: inside the 0.05 band from t = 3 on.
TEST(Metrics, StepResponseOvershootSettlingAndControlJump) {
  const GridSeries s = Signals([](double) { return 1.0; },
                               [](double t) { return t < 1   ? 0.0
                                                     : t < 3 ? 1.25
                                                             : 1.03125; },
                               [](double t) { return t < 1 ? 0.0 : 2.0; });
  MetricOptions o;
  o.settle_band = 0.05;
  o.settle_time_s = 2.0;
  const Metrics m = ComputeMetrics(s, 10.0, o);
  EXPECT_EQ(m.overshoot, 0.25);
  EXPECT_EQ(m.settling_time_s, 3.0);
  EXPECT_EQ(m.max_abs_s1_after, 0.25);  // t in [2, 3) is still at 0.25
  EXPECT_EQ(m.tv_u, 2.0);               // one jump of 2
  EXPECT_EQ(m.max_abs_du_dt, 16.0);     // 2 / h
  o.settle_time_s = 3.0;
  EXPECT_EQ(ComputeMetrics(s, 10.0, o).max_abs_s1_after, 0.03125);
  o.settle_band = 0.01;  // never inside: the settling time is the horizon
  EXPECT_EQ(ComputeMetrics(s, 10.0, o).settling_time_s, 10.0);
  o.settle_band = 1.0;  // inside from the first point
  EXPECT_EQ(ComputeMetrics(s, 10.0, o).settling_time_s, 0.0);
}

// Ramps: u = 3 t - 5 (tv = 3 T, slope 3), S_1 = (10 - t) / 8 falling into the band 0.25 at t = 8
// exactly; y below y_d throughout, so no overshoot.
TEST(Metrics, RampControlAndErrorSettleWhereTheRampEntersTheBand) {
  const GridSeries s =
      Signals([](double) { return 2.0; }, [](double t) { return 2.0 + (10 - t) / 8; },
              [](double t) { return 3 * t - 5; });
  MetricOptions o;
  o.settle_band = 0.25;
  o.settle_time_s = 6.0;
  const Metrics m = ComputeMetrics(s, 10.0, o);
  EXPECT_EQ(m.tv_u, 30.0);
  EXPECT_EQ(m.max_abs_du_dt, 3.0);
  EXPECT_EQ(m.settling_time_s, 8.0);
  EXPECT_EQ(m.max_abs_s1_after, 0.5);  // (10 - 6) / 8
  // y exceeds y_d's peak 2 by (10 - 0) / 8 at t = 0: relative overshoot 1.25 / 2.
  EXPECT_EQ(m.overshoot, 0.625);
  // A falling y: below y_d from the start on, no overshoot.
  const GridSeries below = Signals([](double) { return 2.0; }, [](double t) { return 2.0 - t / 8; },
                                   [](double) { return 0.0; });
  EXPECT_EQ(ComputeMetrics(below, 10.0, o).overshoot, 0.0);
}

// Constants: no variation of u; a constant error inside or outside the band; y_d = 0 (or not
// given) makes the overshoot the absolute excess max(0, max y).
TEST(Metrics, ConstantsHaveNoVariationAndSettleAtOnceOrNever) {
  const GridSeries inside =
      Signals([](double) { return 0.0; }, [](double) { return 0.04; }, [](double) { return -7.0; });
  const Metrics m = ComputeMetrics(inside, 10.0);  // defaults: band 0.05, settle time 5 s
  EXPECT_EQ(m.tv_u, 0.0);
  EXPECT_EQ(m.max_abs_du_dt, 0.0);
  EXPECT_EQ(m.settling_time_s, 0.0);
  EXPECT_EQ(m.max_abs_s1_after, 0.04);
  EXPECT_EQ(m.overshoot, 0.04);
  GridSeries outside =
      Signals([](double) { return 0.0; }, [](double) { return -0.5; }, [](double) { return 1.0; });
  outside.y_d.clear();  // read as y_d = 0
  const Metrics n = ComputeMetrics(outside, 10.0);
  EXPECT_EQ(n.settling_time_s, 10.0);
  EXPECT_EQ(n.overshoot, 0.0);  // y = -0.5 never above 0
  EXPECT_EQ(n.max_abs_s1_after, 0.5);
}

// y = 1.1 y_d with y_d = -3 cos t on the grid: y's peak exceeds y_d's (near t = pi, cos(25/8) =
// -0.99986) by 0.3 * 0.99986, relative to max |y_d| = 3.
TEST(Metrics, OvershootOfAPeriodicReferenceIsRelativeToItsPeak) {
  const GridSeries s =
      Signals([](double t) { return -3 * std::cos(t); },
              [](double t) { return -3.3 * std::cos(t); }, [](double) { return 0.0; });
  EXPECT_NEAR(ComputeMetrics(s, 10.0).overshoot, 0.1, 1e-3);  // peaks near t = pi
  EXPECT_GT(ComputeMetrics(s, 10.0).overshoot, 0.0999);
}

TEST(Metrics, BadOptionsAndSeriesAreRefused) {
  GridSeries s =
      Signals([](double) { return 0.0; }, [](double) { return 0.0; }, [](double) { return 0.0; });
  MetricOptions o;
  o.settle_band = 0.0;
  EXPECT_NE(o.Validate().Lines().find("settle_band: 0 must be finite and > 0"), std::string::npos);
  EXPECT_THROW(ComputeMetrics(s, 10.0, o), std::invalid_argument);
  o = MetricOptions{};
  o.settle_time_s = -1.0;
  EXPECT_NE(o.Validate().Lines().find("settle_time_s: -1 must be finite and >= 0"),
            std::string::npos);
  EXPECT_TRUE(MetricOptions{}.Validate().empty());
  s.y_d.pop_back();
  EXPECT_THROW(ComputeMetrics(s, 10.0), std::invalid_argument);
}

// docs/model.md lists the metric table: one row "| `name` | meaning | unit |" per metric.
TEST(Metrics, EveryMetricOfTheTableIsDocumented) {
  const char* root = std::getenv("FOTUNE_SOURCE_DIR");
  ASSERT_NE(root, nullptr);
  std::ifstream in(std::string(root) + "/docs/model.md");
  ASSERT_TRUE(in.good());
  std::stringstream text;
  text << in.rdbuf();
  for (const MetricInfo& m : MetricTable()) {
    const std::string row = fmt::format("| `{}` | {} | {} |", m.name, m.meaning, m.unit);
    EXPECT_NE(text.str().find(row), std::string::npos) << "docs/model.md lacks the row\n" << row;
  }
}

}  // namespace
}  // namespace fotune::model
