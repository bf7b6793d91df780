#include "tcmpc/control/mpc.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

namespace tcmpc::control {
namespace {

constexpr double kTs = 1.0 / 30.0;

// A forward-camera-like interaction: translations about -1, small couplings.
Eigen::Matrix4d typicalL() {
  Eigen::Matrix4d L;
  L << 0.05, -1.0, 0.02, 0.3, 0.01, 0.03, -1.0, 0.0, -1.0, 0.02, 0.01, 0.0, 0.0, 0.0, 0.0, -1.0;
  return L;
}

// Explicit (uncondensed) cost: J(U) = sum_{i<N} e_i'Qe_i + u_i'Ru_i + e_N'Pe_N.
double explicitCost(const Eigen::VectorXd& U, const Eigen::Vector4d& e0, const Eigen::Matrix4d& B,
                    const MpcSettings& s, const Eigen::Matrix4d& P) {
  const Eigen::Matrix4d Q = s.q.asDiagonal(), R = s.r.asDiagonal();
  Eigen::Vector4d e = e0;
  double J = 0.0;
  for (int i = 0; i < s.horizon; ++i) {
    const Eigen::Vector4d u = U.segment<4>(4 * i);
    J += e.dot(Q * e) + u.dot(R * u);
    e += B * u;
  }
  return J + e.dot(P * e);
}

Eigen::VectorXd predictedErrors(const Eigen::VectorXd& U, const Eigen::Vector4d& e0,
                                const Eigen::Matrix4d& B) {
  Eigen::VectorXd E(U.size());
  Eigen::Vector4d e = e0;
  for (int i = 0; i < U.size() / 4; ++i) {
    e += B * U.segment<4>(4 * i);
    E.segment<4>(4 * i) = e;
  }
  return E;
}

TEST(Mpc, UnconstrainedPlanMinimisesTheExplicitCost) {
  MpcSettings s;
  s.horizon = 8;
  MpcController c(s, kTs, MpcVariant::kUnconstrained);
  const Eigen::Vector4d e(0.4, -0.3, 1.2, 0.2);
  const ControlOutput out = c.update({e, typicalL()});
  const Eigen::Matrix4d B = kTs * typicalL();
  const double J = explicitCost(c.plan(), e, B, s, c.terminalWeight());
  EXPECT_NEAR(out.objective, J, 1e-9 * J);
  // Any perturbation of the plan raises the cost (strictly convex, gradient zero).
  std::mt19937 rng(3);
  std::normal_distribution<double> d(0.0, 1e-3);
  for (int t = 0; t < 20; ++t) {
    Eigen::VectorXd U = c.plan();
    for (int i = 0; i < U.size(); ++i) U[i] += d(rng);
    EXPECT_GT(explicitCost(U, e, B, s, c.terminalWeight()), J);
  }
  EXPECT_FALSE(out.has_qp);
}

TEST(Mpc, InputBoundsHoldForALargeError) {
  MpcSettings s;
  MpcController c(s, kTs, MpcVariant::kInput);
  const ControlOutput out = c.update({Eigen::Vector4d(2.0, -2.0, 3.0, 1.0), typicalL()});
  EXPECT_EQ(out.qp_status, "Solved");
  for (int i = 0; i < c.plan().size(); ++i) {
    EXPECT_LE(c.plan()[i], s.u_max[i % 4]);
    EXPECT_GE(c.plan()[i], s.u_min[i % 4]);
  }
  // The bounds are active: the unconstrained plan exceeds them.
  MpcController free(s, kTs, MpcVariant::kUnconstrained);
  free.update({Eigen::Vector4d(2.0, -2.0, 3.0, 1.0), typicalL()});
  EXPECT_GT(free.plan().cwiseAbs().maxCoeff(), 1.0);
}

TEST(Mpc, InactiveBoundsGiveTheUnconstrainedPlan) {
  MpcSettings s;
  const Eigen::Vector4d e(0.01, -0.01, 0.02, 0.01);
  MpcController free(s, kTs, MpcVariant::kUnconstrained), bounded(s, kTs, MpcVariant::kInput);
  free.update({e, typicalL()});
  bounded.update({e, typicalL()});
  EXPECT_LT((free.plan() - bounded.plan()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Mpc, StateBoundsHoldOverTheHorizonWhenFeasible) {
  MpcSettings s;
  s.e_max = Eigen::Vector4d(0.5, 0.5, 3.0, 0.5);
  s.e_min = -s.e_max;
  MpcController c(s, kTs, MpcVariant::kInputState);
  const Eigen::Vector4d e(0.45, -0.2, 1.0, 0.1);
  const ControlOutput out = c.update({e, typicalL()});
  ASSERT_EQ(out.qp_status, "Solved");
  EXPECT_FALSE(out.softened);
  const Eigen::VectorXd E = predictedErrors(c.plan(), e, kTs * typicalL());
  for (int i = 0; i < E.size(); ++i) {
    EXPECT_LE(E[i], s.e_max[i % 4] + 1e-8);
    EXPECT_GE(E[i], s.e_min[i % 4] - 1e-8);
  }
}

TEST(Mpc, TerminalConstraintHoldsWhenReachable) {
  MpcSettings s;
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const Eigen::Vector4d e(0.6, -0.3, 1.1, 0.4);  // eps_term = (0.5, 0.5, 1.0, 0.5)
  const ControlOutput out = c.update({e, typicalL()});
  ASSERT_EQ(out.qp_status, "Solved");
  EXPECT_FALSE(out.softened);
  const Eigen::VectorXd E = predictedErrors(c.plan(), e, kTs * typicalL());
  const Eigen::Vector4d eN = E.tail<4>();
  for (int d = 0; d < 4; ++d) EXPECT_LE(std::abs(eN[d]), s.eps_term[d] + 1e-8);
}

TEST(Mpc, GivenAnUnreachableTerminalSetWhenSolvingThenSoftenedWithinInputBoundsAndMoving) {
  MpcSettings s;
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const Eigen::Vector4d e(0.2, 0.1, 2.5, 0.1);  // a_n error far outside eps_term in N steps
  const ControlOutput out = c.update({e, typicalL()});
  EXPECT_TRUE(out.softened);
  EXPECT_EQ(out.qp_status, "Solved");
  EXPECT_TRUE(out.u.allFinite());
  EXPECT_GT(out.u.norm(), 0.1);
  EXPECT_LE((out.u - s.u_max).maxCoeff(), 0.0);
  EXPECT_GE((out.u - s.u_min).minCoeff(), 0.0);
  // It moves to reduce the a_n error: body x forward (L row 3 has -1 on vx).
  EXPECT_GT(out.u[0], 0.5);
}

TEST(Mpc, GivenTheNominalModelInsideTheTerminalRegionWhenIteratingThenCostIsNonIncreasing) {
  // GIVEN the nominal linear model and a start inside the terminal set,
  MpcSettings s;
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const Eigen::Matrix4d L = typicalL();
  Eigen::Vector4d e(0.3, -0.25, 0.6, 0.3);
  double previous = std::numeric_limits<double>::infinity();
  // WHEN TC-MPC runs in closed loop on it,
  for (int k = 0; k < 120; ++k) {
    const ControlOutput out = c.update({e, L});
    ASSERT_EQ(out.qp_status, "Solved") << "step " << k;
    ASSERT_FALSE(out.softened) << "step " << k;
    // THEN the optimal cost J(k) never increases (Lyapunov decrease of TC-MPC).
    EXPECT_LE(out.objective, previous * (1.0 + 1e-9) + 1e-12) << "step " << k;
    previous = out.objective;
    e += kTs * L * out.u;
  }
  EXPECT_LT(e.norm(), 0.05);
}

TEST(Mpc, WarmStartGivesTheColdSolution) {
  MpcSettings s;
  MpcController warm(s, kTs, MpcVariant::kTerminal);
  Eigen::Vector4d e(0.5, -0.4, 1.2, 0.45);
  for (int k = 0; k < 30; ++k) {
    MpcController cold(s, kTs, MpcVariant::kTerminal);
    const ControlOutput a = warm.update({e, typicalL()});
    const ControlOutput b = cold.update({e, typicalL()});
    EXPECT_LT((a.u - b.u).cwiseAbs().maxCoeff(), 1e-7) << "step " << k;
    e += kTs * typicalL() * a.u;
  }
}

TEST(Mpc, LastQpIsTheProblemSolved) {
  MpcSettings s;
  MpcController c(s, kTs, MpcVariant::kTerminal);
  c.update({Eigen::Vector4d(0.2, 0.1, 0.5, 0.1), typicalL()});
  QpRecord qp;
  ASSERT_TRUE(c.lastQp(&qp));
  EXPECT_EQ(qp.H.rows(), 4 * s.horizon);
  EXPECT_EQ(qp.G.rows(), 16 * s.horizon + 8);
  EXPECT_LE((qp.G * qp.x - qp.w).maxCoeff(), 1e-8);
  EXPECT_NEAR(qp.objective, 0.5 * qp.x.dot(qp.H * qp.x) + qp.f.dot(qp.x), 1e-9);
  // x is a KKT point of the recorded data: the gradient H x + f is balanced by G' lambda,
  // with lambda >= 0 from a fresh cold solve of the same QP, zero on the rows x leaves slack.
  qp::QpSolver check(static_cast<int>(qp.H.cols()), static_cast<int>(qp.G.rows()));
  ASSERT_EQ(check.solve(qp.H, qp.f, qp.G, qp.w), qp::Status::kSolved);
  const Eigen::VectorXd& lambda = check.lambda();
  const Eigen::VectorXd grad = qp.H * qp.x + qp.f;
  EXPECT_LE((grad + qp.G.transpose() * lambda).lpNorm<Eigen::Infinity>(),
            1e-9 * (1.0 + grad.lpNorm<Eigen::Infinity>()));
  EXPECT_GE(lambda.minCoeff(), 0.0);
  EXPECT_LE(lambda.cwiseProduct(qp.G * qp.x - qp.w).lpNorm<Eigen::Infinity>(), 1e-9);
}

}  // namespace
}  // namespace tcmpc::control
