// Tests of the Goldfarb-Idnani QP solver: planted KKT points, degenerate and ill-conditioned
// data, infeasibility, equalities, warm start, iteration cap, and a cross-check against
// ViSP's vpQuadProg.
#include "tcmpc/qp/qp.h"

#include <gtest/gtest.h>
#include <visp3/core/vpColVector.h>
#include <visp3/core/vpMatrix.h>
#include <visp3/core/vpQuadProg.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "tcmpc/testing/random.h"

namespace tcmpc::qp {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using Eigen::VectorXi;

using tcmpc::testing::gaussian;

VectorXd gaussianVec(std::mt19937& rng, int n) { return gaussian(rng, n, 1); }

double uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// Symmetric positive definite with eigenvalues log-spaced in [1, cond].
MatrixXd spd(std::mt19937& rng, int n, double cond) {
  const MatrixXd Q = Eigen::HouseholderQR<MatrixXd>(gaussian(rng, n, n)).householderQ();
  VectorXd ev(n);
  for (int i = 0; i < n; ++i) ev[i] = std::pow(cond, n > 1 ? double(i) / (n - 1) : 0.0);
  MatrixXd H = Q * ev.asDiagonal() * Q.transpose();
  return 0.5 * (H + H.transpose());
}

struct Planted {
  Problem p;
  VectorXd x;
  VectorXd lambda;
  VectorXd mu;
  std::vector<int> active;
  double objective{0.0};
};

// KKT point by construction: x*, lambda* > 0 on `k` random rows (made tight), slack in
// [0.1, 1] on the others, mu* random, f = -H x* - G' lambda* - A' mu*.
Planted plant(std::mt19937& rng, int n, int m, int k, int me, double cond) {
  Planted s;
  s.p.H = spd(rng, n, cond);
  s.p.G = gaussian(rng, m, n);
  s.p.A = gaussian(rng, me, n);
  s.x = gaussianVec(rng, n);
  s.lambda = VectorXd::Zero(m);
  std::vector<int> rows(m);
  std::iota(rows.begin(), rows.end(), 0);
  std::shuffle(rows.begin(), rows.end(), rng);
  s.active.assign(rows.begin(), rows.begin() + k);
  std::sort(s.active.begin(), s.active.end());
  s.p.w = s.p.G * s.x;
  for (int i = 0; i < m; ++i) {
    if (std::binary_search(s.active.begin(), s.active.end(), i)) {
      s.lambda[i] = uniform(rng, 0.1, 1.0);
    } else {
      s.p.w[i] += uniform(rng, 0.1, 1.0);
    }
  }
  s.mu = gaussianVec(rng, me);
  s.p.b = s.p.A * s.x;
  s.p.f = -s.p.H * s.x - s.p.G.transpose() * s.lambda - s.p.A.transpose() * s.mu;
  s.objective = 0.5 * s.x.dot(s.p.H * s.x) + s.p.f.dot(s.x);
  return s;
}

// Independent check, from the returned vectors (not from Info), of what holds for every
// iterate the solver returns, a capped one (kMaxIterations) included: stationarity, dual
// sign and complementarity. Info's dual residual and complementarity must be these.
void expectDualFeasible(const Problem& p, const QpSolver& solver, double tol) {
  const VectorXd& x = solver.x();
  const VectorXd& l = solver.lambda();
  VectorXd stat = p.H * x + p.f + p.G.transpose() * l;
  if (p.A.rows() > 0) stat += p.A.transpose() * solver.mu();
  EXPECT_LE(stat.lpNorm<Eigen::Infinity>(), tol) << "stationarity";
  EXPECT_GE(l.minCoeff(), 0.0) << "dual sign";
  const double comp = l.cwiseProduct(p.G * x - p.w).lpNorm<Eigen::Infinity>();
  EXPECT_LE(comp, tol) << "complementarity";
  EXPECT_NEAR(solver.info().dual_residual, stat.lpNorm<Eigen::Infinity>(), 1e-12 + 1e-6 * tol);
  EXPECT_NEAR(solver.info().complementarity, comp, 1e-12 + 1e-6 * tol);
}

// Independent KKT check: expectDualFeasible plus primal feasibility; Info's primal residual
// must be the one computed here.
void expectKkt(const Problem& p, const QpSolver& solver, double tol) {
  expectDualFeasible(p, solver, tol);
  const VectorXd& x = solver.x();
  double primal = std::max(0.0, (p.G * x - p.w).maxCoeff());
  EXPECT_LE(primal, tol) << "primal";
  if (p.A.rows() > 0) {
    const double eq = (p.A * x - p.b).lpNorm<Eigen::Infinity>();
    EXPECT_LE(eq, tol) << "equality";
    primal = std::max(primal, eq);
  }
  EXPECT_NEAR(solver.info().primal_residual, primal, 1e-12 + 1e-6 * tol);
}

TEST(QpStatus, ToString) {
  EXPECT_STREQ(toString(Status::kSolved), "Solved");
  EXPECT_STREQ(toString(Status::kInfeasible), "Infeasible");
  EXPECT_STREQ(toString(Status::kMaxIterations), "MaxIterations");
  EXPECT_STREQ(toString(Status::kNonConvex), "NonConvex");
  EXPECT_STREQ(toString(Status::kInvalid), "Invalid");
  EXPECT_STREQ(toString(Status::kNotRun), "NotRun");
}

TEST(QpSolver, NotRunBeforeTheFirstSolve) {
  QpSolver s(3, 2);
  EXPECT_EQ(s.info().status, Status::kNotRun);
  EXPECT_EQ(s.info().iterations, 0);
  EXPECT_EQ(s.activeSet().size(), 0);
  EXPECT_EQ(s.x(), VectorXd::Zero(3));
  EXPECT_EQ(Info{}.status, Status::kNotRun);
}

TEST(QpSolver, BadSetupThrows) {
  EXPECT_THROW(QpSolver(0, 3), std::invalid_argument);
  EXPECT_THROW(QpSolver(2, -1), std::invalid_argument);
  EXPECT_THROW(QpSolver(2, 1, -1), std::invalid_argument);
  Settings bad;
  bad.max_iterations = 0;
  EXPECT_THROW(QpSolver(2, 1, 0, bad), std::invalid_argument);
  QpSolver s(2, 1);
  const MatrixXd H = MatrixXd::Identity(2, 2);
  EXPECT_THROW(
      s.solve(MatrixXd::Identity(3, 3), VectorXd::Zero(2), MatrixXd::Zero(1, 2), VectorXd::Zero(1)),
      std::invalid_argument);
  EXPECT_THROW(s.solve(H, VectorXd::Zero(3), MatrixXd::Zero(1, 2), VectorXd::Zero(1)),
               std::invalid_argument);
  EXPECT_THROW(s.solve(H, VectorXd::Zero(2), MatrixXd::Zero(2, 2), VectorXd::Zero(1)),
               std::invalid_argument);
  EXPECT_THROW(s.solve(H, VectorXd::Zero(2), MatrixXd::Zero(1, 2), VectorXd::Zero(2)),
               std::invalid_argument);
  QpSolver with_eq(2, 1, 1);
  EXPECT_THROW(with_eq.solve(H, VectorXd::Zero(2), MatrixXd::Zero(1, 2), VectorXd::Zero(1)),
               std::invalid_argument);
  try {
    s.solve(H, VectorXd::Zero(2), MatrixXd::Zero(1, 3), VectorXd::Zero(1));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("G is 1x3, expected 1x2"), std::string::npos);
  }
}

