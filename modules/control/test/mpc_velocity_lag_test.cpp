// control.mpc.model = velocity_lag: the condensed QP against a step-by-step simulation of
// the augmented model x = (e, v), written out here from the continuous-time lag
// v(t) = u + (v0 - u) exp(-t / tau), not from the controller's matrices.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "tcmpc/control/mpc.h"
#include "typical_plant.h"

namespace tcmpc::control {
namespace {

using testing::kTs;
using testing::typicalL;

MpcSettings lagSettings(int horizon) {
  MpcSettings s = testing::paperSettings();
  s.horizon = horizon;
  s.model = PredictionModel::kVelocityLag;
  s.state_set = StateSet::kBox;  // state rows e_d(k+i) <= e_max_d: e(k+i) can be read off
  return s;
}

// One step of the vehicle: the command u held for kTs from velocity v. Returns the
// distance flown per axis, int_0^Ts v(t) dt, and advances v.
Eigen::Vector4d flyStep(const Eigen::Vector4d& u, const Eigen::Vector4d& tau, Eigen::Vector4d* v) {
  Eigen::Vector4d dist;
  for (int d = 0; d < 4; ++d) {
    if (tau[d] == 0.0) {
      dist[d] = kTs * u[d];
      (*v)[d] = u[d];
      continue;
    }
    const double decay = std::exp(-kTs / tau[d]);
    dist[d] = kTs * u[d] + ((*v)[d] - u[d]) * tau[d] * (1.0 - decay);
    (*v)[d] = u[d] + ((*v)[d] - u[d]) * decay;
  }
  return dist;
}

// e(k+1) .. e(k+N) (4N) and v(k+N) of plan U from e0, v0.
struct Simulated {
  Eigen::VectorXd E;
  Eigen::Vector4d vN;
};
Simulated simulate(const Eigen::VectorXd& U, const Eigen::Vector4d& e0, const Eigen::Vector4d& v0,
                   const Eigen::Matrix4d& L, const Eigen::Vector4d& tau) {
  Simulated s{Eigen::VectorXd(U.size()), v0};
  Eigen::Vector4d e = e0;
  for (int i = 0; i < U.size() / 4; ++i) {
    e += L * flyStep(U.segment<4>(4 * i), tau, &s.vN);
    s.E.segment<4>(4 * i) = e;
  }
  return s;
}

// sum_{i<N} e_i'Qe_i + u_i'Ru_i + du_i'Rd du_i + x_N'P8 x_N, x = (e, v).
double explicitCost(const Eigen::VectorXd& U, const Eigen::Vector4d& e0, const Eigen::Vector4d& v0,
                    const Eigen::Matrix4d& L, const Eigen::Vector4d& tau, const MpcSettings& s,
                    const Matrix8d& P8, const Eigen::Vector4d& u_prev) {
  const Simulated sim = simulate(U, e0, v0, L, tau);
  const Eigen::Matrix4d Q = s.q.asDiagonal(), R = s.r.asDiagonal(), Rd = s.r_delta.asDiagonal();
  double J = 0.0;
  Eigen::Vector4d before = u_prev;
  for (int i = 0; i < s.horizon; ++i) {
    const Eigen::Vector4d e = i == 0 ? e0 : Eigen::Vector4d(sim.E.segment<4>(4 * (i - 1)));
    const Eigen::Vector4d u = U.segment<4>(4 * i), du = u - before;
    J += e.dot(Q * e) + u.dot(R * u) + du.dot(Rd * du);
    before = u;
  }
  Eigen::Matrix<double, 8, 1> xN;
  xN << sim.E.tail<4>(), sim.vN;
  return J + xN.dot(P8 * xN);
}

// The hard problem's blocks (the softened one carries them in its top-left corner).
struct HardQp {
  Eigen::MatrixXd H, G;
  Eigen::VectorXd f, w;
};
HardQp lastHardQp(const MpcController& c) {
  qp::Problem p;
  Eigen::VectorXd x;
  qp::Info info;
  EXPECT_TRUE(c.lastQp(&p, &x, &info));
  const int n = 4 * c.horizon(), m = c.rows().rows;
  return {p.H.topLeftCorner(n, n), p.G.topLeftCorner(m, n), p.f.head(n), p.w.head(m)};
}

TEST(MpcVelocityLag, CondensedPredictionEqualsTheStepByStepAugmentedModel) {
  const VelocityLag lag;  // the filter's defaults (0.57, 0.54, 0.38, 0.15) s
  const MpcSettings s = lagSettings(15);
  MpcController c(s, kTs, MpcVariant::kTerminal, {}, {}, lag);
  const Eigen::Vector4d e0(0.2, -0.1, 0.4, 0.15), v0(0.6, -0.3, 0.2, 0.4);
  ControlInput in{e0, typicalL()};
  in.has_velocity = true;
  in.velocity = v0;
  (void)c.update(in);
  const HardQp qp = lastHardQp(c);
  const MpcRowLayout& rows = c.rows();
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  double worst = 0.0;
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd U(4 * s.horizon);
    for (int i = 0; i < U.size(); ++i) U[i] = uni(gen);
    const Simulated sim = simulate(U, e0, v0, typicalL(), lag.tau_s);
    // State row 4i + d: e_d(k+i+1) <= e_max_d, i.e. G U - w + e_max = e(k+i+1).
    const Eigen::VectorXd GU = qp.G * U - qp.w;
    for (int i = 0; i < s.horizon; ++i) {
      const Eigen::Vector4d e = GU.segment<4>(rows.state_upper + 4 * i) + s.e_max;
      const Eigen::Vector4d e_lo = -GU.segment<4>(rows.state_lower + 4 * i) + s.e_min;
      worst = std::max({worst, (e - sim.E.segment<4>(4 * i)).cwiseAbs().maxCoeff(),
                        (e_lo - sim.E.segment<4>(4 * i)).cwiseAbs().maxCoeff()});
    }
    // Terminal rows: e(k+N) <= eps_term.
    const Eigen::Vector4d eN = GU.segment<4>(rows.terminal_upper) + s.eps_term;
    worst = std::max(worst, (eN - sim.E.tail<4>()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(MpcVelocityLag, CondensedCostEqualsTheExplicitCostOfTheAugmentedModel) {
  const VelocityLag lag;
  MpcSettings s = lagSettings(12);
  s.r_delta = Eigen::Vector4d(0.3, 0.2, 0.1, 0.4);  // the Delta-u terms with u(k-1)
  MpcController c(s, kTs, MpcVariant::kTerminal, {}, {}, lag);
  const Eigen::Vector4d e0(0.15, 0.1, -0.3, 0.1), v0(-0.2, 0.5, 0.1, -0.3);
  ControlInput in{e0, typicalL()};
  in.has_velocity = true;
  in.velocity = v0;
  const ControlOutput first = c.update(in);  // u(k-1) = first.u for the second update
  const ControlOutput out = c.update(in);
  const HardQp qp = lastHardQp(c);
  const Matrix8d& P8 = c.augmentedTerminalWeight();
  const Eigen::VectorXd plan = c.plan();
  const double J_plan = explicitCost(plan, e0, v0, typicalL(), lag.tau_s, s, P8, first.u);
  EXPECT_NEAR(out.objective, J_plan, 1e-9 * std::max(1.0, J_plan));
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::VectorXd U(plan.size());
    for (int i = 0; i < U.size(); ++i) U[i] = uni(gen);
    const double J = explicitCost(U, e0, v0, typicalL(), lag.tau_s, s, P8, first.u);
    const double quad =
        0.5 * U.dot(qp.H * U) + qp.f.dot(U) - (0.5 * plan.dot(qp.H * plan) + qp.f.dot(plan));
    EXPECT_NEAR(J - J_plan, quad, 1e-9 * std::max(1.0, std::abs(J))) << "trial " << trial;
  }
}

TEST(MpcVelocityLag, TerminalWeightSolvesTheAugmentedDare) {
  const VelocityLag lag;
  const MpcSettings s = lagSettings(10);
  MpcController c(s, kTs, MpcVariant::kTerminal, {}, {}, lag);
  const Eigen::Matrix4d L = typicalL();
  (void)c.update({Eigen::Vector4d(0.1, 0.1, 0.2, 0.1), L});
  // x(k+1) = A x + B u from the exact step response, written out independently.
  Matrix8d A = Matrix8d::Zero();
  Matrix84d B = Matrix84d::Zero();
  Eigen::Vector4d flown_v, flown_u;  // distance per unit v(k), per unit u(k), over one step
  for (int d = 0; d < 4; ++d) {
    const double a = std::exp(-kTs / lag.tau_s[d]);
    flown_v[d] = lag.tau_s[d] * (1.0 - a);
    flown_u[d] = kTs - flown_v[d];
    A(4 + d, 4 + d) = a;
    B(4 + d, d) = 1.0 - a;
  }
  A.topLeftCorner<4, 4>().setIdentity();
  A.topRightCorner<4, 4>() = L * flown_v.asDiagonal();
  B.topRows<4>() = L * flown_u.asDiagonal();
  Matrix8d Q8 = Matrix8d::Zero();
  Q8.topLeftCorner<4, 4>() = s.q.asDiagonal();
  const Eigen::Matrix4d R = s.r.asDiagonal();
  const Matrix8d& P = c.augmentedTerminalWeight();
  const Eigen::Matrix4d S = R + B.transpose() * P * B;
  const Matrix8d rhs =
      Q8 + A.transpose() * P * A - A.transpose() * P * B * S.inverse() * B.transpose() * P * A;
  EXPECT_LT((rhs - P).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(c.terminalWeight(), Eigen::Matrix4d(P.topLeftCorner<4, 4>()));
}

TEST(MpcVelocityLag, ZeroLagPlansAsTheIntegrator) {
  VelocityLag none;
  none.tau_s.setZero();
  MpcSettings integ = lagSettings(10);
  integ.model = PredictionModel::kIntegrator;
  const MpcSettings lagged = lagSettings(10);
  for (const MpcVariant v :
       {MpcVariant::kUnconstrained, MpcVariant::kInputState, MpcVariant::kTerminal}) {
    MpcController a(integ, kTs, v), b(lagged, kTs, v, {}, {}, none);
    const ControlInput in{Eigen::Vector4d(0.3, -0.2, 0.5, 0.2), typicalL()};
    (void)a.update(in);
    (void)b.update(in);
    EXPECT_LT((a.plan() - b.plan()).cwiseAbs().maxCoeff(), 1e-9) << static_cast<int>(v);
    EXPECT_LT((a.terminalWeight() - b.terminalWeight()).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(MpcVelocityLag, WithoutAVelocityItRunsTheLagOnItsOwnLastCommand) {
  const VelocityLag lag;
  const MpcSettings s = lagSettings(10);
  MpcController own(s, kTs, MpcVariant::kTerminal, {}, {}, lag);
  MpcController told(s, kTs, MpcVariant::kTerminal, {}, {}, lag);
  const ControlInput in{Eigen::Vector4d(0.3, -0.2, 0.5, 0.2), typicalL()};
  const ControlOutput first = own.update(in);
  EXPECT_EQ(own.initialVelocity(), Eigen::Vector4d::Zero());  // a new controller: at rest
  (void)told.update(in);
  (void)own.update(in);
  ControlInput with_v = in;
  with_v.has_velocity = true;
  for (int d = 0; d < 4; ++d)
    with_v.velocity[d] = (1.0 - std::exp(-kTs / lag.tau_s[d])) * first.u[d];
  (void)told.update(with_v);
  EXPECT_LT((own.initialVelocity() - with_v.velocity).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((own.plan() - told.plan()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(MpcVelocityLag, AKnownVelocityChangesThePlanAndTheIntegratorIgnoresIt) {
  const ControlInput still{Eigen::Vector4d(0.3, -0.2, 0.5, 0.2), typicalL()};
  ControlInput moving = still;
  moving.has_velocity = true;
  moving.velocity = Eigen::Vector4d(0.5, 0.2, -0.1, 0.3);
  MpcSettings s = lagSettings(10);
  MpcController lag_a(s, kTs, MpcVariant::kTerminal), lag_b(s, kTs, MpcVariant::kTerminal);
  (void)lag_a.update(still);
  (void)lag_b.update(moving);
  EXPECT_GT((lag_a.plan() - lag_b.plan()).cwiseAbs().maxCoeff(), 1e-3);
  s.model = PredictionModel::kIntegrator;
  MpcController int_a(s, kTs, MpcVariant::kTerminal), int_b(s, kTs, MpcVariant::kTerminal);
  (void)int_a.update(still);
  (void)int_b.update(moving);
  EXPECT_EQ(int_a.plan(), int_b.plan());
}

TEST(MpcVelocityLag, RejectsATimeConstantOutsideZeroToTenSeconds) {
  const MpcSettings s = lagSettings(10);
  for (const double bad : {-0.1, 10.5, std::numeric_limits<double>::quiet_NaN()}) {
    VelocityLag lag;
    lag.tau_s[2] = bad;
    EXPECT_THROW(MpcController(s, kTs, MpcVariant::kTerminal, {}, {}, lag), std::invalid_argument)
        << bad;
  }
  MpcSettings integ = s;
  integ.model = PredictionModel::kIntegrator;  // does not use it
  VelocityLag lag;
  lag.tau_s[2] = -0.1;
  EXPECT_NO_THROW(MpcController(integ, kTs, MpcVariant::kTerminal, {}, {}, lag));
}

// state_set = corners with tilt_prediction: corner row 8i + 2j + c of the hard problem is
// side * scale * (p_jc(k+i+1) + shift_jc(k+i+1) - bound) with the corners moved by L_corners
// times the distance the lagged vehicle flies and shifted by the tilt of its mean
// acceleration over the step (roll = a_y / g, pitch = -a_x / g), simulated step by step.
TEST(MpcVelocityLag, CornerRowsEqualTheStepByStepCornersAndTheirTiltShift) {
  const VelocityLag lag;
  MpcSettings s = lagSettings(12);
  s.state_set = StateSet::kCorners;
  s.tilt_prediction = true;
  const ImageGeometry g;
  MpcController c(s, kTs, MpcVariant::kInputState, g, {}, lag);
  std::mt19937 gen(11);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  ControlInput in{Eigen::Vector4d(0.1, 0.05, 0.3, 0.05), typicalL()};
  in.has_velocity = true;
  in.velocity << 0.4, -0.3, 0.1, 0.2;
  in.has_corners = true;
  // Corners 1 and 2 have the larger x, 2 and 3 the larger y.
  in.corners << -0.2, -0.1, 0.1, -0.12, 0.12, 0.15, -0.18, 0.13;
  for (int r = 0; r < 8; ++r) {
    for (int k = 0; k < 4; ++k) in.L_corners(r, k) = uni(gen);
    for (int k = 0; k < 2; ++k) in.corner_tilt(r, k) = uni(gen);
  }
  (void)c.update(in);
  const HardQp qp = lastHardQp(c);
  const VisibilityWindow& win = c.window();
  const double side[8] = {-1, -1, 1, -1, 1, 1, -1, 1};
  const double lo[2] = {win.x_lo, win.y_lo}, hi[2] = {win.x_hi, win.y_hi};
  const double scale[2] = {g.px, g.py};
  double worst = 0.0;
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::VectorXd U(4 * s.horizon);
    for (int i = 0; i < U.size(); ++i) U[i] = uni(gen);
    const Eigen::VectorXd GU = qp.G * U - qp.w;
    Eigen::Vector4d v = in.velocity, flown = Eigen::Vector4d::Zero();
    for (int i = 0; i < s.horizon; ++i) {
      const Eigen::Vector4d v_before = v;
      flown += flyStep(U.segment<4>(4 * i), lag.tau_s, &v);
      const Eigen::Vector2d a = (v - v_before).head<2>() / kTs;
      const Eigen::Vector2d tilt(a.y() / 9.80665, -a.x() / 9.80665);  // roll, pitch
      const Eigen::Matrix<double, 8, 1> p = in.corners + in.L_corners * flown + in.corner_tilt * tilt;
      for (int r = 0; r < 8; ++r) {
        const int cc = r % 2;
        const double expected =
            side[r] * scale[cc] * (p[r] - (side[r] > 0 ? hi[cc] : lo[cc]));
        worst = std::max(worst, std::abs(GU[c.rows().corners + 8 * i + r] - expected));
      }
    }
  }
  std::printf("corner rows: worst |G U - w - simulated| = %.3g px\n", worst);
  EXPECT_LT(worst, 1e-9);
}

// Without corners in the input (a caller that has none), the corner rows are 0 <= 1: the
// step is solved without them rather than with stale ones.
TEST(MpcVelocityLag, WithoutCornersInTheInputTheCornerRowsAreOff) {
  MpcSettings s = lagSettings(10);
  s.state_set = StateSet::kCorners;
  MpcController c(s, kTs, MpcVariant::kInputState, {}, {}, {});
  ControlInput in{Eigen::Vector4d(0.1, 0.05, 0.3, 0.05), typicalL()};
  (void)c.update(in);
  const HardQp qp = lastHardQp(c);
  const int base = c.rows().corners;
  EXPECT_EQ(qp.G.middleRows(base, 80).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(qp.w.segment(base, 80), Eigen::VectorXd::Ones(80));
}

// The integrator plans no acceleration: with it tilt_prediction changes no row.
TEST(MpcVelocityLag, TiltPredictionChangesNothingWithTheIntegrator) {
  ControlInput in{Eigen::Vector4d(0.1, 0.05, 0.3, 0.05), typicalL()};
  in.has_corners = true;
  in.corners << -0.2, -0.1, 0.1, -0.12, 0.12, 0.15, -0.18, 0.13;
  in.L_corners.setConstant(-0.5);
  in.corner_tilt.setConstant(0.3);
  const auto rowsWith = [&](PredictionModel model, bool tilt) {
    MpcSettings s = lagSettings(10);
    s.model = model;
    s.state_set = StateSet::kCorners;
    s.tilt_prediction = tilt;
    MpcController c(s, kTs, MpcVariant::kInputState);
    (void)c.update(in);
    return lastHardQp(c);
  };
  const HardQp integ = rowsWith(PredictionModel::kIntegrator, false),
               integ_tilt = rowsWith(PredictionModel::kIntegrator, true);
  EXPECT_EQ(integ.G, integ_tilt.G);
  EXPECT_EQ(integ.w, integ_tilt.w);
  // ... while with the lag it does (the check can tell).
  EXPECT_NE(rowsWith(PredictionModel::kVelocityLag, false).G,
            rowsWith(PredictionModel::kVelocityLag, true).G);
}

}  // namespace
}  // namespace tcmpc::control
