#include "sim/model/closed_loop.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "sim/model/simulation.h"

namespace fotune::model {
namespace {

std::vector<DisturbanceTerm> PaperDisturbances() {
  return {{1.0, 1.0, 0.0, 0.0, ""}, {1.0, 0.5, 0.0, 0.0, ""}, {1.0, 2.0, 0.0, 0.0, ""}};
}

GainSet OrderTwoGains() {
  GainSet g;
  g.c = {1.5, 2.5};
  g.a = {1.2, 0.8};
  g.r = {7.0, 11.0};
  g.zeta = {0.1};
  g.zeta1 = {0.7};
  g.zetab1 = {1.3};
  g.eta = {0.5, 0.25};
  g.etab = {0.9, 1.1};
  g.b01 = 3.0;
  g.b02 = 0.5;
  g.b1 = {4.0, 5.0};
  g.b2 = {0.2, 0.3};
  g.b3 = {0.1, 0.15};
  g.b4 = {2.0, 3.0};
  g.b15 = 1.5;
  g.b16 = 2.5;
  g.omega = 0.2;
  g.fuzzy.centres = {-1.0, 0.5, 2.0};
  g.fuzzy.width = 3.0;
  return g;
}

Plant OrderTwoPlant() {
  return Plant::FromExpressions({"-x1 + 0.5*sin(x1)", "x1*x2 - x2^3"},
                                {{0.3, 1.5, 0.2, 0.0, ""}, {1.0, 0.0, 0.0, 0.0, "0.1*cos(3*t)"}});
}

// docs/model.md section 3 written out a second time, in the product-ratio form of the fuzzy basis
// and plain loops, independent of the model's code.
Eigen::VectorXd ReferenceRhs(const Plant& plant, const GainSet& g, const Reference& ref,
                             double alpha, bool nonlinear, double t, const Eigen::VectorXd& X) {
  const int n = plant.order();
  const int R = static_cast<int>(g.fuzzy.centres.size());
  auto at = [&](int offset, int i) { return X[offset + i]; };
  const int ox = 0, oxh = n, ophi = 2 * n, oxi = 3 * n, oth = 3 * n + n * R, oM = oth + n - 1;
  std::vector<std::vector<double>> psi(n, std::vector<double>(R));
  std::vector<double> fh(n), Dh(n), S(n), tau(n), vt(n - 1), dth(n - 1);
  for (int i = 0; i < n; ++i) {
    double total = 0;
    for (int l = 0; l < R; ++l) {
      double prod = 1;
      for (int h = 0; h <= i; ++h) {
        const double z = at(oxh, h) - g.fuzzy.centres[l];
        prod *= std::exp(-z * z / g.fuzzy.width);
      }
      psi[i][l] = prod;
      total += prod;
    }
    double dot = 0;
    for (int l = 0; l < R; ++l) {
      psi[i][l] /= total;
      dot += at(oxi, i * R + l) * psi[i][l];
    }
    fh[i] = dot / g.a[i];
    Dh[i] = at(ophi, i) + g.a[i] * at(oxh, i);
  }
  const double y = at(ox, 0), ey = y - at(oxh, 0);
  S[0] = y - ref.Value(t);
  for (int i = 1; i < n; ++i) S[i] = at(oxh, i) - at(oth, i - 1);
  tau[0] = -g.c[0] * S[0] - fh[0] - Dh[0] + ref.FractionalDerivative(t, alpha) -
           (1 / (2 * g.b1[0]) + (g.b4[0] + g.b15 + g.b16 * (1 + g.a[0])) / 2) * S[0];
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      tau[i] = -g.c[i] * S[i] - g.r[i] * ey - S[i - 1] - fh[i] - Dh[i] -
               g.b4[i] / (2 * g.a[i] * g.a[i]) * S[i] + dth[i - 1];
    }
    if (i < n - 1) {
      vt[i] = at(oth, i) - tau[i];
      const double M = at(oM, i);
      dth[i] = -vt[i] / g.zeta[i];
      if (nonlinear) {
        dth[i] += -S[i] - M * M * vt[i] / std::sqrt(M * M * vt[i] * vt[i] + g.omega * g.omega);
      }
    }
  }
  const double u = tau[n - 1];
  std::vector<double> f(n), d(n);
  plant.Nonlinearities(X.data(), f.data());
  plant.Disturbances(t, d.data());
  Eigen::VectorXd dX(X.size());
  for (int i = 0; i < n; ++i) {
    dX[ox + i] = (i + 1 < n ? at(ox, i + 1) : u) + f[i] + d[i];
    const double next = i + 1 < n ? at(oxh, i + 1) : u;
    dX[oxh + i] = next + fh[i] + Dh[i] + g.r[i] * ey;
    dX[ophi + i] = -g.a[i] * (next + fh[i] + at(ophi, i) + g.a[i] * at(oxh, i));
    for (int l = 0; l < R; ++l) {
      dX[oxi + i * R + l] = g.eta[i] / g.a[i] * S[i] * psi[i][l] - g.etab[i] * at(oxi, i * R + l);
    }
  }
  for (int i = 0; i < n - 1; ++i) {
    dX[oth + i] = dth[i];
    dX[oM + i] = g.zeta1[i] * std::abs(vt[i]) - g.zetab1[i] * at(oM, i);
  }
  return dX;
}