TEST(QpSolver, UnconstrainedAndSimpleBound) {
  // min 1/2 |x|^2 - [1 1]' x  s.t. x0 <= 0.5: x = (0.5, 1), lambda = 0.5.
  QpSolver s(2, 1);
  MatrixXd G(1, 2);
  G << 1, 0;
  VectorXd w(1);
  w << 0.5;
  ASSERT_EQ(s.solve(MatrixXd::Identity(2, 2), VectorXd::Constant(2, -1.0), G, w), Status::kSolved);
  EXPECT_NEAR(s.x()[0], 0.5, 1e-15);
  EXPECT_NEAR(s.x()[1], 1.0, 1e-15);
  EXPECT_NEAR(s.lambda()[0], 0.5, 1e-15);
  EXPECT_EQ(s.info().active_constraints, 1);
  EXPECT_TRUE(s.isActive(0));
  EXPECT_EQ(s.activeSet().size(), 1);
  EXPECT_GT(s.info().solve_time_us, 0.0);  // set by solve(), not left at its default 0
}

// GIVEN seeded random QPs with a planted optimum and strictly complementary active set
// WHEN solved cold
// THEN the KKT residuals are <= 1e-8, x and the objective are the planted ones and the
//      active set is the planted one.
TEST(QpSolver, PlantedRandomProblems) {
  struct Case {
    int n, m, k, me;
  };
  const Case cases[] = {{3, 5, 1, 0},     {5, 20, 3, 0},     {10, 40, 10, 0},
                        {20, 100, 12, 0}, {40, 200, 25, 0},  {40, 200, 40, 0},
                        {60, 300, 30, 5}, {120, 600, 60, 0}, {120, 600, 110, 4}};
  std::mt19937 rng(12345);
  for (const Case& c : cases) {
    for (int rep = 0; rep < 3; ++rep) {
      Planted pl = plant(rng, c.n, c.m, c.k, c.me, 1e2);
      QpSolver s(c.n, c.m, c.me);
      ASSERT_EQ(s.solve(pl.p), Status::kSolved) << c.n << " " << c.m;
      expectKkt(pl.p, s, 1e-8);
      EXPECT_LE(s.info().primal_residual, 1e-8);
      EXPECT_LE(s.info().dual_residual, 1e-8);
      EXPECT_LE(s.info().complementarity, 1e-8);
      EXPECT_NEAR(s.info().objective, pl.objective, 1e-9 * (1.0 + std::abs(pl.objective)));
      EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
      EXPECT_LE((s.lambda() - pl.lambda).lpNorm<Eigen::Infinity>(), 1e-8);
      std::vector<int> act(s.activeSet().data(), s.activeSet().data() + s.activeSet().size());
      std::sort(act.begin(), act.end());
      EXPECT_EQ(act, pl.active);
      RecordProperty("iterations_n" + std::to_string(c.n) + "_k" + std::to_string(c.k),
                     s.info().iterations);
    }
  }
}

