#include "tcmpc/control/mpc.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "typical_plant.h"

namespace tcmpc::control {

// What gtest prints for a StateSet parameter (and ctest's test names carry): its name.
void PrintTo(StateSet s, std::ostream* os) { *os << (s == StateSet::kBox ? "box" : "visibility"); }

namespace {

using testing::kTs;
using testing::typicalL;
using testing::paperSettings;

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

// explicitCost plus the Delta-u term sum_i (u_i - u_{i-1})' Rd (u_i - u_{i-1}), u_{-1} = u_prev.
double explicitCostWithDeltaU(const Eigen::VectorXd& U, const Eigen::Vector4d& e0,
                              const Eigen::Matrix4d& B, const MpcSettings& s,
                              const Eigen::Matrix4d& P, const Eigen::Vector4d& u_prev) {
  const Eigen::Matrix4d Rd = s.r_delta.asDiagonal();
  double J = explicitCost(U, e0, B, s, P);
  Eigen::Vector4d before = u_prev;
  for (int i = 0; i < s.horizon; ++i) {
    const Eigen::Vector4d du = U.segment<4>(4 * i) - before;
    J += du.dot(Rd * du);
    before = U.segment<4>(4 * i);
  }
  return J;
}

// Riccati residual max|Q + P - P B (R + B'PB)^-1 B'P - P| for A = I, written out here
// rather than taken from terminal.h, so that it checks solveDare and its use alike.
double riccatiResidual(const Eigen::Matrix4d& B, const Eigen::Matrix4d& Q, const Eigen::Matrix4d& R,
                       const Eigen::Matrix4d& P) {
  const Eigen::Matrix4d S = R + B.transpose() * P * B;
  const Eigen::Matrix4d rhs = Q + P - P * B * S.inverse() * B.transpose() * P;
  return (rhs - P).cwiseAbs().maxCoeff();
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
  MpcSettings s = paperSettings();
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
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kInput);
  const ControlOutput out = c.update({Eigen::Vector4d(2.0, -2.0, 3.0, 1.0), typicalL()});
  EXPECT_EQ(out.qp_status, qp::Status::kSolved);
  for (int i = 0; i < c.plan().size(); ++i) {
    EXPECT_LE(c.plan()[i], s.u_max[i % 4]);
    EXPECT_GE(c.plan()[i], s.u_min[i % 4]);
  }
  // The bounds are active: the unconstrained plan exceeds them.
  MpcController free(s, kTs, MpcVariant::kUnconstrained);
  free.update({Eigen::Vector4d(2.0, -2.0, 3.0, 1.0), typicalL()});
  EXPECT_GT(free.plan().cwiseAbs().maxCoeff(), 1.0);
}

// bound_excess reports the solver's own u(k) against the input bounds before the clamp
// (RunStats counts input violations from it). GIVEN an iteration cap of one step, so
// that the capped iterate still leaves the bounds, THEN bound_excess is that iterate's
// largest excess, recomputed here from the recorded solution, and the command sent is
// clamped inside the bounds.
TEST(Mpc, BoundExcessIsTheCappedSolutionsExcessBeforeTheClamp) {
  MpcSettings s = paperSettings();
  s.max_iterations = 1;
  MpcController c(s, kTs, MpcVariant::kInput);
  const ControlOutput out = c.update({Eigen::Vector4d(2.0, -2.0, 3.0, 1.0), typicalL()});
  ASSERT_EQ(out.qp_status, qp::Status::kMaxIterations);
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  const Eigen::Vector4d u_solver = x.head<4>();
  const double excess =
      std::max({(u_solver - s.u_max).maxCoeff(), (s.u_min - u_solver).maxCoeff(), 0.0});
  ASSERT_GT(excess, 0.01);  // the capped iterate is outside the bounds
  EXPECT_DOUBLE_EQ(out.bound_excess, excess);
  EXPECT_TRUE((out.u.array() <= s.u_max.array()).all());
  EXPECT_TRUE((out.u.array() >= s.u_min.array()).all());
}

TEST(Mpc, InactiveBoundsGiveTheUnconstrainedPlan) {
  MpcSettings s = paperSettings();
  const Eigen::Vector4d e(0.01, -0.01, 0.02, 0.01);
  MpcController free(s, kTs, MpcVariant::kUnconstrained), bounded(s, kTs, MpcVariant::kInput);
  free.update({e, typicalL()});
  bounded.update({e, typicalL()});
  EXPECT_LT((free.plan() - bounded.plan()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Mpc, StateBoundsHoldOverTheHorizonWhenFeasible) {
  MpcSettings s = paperSettings();
  s.state_set = StateSet::kBox;  // the paper's box on all four errors
  s.e_max = Eigen::Vector4d(0.5, 0.5, 3.0, 0.5);
  s.e_min = -s.e_max;
  MpcController c(s, kTs, MpcVariant::kInputState);
  const Eigen::Vector4d e(0.45, -0.2, 1.0, 0.1);
  const ControlOutput out = c.update({e, typicalL()});
  ASSERT_EQ(out.qp_status, qp::Status::kSolved);
  EXPECT_FALSE(out.softened);
  const Eigen::VectorXd E = predictedErrors(c.plan(), e, kTs * typicalL());
  for (int i = 0; i < E.size(); ++i) {
    EXPECT_LE(E[i], s.e_max[i % 4] + 1e-8);
    EXPECT_GE(E[i], s.e_min[i % 4] - 1e-8);
  }
}

// GIVEN a sluggish weighting (R >> Q) under which the plan would stop short of the
// terminal set, WHEN the terminal constraint is present, THEN e(k+N) lands inside it.
TEST(Mpc, TerminalConstraintPullsEOfKPlusNIntoEpsTermWhereTheCostAloneWouldNot) {
  MpcSettings s = paperSettings();
  s.q = Eigen::Vector4d::Constant(1.0);
  s.r = Eigen::Vector4d::Constant(100.0);
  const Eigen::Vector4d e(0.6, -0.3, 1.1, 0.4);  // eps_term = (0.5, 0.5, 1.0, 0.5)
  const Eigen::Matrix4d B = kTs * typicalL();
  // Precondition: with the terminal rows out of play (same cost, same DARE P), the plan
  // leaves e(k+N) outside eps_term, so the constraint below is what brings it in.
  MpcSettings loose = s;
  loose.eps_term = Eigen::Vector4d::Constant(1e6);
  MpcController free(loose, kTs, MpcVariant::kTerminal);
  ASSERT_EQ(free.update({e, typicalL()}).qp_status, qp::Status::kSolved);
  const Eigen::Vector4d eN_free = predictedErrors(free.plan(), e, B).tail<4>();
  EXPECT_GT((eN_free.cwiseAbs() - s.eps_term).maxCoeff(), 0.05) << eN_free.transpose();

  MpcController c(s, kTs, MpcVariant::kTerminal);
  const ControlOutput out = c.update({e, typicalL()});
  ASSERT_EQ(out.qp_status, qp::Status::kSolved);
  EXPECT_FALSE(out.softened);
  const Eigen::Vector4d eN = predictedErrors(c.plan(), e, B).tail<4>();
  for (int d = 0; d < 4; ++d) EXPECT_LE(std::abs(eN[d]), s.eps_term[d] + 1e-8) << "dim " << d;
}

TEST(Mpc, GivenAnUnreachableTerminalSetWhenSolvingThenSoftenedWithinInputBoundsAndMoving) {
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const Eigen::Vector4d e(0.2, 0.1, 2.5, 0.1);  // a_n error far outside eps_term in N steps
  const ControlOutput out = c.update({e, typicalL()});
  EXPECT_TRUE(out.softened);
  EXPECT_EQ(out.qp_status, qp::Status::kSolved);
  EXPECT_TRUE(out.u.allFinite());
  EXPECT_GT(out.u.norm(), 0.1);
  EXPECT_LE((out.u - s.u_max).maxCoeff(), 0.0);
  EXPECT_GE((out.u - s.u_min).minCoeff(), 0.0);
  // It moves to reduce the a_n error: body x forward (L row 3 has -1 on vx).
  EXPECT_GT(out.u[0], 0.5);
}

// The controller's QP time and iterations are those of the softened solve alone when the
// hard problem was not attempted (a failed attempt adds its own).
bool solvedSoftenedOnly(const MpcController& c, const ControlOutput& out) {
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  if (!c.lastQp(&qp, &x, &info)) return false;
  return qp.H.rows() > 4 * c.horizon() && out.qp_iterations == info.iterations &&
         out.qp_solve_us == info.solve_time_us;
}

TEST(Mpc, GivenATerminalRowNoInputInTheBoxCanMeetThenTheSoftenedProblemIsSolvedWithoutAHardAttempt) {
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kTerminal);
  // a_n 1.5 outside eps_term; |u| <= 1 moves it by at most 1.03 N Ts = 0.34 in N steps.
  const ControlOutput out = c.update({Eigen::Vector4d(0.2, 0.1, 2.5, 0.1), typicalL()});
  EXPECT_EQ(out.qp_status, qp::Status::kSolved);
  EXPECT_TRUE(out.softened);
  EXPECT_TRUE(solvedSoftenedOnly(c, out));
}

TEST(Mpc, GivenATerminalRowOutOfReachOnlyThroughTheRateBoundThenNoHardAttemptEither) {
  MpcSettings s = paperSettings();
  s.du_max.setConstant(0.05);  // from u(k-1) = 0: 0.05 (i + 1) at stage i
  MpcController c(s, kTs, MpcVariant::kTerminal);
  // a_n 0.2 outside eps_term: within the box's 0.34, beyond the rate bound's 1.03 * 55 *
  // 0.05 Ts = 0.094.
  const ControlOutput out = c.update({Eigen::Vector4d(0.2, 0.1, 1.2, 0.1), typicalL()});
  EXPECT_EQ(out.qp_status, qp::Status::kSolved);
  EXPECT_TRUE(out.softened);
  EXPECT_TRUE(solvedSoftenedOnly(c, out));
}

TEST(Mpc, GivenATerminalSetWithinReachThenTheHardProblemIsSolved) {
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kTerminal);
  // a_n 0.9: the terminal rows want 0.9 +- 1, reachable (the inputs could even push the
  // upper row past its bound), and so is the rest.
  const ControlOutput out = c.update({Eigen::Vector4d(0.2, 0.1, 0.9, 0.1), typicalL()});
  EXPECT_EQ(out.qp_status, qp::Status::kSolved);
  EXPECT_FALSE(out.softened);
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  EXPECT_EQ(qp.H.rows(), 4 * s.horizon);
}

class NominalModel : public ::testing::TestWithParam<StateSet> {};

TEST_P(NominalModel,
       GivenAFeasibleStartInsideTheTerminalRegionWhenIteratingThenCostIsNonIncreasing) {
  // GIVEN the nominal linear model and a start inside the terminal set and the state
  // constraints (box, or the visibility window: the tag's corners inside it),
  MpcSettings s = paperSettings();
  s.state_set = GetParam();
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const Eigen::Matrix4d L = typicalL();
  Eigen::Vector4d e(0.3, GetParam() == StateSet::kBox ? -0.25 : -0.1, 0.6, 0.3);
  double previous = std::numeric_limits<double>::infinity();
  // WHEN TC-MPC runs in closed loop on it,
  for (int k = 0; k < 120; ++k) {
    const ControlOutput out = c.update({e, L});
    ASSERT_EQ(out.qp_status, qp::Status::kSolved) << "step " << k;
    ASSERT_FALSE(out.softened) << "step " << k;
    // THEN the optimal cost J(k) never increases (Lyapunov decrease of TC-MPC).
    EXPECT_LE(out.objective, previous * (1.0 + 1e-9) + 1e-12) << "step " << k;
    previous = out.objective;
    e += kTs * L * out.u;
  }
  EXPECT_LT(e.norm(), 0.05);
}

INSTANTIATE_TEST_SUITE_P(StateSets, NominalModel,
                         ::testing::Values(StateSet::kBox, StateSet::kVisibility),
                         [](const ::testing::TestParamInfo<StateSet>& p) {
                           std::ostringstream name;
                           PrintTo(p.param, &name);
                           return name.str();
                         });

TEST(Mpc, WarmStartGivesTheColdSolution) {
  MpcSettings s = paperSettings();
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

// The warm start of step k+1 is the optimal active set of step k moved one stage earlier
// (stage 0 is consumed). GIVEN mpc1 with saturated inputs over several stages and the
// exact model, WHEN each step's warm solve is replayed on an independent solver started
// from the previous optimal active set shifted here, THEN the controller takes exactly
// the replay's iterations (an unshifted set gives the same optimum after more steps).
TEST(Mpc, WarmStartIsThePreviousActiveSetShiftedOneStage) {
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kInput);
  const Eigen::Matrix4d L = -Eigen::Matrix4d::Identity();
  const int n = 4 * s.horizon;
  Eigen::Vector4d e(0.6, -0.5, 2.0, 0.4);
  Eigen::VectorXi previous;
  int checked = 0;
  for (int k = 0; k < 12; ++k) {
    const ControlOutput out = c.update({e, L});
    ASSERT_EQ(out.qp_status, qp::Status::kSolved);
    qp::Problem qp;
    Eigen::VectorXd x;
    qp::Info info;
    ASSERT_TRUE(c.lastQp(&qp, &x, &info));
    qp::QpSolver replay(n, static_cast<int>(qp.G.rows()));
    if (k > 0) {
      std::vector<int> shifted;
      for (const int row : previous) {
        const int block = row / n, idx = row % n;  // input upper / lower blocks, n rows each
        if (idx >= 4) shifted.push_back(block * n + idx - 4);
      }
      replay.setWarmStart(Eigen::Map<const Eigen::VectorXi>(
          shifted.data(), static_cast<Eigen::Index>(shifted.size())));
      ASSERT_EQ(replay.solve(qp, qp::WarmStart::kActiveSet), qp::Status::kSolved);
      ASSERT_TRUE(info.warm_started) << "step " << k;
      EXPECT_EQ(out.qp_iterations, replay.info().iterations) << "step " << k;
      EXPECT_LT((replay.x() - x).cwiseAbs().maxCoeff(), 1e-9) << "step " << k;
      ++checked;
    }
    qp::QpSolver cold(n, static_cast<int>(qp.G.rows()));
    ASSERT_EQ(cold.solve(qp), qp::Status::kSolved);
    previous = cold.activeSet();
    ASSERT_GT(previous.size(), 4) << "step " << k << ": the inputs must saturate beyond stage 0";
    e += kTs * L * out.u;
  }
  EXPECT_EQ(checked, 11);
}

// After a softened solve the warm start is its active set in place, not shifted (softened
// plans are bang-bang over the whole horizon). GIVEN tcmpc with rate rows and a terminal
// set out of reach for several steps, WHEN the softened QPs are replayed in order on one
// independent solver, each warm-started from its own previous active set unshifted (the
// first one cold, as the controller's), THEN the controller takes exactly the replay's
// iterations on every step and reaches the same solution.
TEST(Mpc, AfterASoftenedSolveTheWarmStartIsItsActiveSetUnshifted) {
  MpcSettings s = paperSettings();
  s.du_max.setConstant(0.2);
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const int n = 4 * s.horizon;
  Eigen::Vector4d e(0.4, -0.3, 2.5, 0.3);  // a_n far outside eps_term: softened
  std::unique_ptr<qp::QpSolver> replay;
  int warm_steps = 0;
  for (int k = 0; k < 10; ++k) {
    const ControlOutput out = c.update({e, typicalL()});
    ASSERT_EQ(out.qp_status, qp::Status::kSolved);
    ASSERT_TRUE(out.softened) << "step " << k;
    qp::Problem qp;
    Eigen::VectorXd x;
    qp::Info info;
    ASSERT_TRUE(c.lastQp(&qp, &x, &info));
    ASSERT_EQ(qp.H.rows(), n + 8) << "step " << k;  // the softened QP, with no hard attempt
    if (!replay) {
      replay = std::make_unique<qp::QpSolver>(n + 8, static_cast<int>(qp.G.rows()));
      ASSERT_EQ(replay->solve(qp, qp::WarmStart::kCold), qp::Status::kSolved);
    } else {
      const Eigen::VectorXi previous = replay->activeSet();
      replay->setWarmStart(previous);
      ASSERT_EQ(replay->solve(qp, qp::WarmStart::kActiveSet), qp::Status::kSolved);
      warm_steps += info.warm_started ? 1 : 0;
    }
    EXPECT_EQ(out.qp_iterations, replay->info().iterations) << "step " << k;
    EXPECT_LT((replay->x() - x).cwiseAbs().maxCoeff(), 1e-9) << "step " << k;
    e += kTs * typicalL() * out.u;
  }
  EXPECT_EQ(warm_steps, 9);
}

TEST(Mpc, LastQpIsTheProblemSolvedAndItsSolutionIsAKktPoint) {
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const ControlOutput out = c.update({Eigen::Vector4d(0.2, 0.1, 0.5, 0.1), typicalL()});
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  EXPECT_EQ(qp.H.rows(), 4 * s.horizon);
  EXPECT_EQ(qp.G.rows(), c.rows().rows);
  EXPECT_EQ(info.status, out.qp_status);
  EXPECT_EQ(x.head<4>(), out.u);  // well inside the bounds: the clamp changed nothing
  EXPECT_LE((qp.G * x - qp.w).maxCoeff(), 1e-8);
  EXPECT_NEAR(info.objective, 0.5 * x.dot(qp.H * x) + qp.f.dot(x), 1e-9);
  // KKT: with the multipliers of an independent cold solve of the recorded problem,
  // H x + f + G' lambda = 0, lambda >= 0, lambda_i (G_i x - w_i) = 0, at the recorded x.
  qp::QpSolver fresh(static_cast<int>(qp.H.rows()), static_cast<int>(qp.G.rows()));
  ASSERT_EQ(fresh.solve(qp), qp::Status::kSolved);
  EXPECT_LT((fresh.x() - x).cwiseAbs().maxCoeff(), 1e-8);
  const Eigen::VectorXd& lambda = fresh.lambda();
  const Eigen::VectorXd grad = qp.H * x + qp.f + qp.G.transpose() * lambda;
  EXPECT_LT(grad.cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_GE(lambda.minCoeff(), 0.0);
  EXPECT_LT(lambda.cwiseProduct(qp.G * x - qp.w).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(Mpc, TcMpcTerminalWeightIsTheDareSolutionOfTheCurrentModelNotQ) {
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kTerminal);
  c.update({Eigen::Vector4d(0.1, -0.1, 0.3, 0.1), typicalL()});
  const Eigen::Matrix4d Q = s.q.asDiagonal(), R = s.r.asDiagonal();
  const Eigen::Matrix4d& P = c.terminalWeight();
  EXPECT_LE(riccatiResidual(kTs * typicalL(), Q, R, P), 1e-9 * P.norm());
  // The DARE cost-to-go is about 10 Q here (p ~ sqrt(q r) / b for a slow model).
  EXPECT_GT((P - Q).cwiseAbs().maxCoeff(), Q.cwiseAbs().maxCoeff()) << P;

  // Scalar closed form: L = -I, e+ = e - Ts u, p^2 b^2 - q b^2 p - q r = 0.
  MpcController scalar(s, kTs, MpcVariant::kTerminal);
  scalar.update({Eigen::Vector4d(0.1, -0.1, 0.3, 0.1), -Eigen::Matrix4d::Identity()});
  const double q = s.q[0], r = s.r[0], b = kTs;
  const double p = 0.5 * (q + std::sqrt(q * q + 4.0 * q * r / (b * b)));
  EXPECT_LT((scalar.terminalWeight() - p * Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(),
            1e-9 * p);

  // The baselines and terminal_cost = q keep P = Q.
  MpcController mpc2(s, kTs, MpcVariant::kInputState);
  mpc2.update({Eigen::Vector4d(0.1, -0.1, 0.3, 0.1), typicalL()});
  EXPECT_EQ(mpc2.terminalWeight(), Q);
  MpcSettings sq = s;
  sq.terminal_cost = TerminalCost::kQ;
  MpcController tq(sq, kTs, MpcVariant::kTerminal);
  tq.update({Eigen::Vector4d(0.1, -0.1, 0.3, 0.1), typicalL()});
  EXPECT_EQ(tq.terminalWeight(), Q);
  // terminal_cost = none: no terminal weight at all.
  MpcSettings sn = s;
  sn.terminal_cost = TerminalCost::kNone;
  MpcController tn(sn, kTs, MpcVariant::kTerminal);
  tn.update({Eigen::Vector4d(0.1, -0.1, 0.3, 0.1), typicalL()});
  EXPECT_EQ(tn.terminalWeight(), Eigen::Matrix4d::Zero());
}

// GIVEN a DARE iteration limit too small to converge, WHEN TC-MPC plans, THEN it falls
// back to P = Q (the setting is honoured, not a fixed 60).
TEST(Mpc, ADareIterationLimitTooSmallToConvergeFallsBackToQ) {
  MpcSettings s = paperSettings();
  s.dare_max_iterations = 1;
  MpcController c(s, kTs, MpcVariant::kTerminal);
  c.update({Eigen::Vector4d(0.1, -0.1, 0.3, 0.1), typicalL()});
  EXPECT_EQ(c.terminalWeight(), Eigen::Matrix4d(s.q.asDiagonal()));
  MpcSettings enough = s;
  enough.dare_max_iterations = 60;
  MpcController d(enough, kTs, MpcVariant::kTerminal);
  d.update({Eigen::Vector4d(0.1, -0.1, 0.3, 0.1), typicalL()});
  EXPECT_GT((d.terminalWeight() - Eigen::Matrix4d(s.q.asDiagonal())).cwiseAbs().maxCoeff(), 1.0);
}

// The row layout is the one the constraint blocks are built on: every block where the
// previous ends, sizes 4N (input, state) and 4 (terminal), absent blocks empty.
TEST(Mpc, RowLayoutNamesEachBlockOnce) {
  const MpcRowLayout t = MpcRowLayout::of(MpcVariant::kTerminal, 10);
  EXPECT_EQ(t.input_lower, 40);
  EXPECT_EQ(t.state_upper, 80);
  EXPECT_EQ(t.state_lower, 120);
  EXPECT_EQ(t.terminal_upper, 160);
  EXPECT_EQ(t.terminal_lower, 164);
  EXPECT_EQ(t.rows, 168);
  EXPECT_TRUE(t.hasState());
  EXPECT_TRUE(t.hasTerminal());
  const MpcRowLayout i = MpcRowLayout::of(MpcVariant::kInput, 10);
  EXPECT_EQ(i.rows, 80);
  EXPECT_FALSE(i.hasState());
  EXPECT_FALSE(i.hasTerminal());
  EXPECT_EQ(MpcRowLayout::of(MpcVariant::kUnconstrained, 10).rows, 0);
  // The controller's G has exactly these rows, and the terminal block bounds e(k+N).
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kTerminal);
  c.update({Eigen::Vector4d(0.01, 0.0, 0.02, 0.0), typicalL()});
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  ASSERT_EQ(qp.G.rows(), t.rows);
  EXPECT_NEAR(qp.w[t.terminal_upper], s.eps_term[0] - 0.01, 1e-15);
  EXPECT_NEAR(qp.w[t.terminal_lower + 2], s.eps_term[2] + 0.02, 1e-15);
  EXPECT_EQ(qp.w[t.input_lower + 3], -s.u_min[3]);
}

// GIVEN constraints that are all inactive (small error), WHEN TC-MPC plans with the DARE
// terminal cost, THEN its first move is the infinite-horizon LQR move -K e for every
// horizon: P is the exact cost-to-go, so truncating the horizon changes nothing. With
// P = Q the first move would depend strongly on N.
TEST(Mpc, GivenInactiveConstraintsThenTcMpcFirstMoveIsTheLqrMoveWhateverTheHorizon) {
  const Eigen::Vector4d e(0.03, -0.02, 0.05, 0.02);
  const Eigen::Matrix4d B = kTs * typicalL();
  MpcSettings s = paperSettings();
  const Eigen::Matrix4d R = s.r.asDiagonal();
  Eigen::Vector4d first = Eigen::Vector4d::Zero();
  for (const int N : {1, 3, 10, 30}) {
    s.horizon = N;
    MpcController c(s, kTs, MpcVariant::kTerminal);
    const ControlOutput out = c.update({e, typicalL()});
    ASSERT_EQ(out.qp_status, qp::Status::kSolved) << "N = " << N;
    ASSERT_FALSE(out.softened) << "N = " << N;
    const Eigen::Matrix4d& P = c.terminalWeight();
    const Eigen::Matrix4d K = (R + B.transpose() * P * B).inverse() * B.transpose() * P;
    EXPECT_LT((out.u + K * e).cwiseAbs().maxCoeff(), 1e-8) << "N = " << N;
    if (N == 1) first = out.u;
    EXPECT_LT((out.u - first).cwiseAbs().maxCoeff(), 1e-8) << "N = " << N;
  }
  EXPECT_GT(first.norm(), 0.05);  // a real move, not a trivially equal zero
}

// GIVEN a Delta-u weight and a previous command u_prev != 0, WHEN planning, THEN the plan
// minimises J + sum (u_i - u_{i-1})' Rd (u_i - u_{i-1}) with u_{-1} = u_prev (zero
// gradient of the explicit cost) and the reported objective is that cost.
TEST(Mpc, WithADeltaUWeightThePlanMinimisesTheExplicitCostFromTheLastCommandSent) {
  MpcSettings s = paperSettings();
  s.horizon = 6;
  s.r_delta = Eigen::Vector4d(2.0, 1.0, 3.0, 0.5);
  MpcController c(s, kTs, MpcVariant::kUnconstrained);
  const Eigen::Matrix4d B = kTs * typicalL();
  const Eigen::Vector4d u_prev = c.update({Eigen::Vector4d(-0.5, 0.4, -1.0, -0.3), typicalL()}).u;
  ASSERT_GT(u_prev.cwiseAbs().minCoeff(), 0.05);
  const Eigen::Vector4d e(0.4, -0.3, 1.2, 0.2);
  const ControlOutput out = c.update({e, typicalL()});
  const Eigen::VectorXd U = c.plan();
  const Eigen::Matrix4d& P = c.terminalWeight();
  const double J = explicitCostWithDeltaU(U, e, B, s, P, u_prev);
  EXPECT_NEAR(out.objective, J, 1e-9 * J);
  // Central differences of the explicit cost: exact for a quadratic up to round-off.
  const double h = 1e-4;
  for (int i = 0; i < U.size(); ++i) {
    Eigen::VectorXd up = U, dn = U;
    up[i] += h;
    dn[i] -= h;
    const double g = (explicitCostWithDeltaU(up, e, B, s, P, u_prev) -
                      explicitCostWithDeltaU(dn, e, B, s, P, u_prev)) /
                     (2.0 * h);
    EXPECT_NEAR(g, 0.0, 1e-6) << "component " << i;
  }
  // The previous command matters: a fresh controller (u_prev = 0) plans differently.
  MpcController fresh(s, kTs, MpcVariant::kUnconstrained);
  fresh.update({e, typicalL()});
  EXPECT_GT((fresh.plan() - U).cwiseAbs().maxCoeff(), 1e-3);
}

// GIVEN a terminal set out of reach (softened problem), THEN each slack equals the
// largest violation of its own rows, in pixels: s_d of the state rows of dimension d (none here:
// the state bounds are loose), s_{4+d} of the terminal rows of dimension d. The softened
// problem has per-group slacks, so softening the terminal set never loosens the state
// bounds.
TEST(Mpc, GivenASoftenedSolveThenEachSlackIsTheLargestViolationOfItsOwnRows) {
  MpcSettings s = paperSettings();
  s.state_set = StateSet::kBox;  // the excess below is computed against the box
  MpcController c(s, kTs, MpcVariant::kTerminal);
  const Eigen::Vector4d e(0.2, 0.1, 2.5, 0.1);
  const ControlOutput out = c.update({e, typicalL()});
  ASSERT_TRUE(out.softened);
  ASSERT_EQ(out.qp_status, qp::Status::kSolved);
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  const int n = 4 * s.horizon;
  ASSERT_EQ(x.size(), n + 8);
  const Eigen::VectorXd E = predictedErrors(x.head(n), e, kTs * typicalL());
  Eigen::Vector4d state_excess = Eigen::Vector4d::Zero(), terminal_excess = Eigen::Vector4d::Zero();
  for (int i = 0; i < s.horizon; ++i)
    for (int d = 0; d < 4; ++d) {
      const double v = E[4 * i + d];
      state_excess[d] = std::max({state_excess[d], v - s.e_max[d], s.e_min[d] - v});
    }
  for (int d = 0; d < 4; ++d)
    terminal_excess[d] = std::max(0.0, std::abs(E[n - 4 + d]) - s.eps_term[d]);
  ASSERT_GT(terminal_excess[2], 0.1);  // a_n cannot reach eps_term in N steps
  // Slacks are in pixels at a_n = 1 m: the rows' excess in feature units times the focal
  // length (615 px in the default geometry, the same on both axes).
  const double px = ImageGeometry{}.px;
  for (int d = 0; d < 4; ++d) {
    EXPECT_NEAR(x[n + d], px * state_excess[d], 1e-6) << "state slack " << d;
    EXPECT_NEAR(x[n + 4 + d], px * terminal_excess[d], 1e-6) << "terminal slack " << d;
  }
}

// --- Visibility rows (docs/control.md) -------------------------------------

// x_n, y_n, a_n of e(k+i) for the default geometry (q* = (0, 0, 1, 0)).
Eigen::Vector4d qOf(const Eigen::Vector4d& e) { return e + ImageGeometry{}.q_star; }

TEST(Mpc, VisibilityWindowIsTheImageShrunkByTheMarginInNormalisedUnits) {
  const VisibilityWindow w = VisibilityWindow::of(ImageGeometry{}, Eigen::Vector2d(40.0, 60.0));
  EXPECT_DOUBLE_EQ(w.x_lo, (40.0 - 320.0) / 615.0);
  EXPECT_DOUBLE_EQ(w.x_hi, (640.0 - 40.0 - 320.0) / 615.0);
  EXPECT_DOUBLE_EQ(w.y_lo, (60.0 - 240.0) / 615.0);
  EXPECT_DOUBLE_EQ(w.y_hi, (480.0 - 60.0 - 240.0) / 615.0);
  EXPECT_DOUBLE_EQ(w.half_extent, 0.15);
}

// GIVEN a known e and L_u, WHEN mpc2 builds its QP with the visibility rows, THEN the
// x_n upper-bound row of stage i (row state_upper + 4(i-1)) is c'B on u(k) .. u(k+i-1)
// and 0 after, with bound -S/2 - c'q, c = (1, 0, -x_hi, 0): exactly
// x_n(k+i) <= a_n(k+i) x_hi - S/2 for the predicted e(k+i) = e + B sum_{j<i} u_j. The
// lower rows, and y, likewise.
TEST(Mpc, VisibilityRowsAreTheFormulaAtEveryHorizonStep) {
  MpcSettings s = paperSettings();
  s.horizon = 6;
  ASSERT_EQ(s.state_set, StateSet::kVisibility);  // the default
  MpcController c(s, kTs, MpcVariant::kInputState);
  const Eigen::Vector4d e(0.05, -0.04, 0.3, 0.02);
  ASSERT_EQ(c.update({e, typicalL()}).qp_status, qp::Status::kSolved);
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  const int n = 4 * s.horizon;
  const Eigen::Matrix4d B = kTs * typicalL();
  const VisibilityWindow& v = c.window();
  const Eigen::Vector4d q = qOf(e);
  // In pixels at a_n = 1 m: x rows times px, y rows times py (615 both).
  const ImageGeometry g;
  const Eigen::RowVector4d cx_up = g.px * Eigen::RowVector4d(1.0, 0.0, -v.x_hi, 0.0),
                           cx_lo = g.px * Eigen::RowVector4d(-1.0, 0.0, v.x_lo, 0.0),
                           cy_up = g.py * Eigen::RowVector4d(0.0, 1.0, -v.y_hi, 0.0),
                           cy_lo = g.py * Eigen::RowVector4d(0.0, -1.0, v.y_lo, 0.0);
  const double scale[] = {g.px, g.px, g.py, g.py};
  int k_row = 0;
  const MpcRowLayout& l = c.rows();
  for (int i = 1; i <= s.horizon; ++i) {
    const int up = l.state_upper + 4 * (i - 1), lo = l.state_lower + 4 * (i - 1);
    const std::pair<int, Eigen::RowVector4d> rows[] = {
        {up, cx_up}, {lo, cx_lo}, {up + 1, cy_up}, {lo + 1, cy_lo}};
    k_row = 0;
    for (const auto& [r, cr] : rows) {
      for (int j = 0; j < s.horizon; ++j) {
        const Eigen::RowVector4d want =
            j < i ? Eigen::RowVector4d(cr * B) : Eigen::RowVector4d::Zero();
        EXPECT_LT((qp.G.block(r, 4 * j, 1, 4) - want).cwiseAbs().maxCoeff(), 1e-12)
            << "row " << r << " stage " << i << " block " << j;
      }
      EXPECT_NEAR(qp.w[r], -scale[k_row++] * v.half_extent - cr.dot(q), 1e-12) << "row " << r;
    }
    // a_n and theta keep the box.
    EXPECT_NEAR(qp.w[up + 2], s.e_max[2] - e[2], 1e-15);
    EXPECT_NEAR(qp.w[lo + 3], e[3] - s.e_min[3], 1e-15);
  }
  ASSERT_EQ(qp.G.cols(), n);
  // And the plan satisfies them: every predicted corner inside the window.
  const Eigen::VectorXd E = predictedErrors(c.plan(), e, B);
  for (int i = 0; i < s.horizon; ++i) {
    const Eigen::Vector4d qi = qOf(E.segment<4>(4 * i));
    EXPECT_LE(qi[0] + v.half_extent, qi[2] * v.x_hi + 1e-9);
    EXPECT_GE(qi[0] - v.half_extent, qi[2] * v.x_lo - 1e-9);
  }
}

// GIVEN the tag's right edge exactly on the window's edge while far away (a_n = 2), and a
// weighting that closes the distance fast (the window edge a_n x_hi - S/2 then moves in
// faster than x_n does), WHEN mpc1 plans, THEN its predicted x_n leaves the window; WHEN
// mpc2 and tcmpc plan, THEN x_n(k+i) stays inside at every step i = 1..N, without
// softening.
TEST(Mpc, GivenTheTagAtTheWindowEdgeThenThePlannedXnStaysInside) {
  MpcSettings s = paperSettings();
  s.q = Eigen::Vector4d(1.0, 1.0, 50.0, 1.0);
  const VisibilityWindow v = VisibilityWindow::of(ImageGeometry{}, s.visibility_margin_px);
  const double a_n = 2.0;
  const Eigen::Vector4d e(a_n * v.x_hi - v.half_extent, 0.0, a_n - 1.0, 0.0);  // q - q*
  const Eigen::Matrix4d B = kTs * typicalL();
  const auto worst = [&](const Eigen::VectorXd& U) {  // largest x_n - (a_n x_hi - S/2)
    const Eigen::VectorXd E = predictedErrors(U, e, B);
    double w = -1e9;
    for (int i = 0; i < s.horizon; ++i) {
      const Eigen::Vector4d qi = qOf(E.segment<4>(4 * i));
      w = std::max(w, qi[0] + v.half_extent - qi[2] * v.x_hi);
    }
    return w;
  };
  MpcController free(s, kTs, MpcVariant::kInput);
  ASSERT_EQ(free.update({e, typicalL()}).qp_status, qp::Status::kSolved);
  ASSERT_GT(worst(free.plan()), 0.01);  // precondition: without the rows the tag leaves
  for (const MpcVariant var : {MpcVariant::kInputState, MpcVariant::kTerminal}) {
    MpcSettings sv = s;
    sv.eps_term = Eigen::Vector4d::Constant(10.0);  // keep tcmpc's terminal set out of play
    MpcController c(sv, kTs, var);
    const ControlOutput out = c.update({e, typicalL()});
    ASSERT_EQ(out.qp_status, qp::Status::kSolved);
    EXPECT_FALSE(out.softened);
    EXPECT_LE(worst(c.plan()), 1e-8) << static_cast<int>(var);
    EXPECT_GT((c.plan() - free.plan()).cwiseAbs().maxCoeff(), 0.01);
  }
}

// GIVEN the tag already well past the window edge (no plan within the input bounds can
// bring it back in one step), WHEN mpc2 plans, THEN the QP is softened, not infeasible:
// a solved, bounded command that moves the tag back towards the centre.
TEST(Mpc, GivenTheTagOutsideTheWindowThenSoftenedAndMovingBackIn) {
  MpcSettings s = paperSettings();
  MpcController c(s, kTs, MpcVariant::kInputState);
  const VisibilityWindow& v = c.window();
  const Eigen::Vector4d e(1.0 * v.x_hi - v.half_extent + 0.2, 0.0, 0.0, 0.0);
  const ControlOutput out = c.update({e, typicalL()});
  EXPECT_EQ(out.qp_status, qp::Status::kSolved);
  EXPECT_TRUE(out.softened);
  EXPECT_LE((out.u - s.u_max).maxCoeff(), 0.0);
  EXPECT_GE((out.u - s.u_min).minCoeff(), 0.0);
  const Eigen::Vector4d e1 = e + kTs * typicalL() * out.u;
  EXPECT_LT(e1[0] - e1[2] * v.x_hi, e[0] - e[2] * v.x_hi - 0.01);
}

// GIVEN state_set = box, THEN the x_n rows are the paper's e_x <= e_max_x again; the
// names of both sets come from the one table; a negative margin is a config error that
// names the key; a margin that hides the desired view is rejected at construction.
TEST(Mpc, BoxAndVisibilityAreSelectableAndValidated) {
  MpcSettings s = paperSettings();
  s.state_set = StateSet::kBox;
  MpcController box(s, kTs, MpcVariant::kInputState);
  const Eigen::Vector4d e(0.05, -0.04, 0.3, 0.02);
  box.update({e, typicalL()});
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(box.lastQp(&qp, &x, &info));
  const Eigen::Matrix4d B = kTs * typicalL();
  const int up = box.rows().state_upper;
  EXPECT_LT((qp.G.block(up, 0, 1, 4) - B.row(0)).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_NEAR(qp.w[up], s.e_max[0] - e[0], 1e-15);
  EXPECT_EQ(std::string(common::enumName(StateSet::kBox)), "box");
  EXPECT_EQ(common::enumFromName<StateSet>("visibility"), StateSet::kVisibility);
  MpcSettings bad;
  bad.visibility_margin_px = Eigen::Vector2d(-1.0, 0.0);
  const auto errors = common::validate(bad, "control.mpc");
  ASSERT_FALSE(errors.empty());
  EXPECT_NE(errors.front().find("control.mpc.visibility_margin_px"), std::string::npos);
  MpcSettings hidden;
  hidden.visibility_margin_px = Eigen::Vector2d(10.0, 200.0);  // 80 px of rows left < 185
  EXPECT_THROW(MpcController(hidden, kTs, MpcVariant::kTerminal), std::invalid_argument);
  hidden.state_set = StateSet::kBox;
  EXPECT_NO_THROW(MpcController(hidden, kTs, MpcVariant::kTerminal));
  EXPECT_NO_THROW(MpcController(hidden, kTs, MpcVariant::kInput));
}

// --- Speed polytope (input_set = speed_polytope) ----------------------

// The vertices of {v : n_j'v <= b_j}: every point where three faces meet that satisfies
// all the others, each listed once.
std::vector<Eigen::Vector3d> verticesOf(const SpeedPolytope& p) {
  std::vector<Eigen::Vector3d> out;
  const int F = SpeedPolytope::kFaces;
  for (int a = 0; a < F; ++a)
    for (int b = a + 1; b < F; ++b)
      for (int c = b + 1; c < F; ++c) {
        Eigen::Matrix3d A;
        A << p.normals.row(a), p.normals.row(b), p.normals.row(c);
        if (std::abs(A.determinant()) < 1e-9) continue;
        const Eigen::Vector3d v =
            A.partialPivLu().solve(Eigen::Vector3d(p.offsets[a], p.offsets[b], p.offsets[c]));
        if ((p.normals * v - p.offsets).maxCoeff() > 1e-12) continue;
        bool seen = false;
        for (const Eigen::Vector3d& u : out) seen = seen || (u - v).norm() < 1e-9;
        if (!seen) out.push_back(v);
      }
  return out;
}

// Exact volume of the polytope: sum over faces of area * offset / 3 (pyramids from the
// origin), each face the polygon of its tight vertices ordered around their centroid.
double volumeOf(const SpeedPolytope& p, const std::vector<Eigen::Vector3d>& vertices) {
  double volume = 0.0;
  for (int j = 0; j < SpeedPolytope::kFaces; ++j) {
    const Eigen::Vector3d n = p.normals.row(j).transpose();
    std::vector<Eigen::Vector3d> face;
    for (const Eigen::Vector3d& v : vertices)
      if (std::abs(n.dot(v) - p.offsets[j]) < 1e-12) face.push_back(v);
    if (face.size() < 3) continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& v : face) c += v / static_cast<double>(face.size());
    const Eigen::Vector3d e1 = (face[0] - c).normalized(), e2 = n.cross(e1);
    std::sort(face.begin(), face.end(), [&](const Eigen::Vector3d& x, const Eigen::Vector3d& y) {
      return std::atan2((x - c).dot(e2), (x - c).dot(e1)) <
             std::atan2((y - c).dot(e2), (y - c).dot(e1));
    });
    double area = 0.0;
    for (size_t k = 0; k < face.size(); ++k)
      area += 0.5 * n.dot((face[k] - c).cross(face[(k + 1) % face.size()] - c));
    volume += area * p.offsets[j] / 3.0;
  }
  return volume;
}

// How far the polytope reaches along the unit direction d: min_j b_j / (n_j'd), n_j'd > 0.
double reachAlong(const SpeedPolytope& p, const Eigen::Vector3d& d) {
  double r = std::numeric_limits<double>::infinity();
  for (int j = 0; j < SpeedPolytope::kFaces; ++j) {
    const double c = p.normals.row(j).dot(d);
    if (c > 0.0) r = std::min(r, p.offsets[j] / c);
  }
  return r;
}

// GIVEN max_speed = 1.3 m/s, THEN the polytope is what mpc.h says: 12 unit normals
// (0, +-phi, +-1)/|.| and cyclic permutations, offsets rho (1 - margin) max_speed with
// rho = phi^2 / sqrt(3 (phi^2 + 1)); 20 vertices, three faces at each, five on each face,
// all on the sphere of radius (1 - margin) max_speed (inside the limiter's ball, none short
// of it); volume kVolumeFraction of that sphere's ball; reach rho R along the normals (the
// worst case), phi/sqrt(3) R along the axes, R along the cube diagonals.
TEST(SpeedPolytope, IsTheDodecahedronInscribedInTheLimitersBallThatTheHeaderDescribes) {
  const double max_speed = 1.3;
  const SpeedPolytope p = SpeedPolytope::of(max_speed);
  const double phi = 0.5 * (1.0 + std::sqrt(5.0));
  const double rho = phi * phi / std::sqrt(3.0 * (phi * phi + 1.0));
  EXPECT_NEAR(SpeedPolytope::kInradiusRatio, rho, 1e-15);
  const double R = (1.0 - SpeedPolytope::kRoundingMargin) * max_speed;  // circumradius
  for (int j = 0; j < SpeedPolytope::kFaces; ++j) {
    const Eigen::Vector3d n = p.normals.row(j).transpose();
    EXPECT_NEAR(n.norm(), 1.0, 1e-15) << "face " << j;
    EXPECT_NEAR(p.offsets[j], rho * R, 1e-15) << "face " << j;
    // (0, +-phi, +-1) up to a cyclic permutation: one zero, then phi and 1 in cyclic order.
    const Eigen::Vector3d a = n.cwiseAbs() * std::sqrt(phi * phi + 1.0);
    int zero = -1;
    for (int d = 0; d < 3; ++d)
      if (a[d] < 1e-12) zero = d;
    ASSERT_GE(zero, 0) << "face " << j << ": " << n.transpose();
    EXPECT_NEAR(a[(zero + 1) % 3], phi, 1e-12) << "face " << j;
    EXPECT_NEAR(a[(zero + 2) % 3], 1.0, 1e-12) << "face " << j;
    for (int k = 0; k < j; ++k) EXPECT_GT((p.normals.row(k) - p.normals.row(j)).norm(), 0.1);
  }
  const std::vector<Eigen::Vector3d> vertices = verticesOf(p);
  ASSERT_EQ(vertices.size(), 20u);
  for (const Eigen::Vector3d& v : vertices) {
    EXPECT_LE(v.norm(), max_speed) << v.transpose();
    EXPECT_NEAR(v.norm(), R, 1e-12) << v.transpose();
    EXPECT_EQ(((p.normals * v - p.offsets).array().abs() < 1e-12).count(), 3) << v.transpose();
  }
  for (int j = 0; j < SpeedPolytope::kFaces; ++j) {
    int on_face = 0;
    for (const Eigen::Vector3d& v : vertices)
      on_face += std::abs(p.normals.row(j).dot(v) - p.offsets[j]) < 1e-12;
    EXPECT_EQ(on_face, 5) << "face " << j;
  }
  const double ball = 4.0 / 3.0 * std::acos(-1.0) * R * R * R;
  EXPECT_NEAR(volumeOf(p, vertices) / ball, SpeedPolytope::kVolumeFraction, 1e-12);
  EXPECT_NEAR(SpeedPolytope::kVolumeFraction, 0.66491, 1e-5);  // the README's figure
  for (int j = 0; j < SpeedPolytope::kFaces; ++j)
    EXPECT_NEAR(reachAlong(p, p.normals.row(j).transpose()), rho * R, 1e-12);
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(reachAlong(p, Eigen::Vector3d::Unit(d)), phi / std::sqrt(3.0) * R, 1e-12);
    EXPECT_NEAR(reachAlong(p, -Eigen::Vector3d::Unit(d)), phi / std::sqrt(3.0) * R, 1e-12);
  }
  EXPECT_NEAR(reachAlong(p, Eigen::Vector3d(1.0, -1.0, 1.0).normalized()), R, 1e-12);
  // No direction reaches less than rho R (the worst case) or more than R (the ball).
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int t = 0; t < 2000; ++t) {
    const Eigen::Vector3d d = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    const double r = reachAlong(p, d);
    EXPECT_GE(r, rho * R - 1e-12);
    EXPECT_LE(r, R + 1e-12);
  }
  EXPECT_THROW(SpeedPolytope::of(0.0), std::invalid_argument);
  EXPECT_THROW(SpeedPolytope::of(std::nan("")), std::invalid_argument);
}

// The rows of the layout: the speed block follows the input box, 12 rows per stage, and
// shifts by one stage (12 rows) for the warm start; the box layout is unchanged.
TEST(SpeedPolytope, RowLayoutPutsTwelveRowsPerStageAfterTheInputBox) {
  const MpcRowLayout t = MpcRowLayout::of(MpcVariant::kTerminal, 10, InputSet::kSpeedPolytope);
  EXPECT_EQ(t.input_lower, 40);
  EXPECT_EQ(t.input_speed, 80);
  EXPECT_EQ(t.speed_faces, 12);
  EXPECT_EQ(t.state_upper, 200);
  EXPECT_EQ(t.state_lower, 240);
  EXPECT_EQ(t.staged, 280);
  EXPECT_EQ(t.terminal_upper, 280);
  EXPECT_EQ(t.rows, 288);
  EXPECT_TRUE(t.hasSpeed());
  const MpcRowLayout i = MpcRowLayout::of(MpcVariant::kInput, 10, InputSet::kSpeedPolytope);
  EXPECT_EQ(i.rows, 200);
  EXPECT_EQ(i.staged, 200);
  EXPECT_FALSE(i.hasState());
  EXPECT_EQ(MpcRowLayout::of(MpcVariant::kUnconstrained, 10, InputSet::kSpeedPolytope).rows, 0);
  const MpcRowLayout b = MpcRowLayout::of(MpcVariant::kTerminal, 10, InputSet::kBox);
  EXPECT_FALSE(b.hasSpeed());
  EXPECT_EQ(b.input_speed, b.state_upper);
  EXPECT_EQ(b.rows, 168);
  // Warm-start shift: stage i -> i-1 in every staged block, stage 0 consumed, rest kept.
  EXPECT_EQ(t.shiftedOneStage(t.input_speed + 12 * 3 + 5), t.input_speed + 12 * 2 + 5);
  EXPECT_EQ(t.shiftedOneStage(t.input_speed + 11), -1);
  EXPECT_EQ(t.shiftedOneStage(t.input_lower + 4 * 9 + 2), t.input_lower + 4 * 8 + 2);
  EXPECT_EQ(t.shiftedOneStage(t.input_lower + 3), -1);
  EXPECT_EQ(t.shiftedOneStage(t.state_upper + 4 * 1), t.state_upper);
  EXPECT_EQ(t.shiftedOneStage(t.state_lower + 1), -1);
  EXPECT_EQ(t.shiftedOneStage(t.terminal_lower + 2), t.terminal_lower + 2);
  EXPECT_EQ(t.shiftedOneStage(t.rows + 3), t.rows + 3);  // slack rows of the softened QP
  for (int r = 0; r < b.rows; ++r) {  // the box layout: the blocks are n = 40 rows long
    const int n = 40, block = r / n, idx = r % n;
    const int want = r >= b.staged ? r : (idx < 4 ? -1 : block * n + idx - 4);
    EXPECT_EQ(b.shiftedOneStage(r), want) << "row " << r;
  }
}

// --- Rate rows (control.mpc.du_max) ---------------------------------------------------

// GIVEN du_max > 0, THEN the layout has 4N rate rows of each sign after the speed rows,
// they shift by one stage, and a step of mpc2 and tcmpc that the softened problem answers
// keeps every |u(k+i) - u(k+i-1)| within du_max (u(k-1) the last command) while the same
// controller without the rows jumps by more; all zero is no rows, a mixed vector an error.
TEST(Mpc, GivenARateBoundThenEveryPlannedStepMovesByAtMostDuMax) {
  const MpcRowLayout l = MpcRowLayout::of(MpcVariant::kTerminal, 10, InputSet::kBox, true);
  EXPECT_TRUE(l.hasRate());
  EXPECT_EQ(l.rate_upper, 80);
  EXPECT_EQ(l.rate_lower, 120);
  EXPECT_EQ(l.state_upper, 160);
  EXPECT_EQ(l.rows, 248);
  EXPECT_EQ(l.shiftedOneStage(l.rate_lower + 4 * 5 + 1), l.rate_lower + 4 * 4 + 1);
  EXPECT_EQ(l.shiftedOneStage(l.rate_upper + 2), -1);
  EXPECT_FALSE(MpcRowLayout::of(MpcVariant::kTerminal, 10).hasRate());
  MpcSettings s = paperSettings();
  s.du_max = Eigen::Vector4d(0.1, 0.1, 0.1, 0.3);
  for (const MpcVariant var : {MpcVariant::kInputState, MpcVariant::kTerminal}) {
    MpcController c(s, kTs, var), free(paperSettings(), kTs, var);
    const Eigen::Vector4d e0(0.05, 0.02, 0.4, 0.1), e1(0.6, -0.4, 1.5, 0.6);  // e1: softened
    Eigen::Vector4d u_prev = c.update({e0, typicalL()}).u;
    free.update({e0, typicalL()});
    const ControlOutput out = c.update({e1, typicalL()});
    const ControlOutput jump = free.update({e1, typicalL()});
    ASSERT_EQ(out.qp_status, qp::Status::kSolved);
    EXPECT_TRUE(out.softened);
    double worst = 0.0;
    for (int i = 0; i < s.horizon; ++i) {
      const Eigen::Vector4d u = c.plan().segment<4>(4 * i);
      worst = std::max(worst, ((u - u_prev).cwiseAbs() - s.du_max).maxCoeff());
      u_prev = u;
    }
    EXPECT_LE(worst, 1e-9) << static_cast<int>(var);
    EXPECT_GT((jump.u - out.u).cwiseAbs().maxCoeff(), 0.2) << static_cast<int>(var);
  }
  MpcSettings mixed;
  mixed.du_max = Eigen::Vector4d(0.1, 0.0, 0.1, 0.1);
  const auto errors = common::validate(mixed, "control.mpc");
  ASSERT_FALSE(errors.empty());
  EXPECT_NE(errors.front().find("control.mpc.du_max"), std::string::npos) << errors.front();
}

// GIVEN tcmpc with the speed polytope of limiter.max_speed = 0.8, WHEN it builds its QP,
// THEN row input_speed + 12 i + j is face j on (vx, vy, vz) of stage i and zero elsewhere,
// with bound b_j; and in the softened problem these rows have no slack (they stay hard)
// while the state and terminal rows do.
TEST(SpeedPolytope, TheSpeedRowsAreTheFacesOnEveryStageAndStayHardWhenSoftened) {
  MpcSettings s = paperSettings();
  s.input_set = InputSet::kSpeedPolytope;
  LimiterSettings lim;
  lim.max_speed = 0.8;
  MpcController c(s, kTs, MpcVariant::kTerminal, ImageGeometry{}, lim);
  const SpeedPolytope p = SpeedPolytope::of(0.8);
  EXPECT_EQ(c.speedPolytope().offsets, p.offsets);
  const Eigen::Vector4d e(0.2, 0.1, 2.5, 0.1);  // a_n far outside eps_term: softened
  const ControlOutput out = c.update({e, typicalL()});
  ASSERT_EQ(out.qp_status, qp::Status::kSolved);
  ASSERT_TRUE(out.softened);
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  const MpcRowLayout& l = c.rows();
  const int n = 4 * s.horizon;
  ASSERT_EQ(qp.G.cols(), n + 8);
  for (int i = 0; i < s.horizon; ++i)
    for (int j = 0; j < SpeedPolytope::kFaces; ++j) {
      const int r = l.input_speed + SpeedPolytope::kFaces * i + j;
      Eigen::RowVectorXd want = Eigen::RowVectorXd::Zero(n + 8);
      want.segment<3>(4 * i) = p.normals.row(j);
      EXPECT_EQ(qp.G.row(r), want) << "stage " << i << " face " << j;
      EXPECT_EQ(qp.w[r], p.offsets[j]);
    }
  // State rows have a slack (x: visibility, already in pixels), terminal rows one in pixels.
  EXPECT_EQ(qp.G.block(l.state_upper, n, 1, 8).cwiseAbs().sum(), 1.0);
  EXPECT_DOUBLE_EQ(qp.G.block(l.terminal_upper, n, 1, 8).cwiseAbs().sum(), 1.0 / ImageGeometry{}.px);
  EXPECT_LE((qp.G * x - qp.w).maxCoeff(), 1e-9);
  for (int i = 0; i < s.horizon; ++i)
    EXPECT_LE(c.plan().segment<3>(4 * i).norm(), 0.8) << "stage " << i;
  EXPECT_GT(out.u.head<3>().norm(), 0.6);  // moving, at close to the bound
}

// GIVEN random (seeded) errors and interaction matrices, WHEN mpc1, mpc2 and tcmpc plan
// with input_set = speed_polytope and the limiter's max_speed (1 and 0.7 m/s, through
// makeController, as the pipeline builds them), THEN every u(k+i) of every plan has
// |v| <= max_speed and stays in the box; WHEN they plan with the box on the same inputs,
// THEN some plans leave the ball (so this test can tell the two apart).
TEST(SpeedPolytope, GivenRandomProblemsThenEveryPlannedInputIsInsideTheLimitersBall) {
  std::mt19937 rng(20260);
  std::uniform_real_distribution<double> ex(-0.5, 0.5), ea(-0.6, 2.5), pert(-0.4, 0.4);
  for (const ControllerKind kind :
       {ControllerKind::kMpc1, ControllerKind::kMpc2, ControllerKind::kTcmpc}) {
    for (const double max_speed : {1.0, 0.7}) {
      ControlSettings cs;
      cs.controller = kind;
      cs.mpc = paperSettings();  // random e and L: no rate bound to hold the plan back
      cs.mpc.input_set = InputSet::kSpeedPolytope;
      LimiterSettings lim;
      lim.max_speed = max_speed;
      ControlSettings cb = cs;
      cb.mpc.input_set = InputSet::kBox;
      const auto poly = makeController(cs, ImageGeometry{}, lim);
      const auto box = makeController(cb, ImageGeometry{}, lim);
      const auto& mp = dynamic_cast<const MpcController&>(*poly);
      const auto& mb = dynamic_cast<const MpcController&>(*box);
      ASSERT_TRUE(mp.rows().hasSpeed());
      ASSERT_FALSE(mb.rows().hasSpeed());
      int box_outside = 0, softened = 0;
      for (int t = 0; t < 150; ++t) {
        Eigen::Matrix4d L = typicalL();
        for (int i = 0; i < 4; ++i)
          for (int j = 0; j < 4; ++j) L(i, j) += pert(rng);
        const Eigen::Vector4d e(ex(rng), ex(rng), ea(rng), ex(rng));
        if (t % 10 == 0) poly->reset();  // cold starts too
        const ControlOutput out = poly->update({e, L});
        const std::string where = std::string(common::enumName(kind)) + " max_speed " +
                                  std::to_string(max_speed) + " case " + std::to_string(t);
        ASSERT_EQ(out.status, ControlStatus::kOk) << where;
        softened += out.softened;
        EXPECT_LE(out.bound_excess, 1e-9) << where;
        for (int i = 0; i < cs.mpc.horizon; ++i) {
          const Eigen::Vector4d u = mp.plan().segment<4>(4 * i);
          EXPECT_LE(u.head<3>().norm(), max_speed + 1e-9) << where << " stage " << i;
          EXPECT_TRUE((u.array() <= cs.mpc.u_max.array()).all()) << where << " stage " << i;
          EXPECT_TRUE((u.array() >= cs.mpc.u_min.array()).all()) << where << " stage " << i;
        }
        // The limiter leaves the command as it is.
        EXPECT_FALSE(limitCommand(out.u, lim).scaled) << where;
        box->update({e, L});
        bool outside = false;
        for (int i = 0; i < cs.mpc.horizon; ++i)
          outside = outside || mb.plan().segment<3>(4 * i).norm() > max_speed + 1e-3;
        box_outside += outside;
      }
      EXPECT_GT(box_outside, 10) << common::enumName(kind) << " " << max_speed;
      if (kind == ControllerKind::kTcmpc) {
        EXPECT_GT(softened, 0) << max_speed;  // the soft path was exercised
      }
    }
  }
}

// GIVEN an iteration cap of one step, so that the capped iterate is still outside the
// polytope, THEN bound_excess is its largest face excess (as recorded in the QP's x), and
// every u(k+i) sent is first clamped to the box, then scaled towards zero onto the
// polytope: on a face or inside, never outside the limiter's ball.
TEST(SpeedPolytope, ACappedIterateOutsideThePolytopeIsScaledOntoItAndItsExcessReported) {
  MpcSettings s = paperSettings();
  s.max_iterations = 1;
  s.input_set = InputSet::kSpeedPolytope;
  MpcController c(s, kTs, MpcVariant::kInput);
  const ControlOutput out = c.update({Eigen::Vector4d(2.0, -2.0, 3.0, 1.0), typicalL()});
  ASSERT_EQ(out.qp_status, qp::Status::kMaxIterations);
  qp::Problem qp;
  Eigen::VectorXd x;
  qp::Info info;
  ASSERT_TRUE(c.lastQp(&qp, &x, &info));
  const SpeedPolytope& p = c.speedPolytope();
  const Eigen::Vector3d v0 = x.head<3>();
  const double excess = (p.normals * v0 - p.offsets).maxCoeff();
  ASSERT_GT(excess, 0.01);  // the capped iterate is outside the polytope
  EXPECT_GE(out.bound_excess, excess);
  int scaled = 0;
  for (int i = 0; i < s.horizon; ++i) {
    Eigen::Vector4d clamped = x.segment<4>(4 * i).cwiseMin(s.u_max).cwiseMax(s.u_min);
    const Eigen::Vector4d u = c.plan().segment<4>(4 * i);
    EXPECT_LE((p.normals * u.head<3>() - p.offsets).maxCoeff(), 1e-15) << "stage " << i;
    EXPECT_LE(u.head<3>().norm(), 1.0) << "stage " << i;
    EXPECT_EQ(u[3], clamped[3]);  // the yaw rate keeps its box only
    // Same direction as the clamped iterate, scaled by k <= 1 onto a face.
    const double k = u.head<3>().norm() / clamped.head<3>().norm();
    EXPECT_LE(k, 1.0);
    EXPECT_LT((u.head<3>() - k * clamped.head<3>()).norm(), 1e-12) << "stage " << i;
    if (k < 1.0) {
      ++scaled;
      EXPECT_NEAR((p.normals * u.head<3>() - p.offsets).maxCoeff(), 0.0, 1e-15);
    }
  }
  EXPECT_GT(scaled, 0);
  EXPECT_EQ(out.u, c.plan().head<4>());
}

// GIVEN the plain `mpc` (no constraints, closed form), THEN input_set changes nothing.
TEST(SpeedPolytope, TheUnconstrainedMpcIgnoresTheInputSet) {
  MpcSettings s = paperSettings();
  s.input_set = InputSet::kSpeedPolytope;
  MpcController a(s, kTs, MpcVariant::kUnconstrained),
      b(paperSettings(), kTs, MpcVariant::kUnconstrained);
  const Eigen::Vector4d e(2.0, -2.0, 3.0, 1.0);
  EXPECT_EQ(a.update({e, typicalL()}).u, b.update({e, typicalL()}).u);
  EXPECT_GT(a.plan().head<3>().norm(), 1.0);
  EXPECT_EQ(a.rows().rows, 0);
  EXPECT_EQ(std::string(common::enumName(InputSet::kSpeedPolytope)), "speed_polytope");
  EXPECT_EQ(common::enumFromName<InputSet>("box"), InputSet::kBox);
}

}  // namespace
}  // namespace tcmpc::control