Eigen::VectorXd RandomState(int dim, std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::VectorXd X(dim);
  for (int k = 0; k < dim; ++k) X[k] = u(rng);
  return X;
}

struct RhsCase {
  std::string name;
  Plant plant;
  GainSet gains;
};

TEST(ClosedLoop, LayoutOfThePaperCaseHas28States) {
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  EXPECT_EQ(loop.dim(), 28);
  EXPECT_EQ(loop.layout().xi, 9);
  EXPECT_EQ(loop.layout().theta, 24);
  EXPECT_EQ(loop.layout().Mh, 26);
}

TEST(ClosedLoop, RhsMatchesModelTermByTerm) {
  std::mt19937 rng(7);
  const std::vector<RhsCase> cases = {
      {"n=3 chua", Plant::ChuaHartley(PaperDisturbances()), PaperGains()},
      {"n=2 expression", OrderTwoPlant(), OrderTwoGains()}};
  Reference ref;
  ref.amplitude = 0.8;
  ref.frequency_rad_s = 1.7;
  ref.phase_rad = 0.3;
  ref.offset = 0.1;
  for (const auto& c : cases) {
    for (bool nonlinear : {true, false}) {
      const ClosedLoop loop(c.plant, c.gains, ref, 0.9,
                            nonlinear ? FilterKind::kNonlinear : FilterKind::kLinear);
      Eigen::VectorXd dX(loop.dim());
      for (int trial = 0; trial < 50; ++trial) {
        const double t = 0.37 * trial;
        const Eigen::VectorXd X = RandomState(loop.dim(), rng, trial < 25 ? 2.0 : 6.0);
        loop.Rhs(t, X, dX);
        const Eigen::VectorXd expected = ReferenceRhs(c.plant, c.gains, ref, 0.9, nonlinear, t, X);
        for (int k = 0; k < loop.dim(); ++k) {
          EXPECT_NEAR(dX[k], expected[k], 1e-12 * (1.0 + std::abs(expected[k])))
              << c.name << (nonlinear ? " nonlinear" : " linear") << " component " << k;
        }
      }
    }
  }
}

// Evaluate reuses the last rhs evaluation when asked about the same point; the signals must be
// those of a fresh evaluation, bit for bit, and a different point must not hit.
TEST(ClosedLoop, EvaluateAfterRhsAtTheSamePointEqualsAFreshEvaluation) {
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  Eigen::VectorXd X = loop.InitialState(Eigen::Vector3d(0.8, -2, 1));
  for (int i = 0; i < X.size(); ++i) X[i] += 0.01 * std::sin(1.0 + i);
  Eigen::VectorXd Y = X;
  Y[5] += 1e-3;
  auto same = [](const Signals& a, const Signals& b) {
    return a.t == b.t && a.y_d == b.y_d && a.dy_d == b.dy_d && a.u == b.u && a.ey == b.ey &&
           a.S == b.S && a.tau == b.tau && a.vt == b.vt && a.dtheta == b.dtheta && a.Dh == b.Dh &&
           a.fh == b.fh && a.d == b.d && a.xi_norm == b.xi_norm;
  };
  Signals fresh_x, fresh_y;
  ClosedLoop(loop).Evaluate(0.7, X, fresh_x);
  ClosedLoop(loop).Evaluate(0.7, Y, fresh_y);
  ASSERT_FALSE(same(fresh_x, fresh_y));

  const ClosedLoop cached(loop);
  Eigen::VectorXd dX(X.size());
  Signals s;
  cached.Rhs(0.7, X, dX);
  cached.Evaluate(0.7, X, s);  // same point: reused
  EXPECT_TRUE(same(s, fresh_x));
  cached.Rhs(0.7, X, dX);
  cached.Evaluate(0.7, Y, s);  // other state
  EXPECT_TRUE(same(s, fresh_y));
  cached.Rhs(0.7, Y, dX);
  cached.Evaluate(0.8, Y, s);  // other time
  Signals later;
  ClosedLoop(loop).Evaluate(0.8, Y, later);
  EXPECT_TRUE(same(s, later));
}