// Duplicated, scaled-duplicate and dependent (sum of two) rows of the active constraints:
// the multipliers are no longer unique but x and the objective are.
TEST(QpSolver, DegenerateDuplicatedRows) {
  std::mt19937 rng(777);
  for (int rep = 0; rep < 10; ++rep) {
    const int n = 30, m = 80, k = 12;
    Planted pl = plant(rng, n, m, k, 0, 1e3);
    Problem p = pl.p;
    const int extra = 3 * k + 10;
    p.G.conservativeResize(m + extra, n);
    p.w.conservativeResize(m + extra);
    int r = m;
    for (int i = 0; i < k; ++i) {
      const int a = pl.active[i];
      const int b2 = pl.active[(i + 1) % k];
      p.G.row(r) = p.G.row(a);  // exact duplicate
      p.w[r++] = p.w[a];
      p.G.row(r) = 3.0 * p.G.row(a);  // scaled duplicate
      p.w[r++] = 3.0 * p.w[a];
      p.G.row(r) = p.G.row(a) + p.G.row(b2);  // dependent, also tight at x*
      p.w[r++] = p.w[a] + p.w[b2];
    }
    for (int i = 0; i < 10; ++i) {  // duplicates of inactive rows
      const int a = (i * 7) % m;
      p.G.row(r) = p.G.row(a);
      p.w[r++] = p.w[a];
    }
    // Shuffle rows so that duplicates can be picked before the originals.
    std::vector<int> perm(m + extra);
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    Problem q = p;
    for (int i = 0; i < m + extra; ++i) {
      q.G.row(i) = p.G.row(perm[i]);
      q.w[i] = p.w[perm[i]];
    }
    QpSolver s(n, m + extra);
    ASSERT_EQ(s.solve(q), Status::kSolved);
    expectKkt(q, s, 1e-8);
    EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
    EXPECT_NEAR(s.info().objective, pl.objective, 1e-9 * (1.0 + std::abs(pl.objective)));
    EXPECT_LE(s.info().active_constraints, n);
    // Warm start from a set containing duplicates: they are skipped, same answer.
    VectorXi warm(2 * k);
    for (int i = 0; i < 2 * k; ++i) warm[i] = i;
    s.setWarmStart(warm);
    ASSERT_EQ(s.solve(q, WarmStart::kActiveSet), Status::kSolved);
    EXPECT_TRUE(s.info().warm_started);
    EXPECT_FALSE(s.info().warm_start_rejected);
    expectKkt(q, s, 1e-8);
    EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
  }
}

// H with condition number 1e6 (eigenvalues 1..1e6).
TEST(QpSolver, IllConditionedHessian) {
  std::mt19937 rng(4242);
  double worst_dual = 0.0;
  for (int rep = 0; rep < 10; ++rep) {
    const int n = 40, m = 160, k = 20;
    Planted pl = plant(rng, n, m, k, rep % 2 == 0 ? 0 : 3, 1e6);
    QpSolver s(n, m, pl.p.A.rows());
    ASSERT_EQ(s.solve(pl.p), Status::kSolved);
    expectKkt(pl.p, s, 1e-8);
    worst_dual = std::max(worst_dual, s.info().dual_residual);
    EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-7);
    EXPECT_NEAR(s.info().objective, pl.objective, 1e-9 * (1.0 + std::abs(pl.objective)));
  }
  RecordProperty("worst_dual_residual_x1e12", static_cast<int>(worst_dual * 1e12));
}

TEST(QpSolver, PrimalInfeasible) {
  // x0 <= -1 and x0 >= 1.
  {
    QpSolver s(2, 2);
    MatrixXd G(2, 2);
    G << 1, 0, -1, 0;
    VectorXd w(2);
    w << -1, -1;
    EXPECT_EQ(s.solve(MatrixXd::Identity(2, 2), VectorXd::Zero(2), G, w), Status::kInfeasible);
    EXPECT_EQ(s.info().status, Status::kInfeasible);
  }
  // Farkas: a positive combination of rows is zero with a negative right-hand side, hidden
  // among random feasible rows. Cold and warm must both report it.
  std::mt19937 rng(99);
  for (int rep = 0; rep < 20; ++rep) {
    const int n = 15, m = 60;
    Planted pl = plant(rng, n, m, 5, 0, 1e2);
    Problem p = pl.p;
    const int k = 1 + rep % 8;
    VectorXd y(k);
    for (int i = 0; i < k; ++i) y[i] = uniform(rng, 0.5, 2.0);
    p.G.conservativeResize(m + 1, n);
    p.w.conservativeResize(m + 1);
    p.G.row(m) = -(y.transpose() * p.G.topRows(k));
    p.w[m] = -y.dot(p.w.head(k)) - uniform(rng, 0.01, 1.0);
    QpSolver s(n, m + 1);
    EXPECT_EQ(s.solve(p), Status::kInfeasible) << rep;
    EXPECT_EQ(s.solve(p, WarmStart::kActiveSet), Status::kInfeasible) << rep;
  }
  // Zero row with a negative bound: 0 <= -1.
  QpSolver s(2, 1);
  EXPECT_EQ(s.solve(MatrixXd::Identity(2, 2), VectorXd::Zero(2), MatrixXd::Zero(1, 2),
                    VectorXd::Constant(1, -1.0)),
            Status::kInfeasible);
}