TEST(ClosedLoop, DisturbanceEstimateIsFractionalIntegralOfOutputError) {
  // (11) and (28) give D^a Dh_i = D^a phi_i + a_i D^a xh_i = a_i r_i (y - xh_1) exactly.
  std::mt19937 rng(11);
  for (const auto& [plant, gains] :
       {std::pair{Plant::ChuaHartley(PaperDisturbances()), PaperGains()},
        std::pair{OrderTwoPlant(), OrderTwoGains()}}) {
    const ClosedLoop loop(plant, gains, Reference{}, 0.98, FilterKind::kNonlinear);
    const Layout& L = loop.layout();
    Eigen::VectorXd dX(loop.dim());
    for (int trial = 0; trial < 100; ++trial) {
      const Eigen::VectorXd X = RandomState(loop.dim(), rng, 3.0);
      loop.Rhs(0.1 * trial, X, dX);
      const double ey = X[L.x] - X[L.xh];
      for (int i = 0; i < L.n; ++i) {
        const double lhs = dX[L.phi + i] + gains.a[i] * dX[L.xh + i];
        const double rhs = gains.a[i] * gains.r[i] * ey;
        EXPECT_NEAR(lhs, rhs, 1e-12 * (1 + std::abs(dX[L.xh + i]) * gains.a[i]));
      }
    }
  }
}

TEST(ClosedLoop, FuzzyBasisIsAPartitionOfUnityWithoutUnderflow) {
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  const Layout& L = loop.layout();
  Eigen::VectorXd X = Eigen::VectorXd::Zero(loop.dim());
  // Far from every centre the products underflow to 0 in the plain ratio; the model stays finite.
  X[L.xh] = 60.0;
  X[L.xh + 1] = -75.0;
  X[L.xh + 2] = 90.0;
  for (int k = 0; k < 5; ++k) X[L.xi + k] = 1.0;  // xi_1 = (1,...,1): fh_1 = sum psi / a_1
  Signals s;
  loop.Evaluate(0.0, X, s);
  EXPECT_NEAR(s.fh[0], 1.0 / PaperGains().a[0], 1e-14);
  Eigen::VectorXd dX(loop.dim());
  loop.Rhs(0.0, X, dX);
  EXPECT_TRUE(dX.allFinite());
}

TEST(ClosedLoop, InitialFilterStateEqualsVirtualControls) {
  // docs/model.md 5's sanity values from an independent implementation: theta(0) = (2.16696,
  // -18.9952).
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  const Eigen::VectorXd X0 = loop.InitialState(Eigen::Vector3d(0.8, -2.0, 1.0));
  EXPECT_NEAR(X0[loop.layout().theta], 2.16696, 5e-6);
  EXPECT_NEAR(X0[loop.layout().theta + 1], -18.9952, 5e-5);
  Signals s;
  loop.Evaluate(0.0, X0, s);
  EXPECT_NEAR(s.vt[0], 0.0, 1e-14);
  EXPECT_NEAR(s.vt[1], 0.0, 1e-13);
  EXPECT_NEAR(std::abs(s.u), 84.03, 0.01);
}