TEST(QpSolver, EqualityConstraints) {
  std::mt19937 rng(2024);
  for (int rep = 0; rep < 10; ++rep) {
    const int n = 25, m = 70, me = 1 + rep % 6;
    Planted pl = plant(rng, n, m, 8, me, 1e3);
    QpSolver s(n, m, me);
    ASSERT_EQ(s.solve(pl.p.H, pl.p.f, pl.p.G, pl.p.w, pl.p.A, pl.p.b), Status::kSolved);
    expectKkt(pl.p, s, 1e-8);
    EXPECT_LE((s.mu() - pl.mu).lpNorm<Eigen::Infinity>(), 1e-8);
    EXPECT_NEAR(s.info().objective, pl.objective, 1e-9 * (1.0 + std::abs(pl.objective)));

    // A redundant copy of an equality row changes nothing.
    Problem red = pl.p;
    red.A.conservativeResize(me + 1, n);
    red.b.conservativeResize(me + 1);
    red.A.row(me) = 2.0 * red.A.row(0);
    red.b[me] = 2.0 * red.b[0];
    QpSolver s2(n, m, me + 1);
    ASSERT_EQ(s2.solve(red), Status::kSolved);
    EXPECT_LE((s2.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
    // An inconsistent copy is infeasible.
    red.b[me] += 0.5;
    EXPECT_EQ(s2.solve(red), Status::kInfeasible);
  }
  // Only equalities, no inequalities: the KKT linear system.
  QpSolver s(3, 0, 1);
  MatrixXd A(1, 3);
  A << 1, 1, 1;
  VectorXd b(1);
  b << 3;
  ASSERT_EQ(s.solve(MatrixXd::Identity(3, 3), VectorXd::Zero(3), MatrixXd::Zero(0, 3),
                    VectorXd::Zero(0), A, b),
            Status::kSolved);
  EXPECT_LE((s.x() - VectorXd::Ones(3)).norm(), 1e-14);
  EXPECT_NEAR(s.mu()[0], -1.0, 1e-14);
}

// GIVEN a sequence of slowly varying QPs (as in MPC)
// WHEN each is solved warm from the previous active set
// THEN the solution equals the cold one and the iteration count is not larger.
TEST(QpSolver, WarmStartSameSolutionFewerIterations) {
  std::mt19937 rng(31337);
  const int n = 40, m = 200, k = 25;
  Planted pl = plant(rng, n, m, k, 0, 1e3);
  QpSolver cold(n, m);
  QpSolver warm(n, m);
  ASSERT_EQ(warm.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);  // no warm set yet: cold
  EXPECT_FALSE(warm.info().warm_started);
  const int cold_iters = warm.info().iterations;
  EXPECT_GE(cold_iters, k);
  // Same problem again: the warm set is the optimal one, zero steps.
  ASSERT_EQ(warm.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_TRUE(warm.info().warm_started);
  EXPECT_EQ(warm.info().iterations, 0);
  EXPECT_LE((warm.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);

  int sum_cold = 0, sum_warm = 0;
  Problem p = pl.p;
  for (int step = 0; step < 30; ++step) {
    p.f += 0.02 * gaussianVec(rng, n);
    p.w += 0.01 * gaussianVec(rng, m);
    ASSERT_EQ(cold.solve(p), Status::kSolved);
    ASSERT_EQ(warm.solve(p, WarmStart::kActiveSet), Status::kSolved);
    EXPECT_LE((warm.x() - cold.x()).lpNorm<Eigen::Infinity>(), 1e-8) << step;
    EXPECT_NEAR(warm.info().objective, cold.info().objective, 1e-9);
    EXPECT_LE(warm.info().iterations, cold.info().iterations) << step;
    expectKkt(p, warm, 1e-8);
    sum_cold += cold.info().iterations;
    sum_warm += warm.info().iterations;
  }
  EXPECT_LT(sum_warm, sum_cold);
  RecordProperty("cold_iterations_total", sum_cold);
  RecordProperty("warm_iterations_total", sum_warm);
}

TEST(QpSolver, WarmStartRobustToBadSets) {
  std::mt19937 rng(5);
  const int n = 20, m = 90;
  Planted pl = plant(rng, n, m, 10, 0, 1e2);
  QpSolver s(n, m);
  // Out of range: rejected, solved cold.
  VectorXi bad(2);
  bad << 3, m + 4;
  s.setWarmStart(bad);
  ASSERT_EQ(s.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_TRUE(s.info().warm_start_rejected);
  EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
  // Repeated index: rejected.
  bad << 3, 3;
  s.setWarmStart(bad);
  ASSERT_EQ(s.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_TRUE(s.info().warm_start_rejected);
  EXPECT_FALSE(s.info().warm_started);
  EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
  // Arbitrary sets (wrong rows, more than n rows, negative multipliers): still exact.
  for (int rep = 0; rep < 20; ++rep) {
    std::vector<int> rows(m);
    std::iota(rows.begin(), rows.end(), 0);
    std::shuffle(rows.begin(), rows.end(), rng);
    const int size = 1 + rep * 2;  // up to 39 > n
    VectorXi ws(size);
    for (int i = 0; i < size; ++i) ws[i] = rows[i];
    s.setWarmStart(ws);
    ASSERT_EQ(s.solve(pl.p, WarmStart::kActiveSet), Status::kSolved) << rep;
    EXPECT_FALSE(s.info().warm_start_rejected);
    expectKkt(pl.p, s, 1e-8);
    EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
  }
  s.resetWarmStart();
  ASSERT_EQ(s.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_FALSE(s.info().warm_started);
}

TEST(QpSolver, IterationCap) {
  std::mt19937 rng(8);
  Planted pl = plant(rng, 20, 80, 12, 0, 1e2);
  // Caps from 1 to 8 steps: the capped iterate is always dual feasible, whether the cap
  // falls after a full step or in the middle of a run of partial (drop) steps.
  for (int cap = 1; cap <= 8; ++cap) {
    Settings st;
    st.max_iterations = cap;
    QpSolver s(20, 80, 0, st);
    ASSERT_EQ(s.solve(pl.p), Status::kMaxIterations);
    EXPECT_EQ(s.info().iterations, cap);
    expectDualFeasible(pl.p, s, 1e-8);
  }
  Settings st;
  st.max_iterations = 3;
  QpSolver s(20, 80, 0, st);
  EXPECT_EQ(s.solve(pl.p), Status::kMaxIterations);
  EXPECT_EQ(s.info().iterations, 3);
  EXPECT_EQ(s.info().status, Status::kMaxIterations);
  // The capped iterate is dual feasible (stationarity holds with lambda >= 0) but not
  // primal feasible.
  expectDualFeasible(pl.p, s, 1e-8);
  EXPECT_GT(s.info().primal_residual, 1e-6);
  EXPECT_NEAR(s.info().primal_residual, (pl.p.G * s.x() - pl.p.w).maxCoeff(), 1e-12);
  // Continuing warm from the capped active set with a large cap finishes the job.
  st.max_iterations = 1000;
  s.setSettings(st);
  ASSERT_EQ(s.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_TRUE(s.info().warm_started);
  expectKkt(pl.p, s, 1e-8);
  EXPECT_LE((s.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
}

// GIVEN a solver that has solved once (so it holds a warm active set)
// WHEN the same problem is solved with WarmStart::kCold
// THEN the warm set is not used: same steps and the same x, bit for bit, as the first solve.
TEST(QpSolver, ColdSolveIgnoresTheWarmSet) {
  std::mt19937 rng(21);
  Planted pl = plant(rng, 15, 60, 8, 0, 1e2);
  QpSolver s(15, 60);
  ASSERT_EQ(s.solve(pl.p, WarmStart::kCold), Status::kSolved);
  const VectorXd x_first = s.x();
  const int iterations_first = s.info().iterations;
  ASSERT_GT(iterations_first, 0);
  ASSERT_EQ(s.solve(pl.p, WarmStart::kCold), Status::kSolved);
  EXPECT_FALSE(s.info().warm_started);
  EXPECT_EQ(s.info().iterations, iterations_first);
  EXPECT_EQ(s.x(), x_first);
  // The same warm set is used by kActiveSet: no steps at all.
  ASSERT_EQ(s.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_TRUE(s.info().warm_started);
  EXPECT_EQ(s.info().iterations, 0);
}

// GIVEN a solver with a warm set
// WHEN it is moved (construction and assignment)
// THEN the target carries the warm set and the last results, and solves as the source would.
TEST(QpSolver, MoveKeepsWorkspaceAndWarmSet) {
  std::mt19937 rng(22);
  Planted pl = plant(rng, 12, 50, 6, 0, 1e2);
  QpSolver a(12, 50);
  ASSERT_EQ(a.solve(pl.p), Status::kSolved);
  const VectorXd x = a.x();
  QpSolver b(std::move(a));
  EXPECT_EQ(b.x(), x);
  EXPECT_EQ(b.info().status, Status::kSolved);
  ASSERT_EQ(b.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_TRUE(b.info().warm_started);
  EXPECT_EQ(b.info().iterations, 0);
  QpSolver c(1, 0);
  c = std::move(b);
  EXPECT_EQ(c.numVariables(), 12);
  EXPECT_EQ(c.numInequalities(), 50);
  ASSERT_EQ(c.solve(pl.p, WarmStart::kActiveSet), Status::kSolved);
  EXPECT_TRUE(c.info().warm_started);
  expectKkt(pl.p, c, 1e-8);
  EXPECT_LE((c.x() - pl.x).lpNorm<Eigen::Infinity>(), 1e-8);
}

TEST(QpSolver, NonConvexAndInvalidData) {
  QpSolver s(2, 1);
  MatrixXd H(2, 2);
  H << 1, 0, 0, -1;
  const MatrixXd G = MatrixXd::Ones(1, 2);
  const VectorXd w = VectorXd::Ones(1);
  EXPECT_EQ(s.solve(H, VectorXd::Zero(2), G, w), Status::kNonConvex);
  H << 1, 1, 1, 1;  // singular PSD: not strictly convex
  EXPECT_EQ(s.solve(H, VectorXd::Zero(2), G, w), Status::kNonConvex);
  H.setIdentity();
  VectorXd f = VectorXd::Zero(2);
  f[1] = std::nan("");
  EXPECT_EQ(s.solve(H, f, G, w), Status::kInvalid);
  MatrixXd Gn = G;
  Gn(0, 1) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(s.solve(H, VectorXd::Zero(2), Gn, w), Status::kInvalid);
  // Recovers on the next good problem.
  EXPECT_EQ(s.solve(H, VectorXd::Zero(2), G, w), Status::kSolved);
}

// Cross-check with ViSP's vpQuadProg (independent active-set implementation) on small QPs.
TEST(QpSolver, AgreesWithVpQuadProg) {
  auto toVp = [](const MatrixXd& m) {
    vpMatrix v(static_cast<unsigned>(m.rows()), static_cast<unsigned>(m.cols()));
    for (int i = 0; i < m.rows(); ++i) {
      for (int j = 0; j < m.cols(); ++j) v[i][j] = m(i, j);
    }
    return v;
  };
  auto toVpVec = [](const VectorXd& x) {
    vpColVector v(static_cast<unsigned>(x.size()));
    for (int i = 0; i < x.size(); ++i) v[i] = x[i];
    return v;
  };
  std::mt19937 rng(1001);
  int visp_cold_suboptimal = 0;
  for (int rep = 0; rep < 20; ++rep) {
    const int n = 3 + rep % 5, m = 2 * n + 2, me = rep % 3 == 0 ? 1 : 0;
    // Not planted: a random f with random bounds, so the active set is whatever it is.
    Problem p;
    p.H = spd(rng, n, 1e2);
    p.f = 3.0 * gaussianVec(rng, n);
    p.G = gaussian(rng, m, n);
    p.w = VectorXd::Constant(m, 1.0) + 0.5 * gaussianVec(rng, m).cwiseAbs();
    p.A = gaussian(rng, me, n);
    p.b = 0.1 * gaussianVec(rng, me);
    QpSolver s(n, m, me);
    ASSERT_EQ(s.solve(p), Status::kSolved);
    expectKkt(p, s, 1e-8);

    vpMatrix Q;
    vpColVector r;
    vpQuadProg::fromCanonicalCost(toVp(p.H), toVpVec(p.f), Q, r);  // |Qx - r|^2 = x'Hx + 2f'x + k
    vpQuadProg vqp;
    auto visp = [&](VectorXd* out) {
      vpColVector xv(static_cast<unsigned>(n));
      const bool ok = me == 0
                          ? vqp.solveQPi(Q, r, toVp(p.G), toVpVec(p.w), xv)
                          : vqp.solveQP(Q, r, toVp(p.A), toVpVec(p.b), toVp(p.G), toVpVec(p.w), xv);
      out->resize(n);
      for (int i = 0; i < n; ++i) (*out)[i] = xv[i];
      return ok;
    };
    auto objective = [&](const VectorXd& x) { return 0.5 * x.dot(p.H * x) + p.f.dot(x); };
    // ViSP 3.5's first (cold) call can stop at a feasible vertex that is not a KKT point
    // (negative multipliers; seen on 5 of these 20 problems); its second call, warm from its
    // own active set, reaches the optimum. Ours must never be worse than either.
    VectorXd x_cold, x_warm;
    ASSERT_TRUE(visp(&x_cold)) << rep;
    ASSERT_TRUE(visp(&x_warm)) << rep;
    EXPECT_LE((p.G * x_cold - p.w).maxCoeff(), 1e-9);
    EXPECT_LE(s.info().objective, objective(x_cold) + 1e-9 * (1.0 + std::abs(objective(x_cold))));
    if (objective(x_cold) > s.info().objective + 1e-6) ++visp_cold_suboptimal;
    EXPECT_LE((x_warm - s.x()).lpNorm<Eigen::Infinity>(), 1e-6) << rep;
    EXPECT_NEAR(objective(x_warm), s.info().objective, 1e-9 * (1.0 + std::abs(s.info().objective)));
  }
  RecordProperty("visp_cold_suboptimal", visp_cold_suboptimal);
}

}  // namespace
}  // namespace tcmpc::qp