TEST(ClosedLoop, ExpressionPlantReproducesBuiltInChuaHartley) {
  const Plant builtin = Plant::ChuaHartley(PaperDisturbances());
  const Plant expr = Plant::FromExpressions(
      {"10/7*(x1 - x1^3)", "10*x1 - x2", "-100/7*x2"},
      {{1, 0, 0, 0, "sin(t)"}, {1, 0, 0, 0, "sin(0.5*t)"}, {1, 0, 0, 0, "sin(2*t)"}});
  fde::FdeOptions o;
  o.alpha = 0.98;
  o.final_time_s = 5.0;
  o.step_s = 1e-3;
  SimulationOptions so;
  so.sample_dt_s = 0.01;
  const auto a =
      Simulate(ClosedLoop(builtin, PaperGains(), Reference{}, 0.98, FilterKind::kNonlinear),
               Eigen::Vector3d(0.8, -2, 1), o, so);
  const auto b = Simulate(ClosedLoop(expr, PaperGains(), Reference{}, 0.98, FilterKind::kNonlinear),
                          Eigen::Vector3d(0.8, -2, 1), o, so);
  ASSERT_EQ(a.trace.size(), b.trace.size());
  double worst = 0, scale = 0;
  for (size_t k = 0; k < a.trace.size(); ++k) {
    for (size_t c = 0; c < a.trace[k].size(); ++c) {
      worst = std::max(worst, std::abs(a.trace[k][c] - b.trace[k][c]));
      scale = std::max(scale, std::abs(a.trace[k][c]));
    }
  }
  EXPECT_LE(worst, 1e-10 * scale) << "worst difference " << worst;
}

TEST(ClosedLoop, PlantExpressionsAreCheckedForStrictFeedback) {
  try {
    Plant::FromExpressions({"x1 + x2", "x1"}, {{}, {}});
    FAIL() << "x2 in f_1 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("case.plant.f[0]: uses x2"), std::string::npos)
        << e.what();
  }
  try {
    Plant::FromExpressions({"x1", "x1 + y"}, {{}, {}});
    FAIL() << "unknown variable accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("case.plant.f[1]"), std::string::npos) << e.what();
  }
  try {
    Plant::FromExpressions({"x1", "x1 *"}, {{}, {}});
    FAIL() << "syntax error accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("case.plant.f[1]: cannot parse"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(Plant::FromExpressions({"x1", "x2"}, {{}, {1, 0, 0, 0, "x1*t"}}),
               std::invalid_argument);
}

fde::FdeOptions PaperSolver(double T, double h, const std::string& history = "fast") {
  fde::FdeOptions o;
  o.alpha = 0.98;
  o.final_time_s = T;
  o.step_s = h;
  o.history = fde::HistoryAlgorithmFromName(history);
  return o;
}

// The paper's case over 4 s with `history` against `direct`: every trace column within
// `relative` of its largest value (at least 1e-3), and the ISE likewise.
void ExpectTraceAgreesWithDirect(const std::string& history, double relative) {
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  SimulationOptions so;
  so.sample_dt_s = 0.01;
  const auto other =
      Simulate(loop, Eigen::Vector3d(0.8, -2, 1), PaperSolver(4.0, 1e-3, history), so);
  const auto direct =
      Simulate(loop, Eigen::Vector3d(0.8, -2, 1), PaperSolver(4.0, 1e-3, "direct"), so);
  ASSERT_EQ(other.trace.size(), direct.trace.size());
  for (size_t c = 1; c < other.trace_columns.size(); ++c) {
    double worst = 0, scale = 0;
    for (size_t k = 0; k < other.trace.size(); ++k) {
      worst = std::max(worst, std::abs(other.trace[k][c] - direct.trace[k][c]));
      scale = std::max(scale, std::abs(direct.trace[k][c]));
    }
    EXPECT_LE(worst, relative * std::max(scale, 1e-3)) << other.trace_columns[c];
  }
  EXPECT_NEAR(other.metrics.ise, direct.metrics.ise, relative * direct.metrics.ise);
}

TEST(Simulation, FastHistoryTraceEqualsDirect) { ExpectTraceAgreesWithDirect("fast", 1e-11); }

// The far weights are within 3e-12 relative of the exact ones; on the trace that stays inside the
// 1e-10 relative tolerance of an approximate kernel.
TEST(Simulation, SoeHistoryTraceAgreesWithDirect) { ExpectTraceAgreesWithDirect("soe", 1e-10); }

// A solver handed to Simulate is reused only for equal options: with other options (only
// reuse_jacobian, or only the method) the run is that of a fresh solver for the new options.
TEST(Simulation, ReusedSolverWithOtherOptionsRunsTheNewOptions) {
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  SimulationOptions so;
  so.sample_dt_s = 0.01;
  const Eigen::Vector3d x0(0.8, -2, 1);
  fde::FdeOptions held = PaperSolver(0.3, 1e-3, "soe");
  held.method = fde::Method::kPi2Implicit;
  fde::FdeOptions no_reuse = held;
  no_reuse.reuse_jacobian = false;
  fde::FdeOptions pece = held;
  pece.method = fde::Method::kPece;
  const SimulationResult with_held = Simulate(loop, x0, held, so);
  for (const fde::FdeOptions& asked : {no_reuse, pece}) {
    SCOPED_TRACE(testing::Message()
                 << fde::MethodName(asked.method) << " reuse_jacobian " << asked.reuse_jacobian);
    fde::FdeSolver solver(held, loop.dim());
    const SimulationResult reused = Simulate(loop, x0, asked, so, &solver);
    const SimulationResult fresh = Simulate(loop, x0, asked, so);
    // The options differ in effect: the held ones count other evaluations.
    EXPECT_NE(with_held.solve.rhs_evaluations, fresh.solve.rhs_evaluations);
    EXPECT_EQ(reused.solve.rhs_evaluations, fresh.solve.rhs_evaluations);
    EXPECT_EQ(reused.solve.jacobian_evaluations, fresh.solve.jacobian_evaluations);
    EXPECT_TRUE(reused.trace == fresh.trace);
  }
}

// A cancel flag (util/cancel.h) that is never set changes nothing; a set one makes Simulate throw
// util::Cancelled (it is polled at step 0 and every kCancelPollSteps steps).
TEST(Simulation, ACancelFlagStopsTheRunAndAnUnsetOneChangesNothing) {
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  const Eigen::Vector3d x0(0.8, -2, 1);
  const fde::FdeOptions solver = PaperSolver(1.0, 1e-3, "soe");
  SimulationOptions so;
  const SimulationResult plain = Simulate(loop, x0, solver, so);
  util::CancelFlag cancel;
  so.cancel = &cancel;
  const SimulationResult unset = Simulate(loop, x0, solver, so);
  EXPECT_TRUE(unset.trace == plain.trace);
  EXPECT_EQ(unset.metrics.ise, plain.metrics.ise);
  cancel.Cancel();
  EXPECT_THROW(Simulate(loop, x0, solver, so), util::Cancelled);
  EXPECT_THROW(SimulateFree(loop.plant(), x0, solver, so), util::Cancelled);
}

TEST(Simulation, OutputConvergesAtTheSolverOrder) {
  // y = S_1 + y_d on h, h/2, h/4, h/8: the max over the common grid of successive differences
  // shrinks like h^p, p = min(2, 1 + a) = 1.98 for pece at a = 0.98.
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  SimulationOptions so;
  so.record_trace = false;
  std::vector<std::vector<double>> y;
  const std::vector<double> steps = {2e-3, 1e-3, 5e-4, 2.5e-4};
  for (double h : steps) {
    const auto r = Simulate(loop, Eigen::Vector3d(0.8, -2, 1), PaperSolver(2.0, h), so);
    ASSERT_TRUE(r.solve.ok());
    y.push_back(r.series.s1);  // y_d is the same function on every grid
  }
  std::vector<double> diff;
  for (size_t level = 0; level + 1 < y.size(); ++level) {
    double worst = 0;
    for (size_t k = 0; k < y[level].size(); ++k) {
      worst = std::max(worst, std::abs(y[level][k] - y[level + 1][2 * k]));
    }
    diff.push_back(worst);
  }
  const double p1 = std::log2(diff[0] / diff[1]);
  const double p2 = std::log2(diff[1] / diff[2]);
  EXPECT_NEAR(p1, 1.98, 0.15) << "differences " << diff[0] << " " << diff[1];
  EXPECT_NEAR(p2, 1.98, 0.15) << "differences " << diff[1] << " " << diff[2];
}

TEST(Simulation, PaperCaseSanityFacts) {
  // docs/model.md 5: |S_1| < 0.25 after 1.5 s, max |u| at t = 0 (about 84).
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), PaperGains(), Reference{}, 0.98,
                        FilterKind::kNonlinear);
  SimulationOptions so;
  so.record_trace = false;
  const auto r = Simulate(loop, Eigen::Vector3d(0.8, -2, 1), PaperSolver(20.0, 1e-3), so);
  ASSERT_TRUE(r.solve.ok()) << r.solve.BriefReport();
  double late = 0;
  for (size_t k = 0; k < r.series.t.size(); ++k) {
    if (r.series.t[k] > 1.5) late = std::max(late, std::abs(r.series.s1[k]));
  }
  EXPECT_LT(late, 0.25);
  EXPECT_NEAR(r.metrics.max_abs_u, 84.03, 0.01);
  EXPECT_DOUBLE_EQ(std::abs(r.series.u.front()), r.metrics.max_abs_u);
  EXPECT_EQ(r.metrics.steps, 20000);
  EXPECT_EQ(r.metrics.rhs_evals, 40001);
}

TEST(Simulation, DivergenceIsAResultWithItsTime) {
  GainSet g = PaperGains();
  g.r = {-5.0, 30.0, 60.0};  // observer error matrix not Hurwitz: the loop blows up
  const ClosedLoop loop(Plant::ChuaHartley(PaperDisturbances()), g, Reference{}, 0.98,
                        FilterKind::kNonlinear);
  fde::FdeOptions o = PaperSolver(20.0, 1e-3);
  o.divergence_bound = 1e6;
  SimulationOptions so;
  const auto r = Simulate(loop, Eigen::Vector3d(0.8, -2, 1), o, so);
  ASSERT_TRUE(r.metrics.diverged);
  EXPECT_GT(r.metrics.diverged_at, 0.0);
  EXPECT_LT(r.metrics.diverged_at, 20.0);
  EXPECT_FALSE(r.trace.empty());
  EXPECT_LE(r.trace.back()[0], r.metrics.diverged_at);
  EXPECT_TRUE(std::isfinite(r.metrics.ise));
  EXPECT_EQ(r.metrics.ToJson()["diverged_at"].get<double>(), r.metrics.diverged_at);
}

TEST(Metrics, TrapezoidalIntegralsOfKnownSeries) {
  GridSeries s;
  const int N = 1000;
  const double T = 2.0;
  s.observer_error.assign(2, {});
  for (int k = 0; k <= N; ++k) {
    const double t = T * k / N;
    s.t.push_back(t);
    s.s1.push_back(t < 1.0 ? -1.0 : 0.5);  // |S1| piecewise constant
    s.u.push_back(3.0);
    s.observer_error[0].push_back(t);
    s.observer_error[1].push_back(-2.0 * t);
  }
  const Metrics m = ComputeMetrics(s, T);
  const double dt = T / N;
  // |S1| = 1 on [0, 1), 0.5 on [1, 2]; the segment across the jump averages its ends.
  EXPECT_NEAR(m.iae, 1.5 - 0.25 * dt, 1e-12);
  EXPECT_NEAR(m.ise, 1.25 - 0.375 * dt, 1e-12);
  EXPECT_NEAR(m.control_energy, 9.0 * T, 1e-12);
  EXPECT_NEAR(m.max_abs_u, 3.0, 0);
  EXPECT_NEAR(m.max_abs_s1_tail, 0.5, 0);
  EXPECT_NEAR(m.rms_s1_tail, 0.5, 1e-12);
  EXPECT_NEAR(m.rms_u_tail, 3.0, 1e-12);
  EXPECT_NEAR(m.max_obs_err_tail[0], 2.0, 1e-12);
  EXPECT_NEAR(m.max_obs_err_tail[1], 4.0, 1e-12);
  // integral of 5 t^2 over [0, 2] = 40/3, trapezoid error T dt^2 f''/12 = 2 * 4e-6 * 10 / 12.
  EXPECT_NEAR(m.observer_error_ise, 40.0 / 3.0 + 2.0 * dt * dt * 10.0 / 12.0, 1e-10);
}

}  // namespace
}  // namespace fotune::model
