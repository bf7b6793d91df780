// Proof that QpSolver::solve() does not allocate on the heap.
//
// Two independent checks: Eigen's runtime malloc guard (EIGEN_RUNTIME_NO_MALLOC, defined for
// this whole target, including the solver source compiled into it, and again here before
// Eigen is included), and a counting replacement of the global operator new for anything
// non-Eigen (std::vector, strings).
#ifndef EIGEN_RUNTIME_NO_MALLOC
#define EIGEN_RUNTIME_NO_MALLOC
#endif
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/QR>
#include <atomic>
#include <cstdlib>
#include <new>
#include <random>

#include "tcmpc/qp/qp.h"
#include "tcmpc/testing/count_new.h"
#include "tcmpc/testing/no_malloc.h"
#include "tcmpc/testing/random.h"

namespace tcmpc::qp {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

using tcmpc::testing::gaussian;

// Runs solve() with every heap path guarded; returns the status.
template <class F>
Status guarded(F&& call) {
  const long before = tcmpc::testing::g_new_calls.load();
  Eigen::internal::set_is_malloc_allowed(false);
  const Status st = call();
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(tcmpc::testing::g_new_calls.load(), before) << "operator new called inside solve()";
  return st;
}

TEST(QpNoAlloc, GuardIsActive) {
  // The guard must really fire in this build, or the tests below prove nothing.
  Eigen::internal::set_is_malloc_allowed(false);
  EXPECT_DEATH_IF_SUPPORTED(
      {
        MatrixXd m(50, 50);
        m.setZero();
      },
      tcmpc::testing::kEigenRuntimeMallocForbidden);
  Eigen::internal::set_is_malloc_allowed(true);
}

TEST(QpNoAlloc, SolvePathsDoNotAllocate) {
  std::mt19937 rng(17);
  for (const int n : {4, 40, 120, 240}) {
    const int m = 5 * n, me = 2;
    // Planted-like data: feasible random constraints with a nontrivial active set.
    MatrixXd M = gaussian(rng, n, n);
    const MatrixXd H = M * M.transpose() + n * MatrixXd::Identity(n, n);
    // Unconstrained minimum far outside the polytope: many active rows at the optimum.
    const VectorXd f = -H * (3.0 * gaussian(rng, n, 1));
    const MatrixXd G = gaussian(rng, m, n);
    const VectorXd w = VectorXd::Ones(m);
    const MatrixXd A = gaussian(rng, me, n);
    const VectorXd b = 0.1 * gaussian(rng, me, 1);
    MatrixXd Ginf = G;  // infeasible: append x0 <= -10 and -x0 <= -10 in rows 0, 1
    VectorXd winf = w;
    Ginf.row(0).setZero();
    Ginf(0, 0) = 1.0;
    winf[0] = -10.0;
    Ginf.row(1).setZero();
    Ginf(1, 0) = -1.0;
    winf[1] = -10.0;
    MatrixXd Hbad = H;
    Hbad(0, 0) = -1.0;
    Eigen::VectorXi warm(3);
    warm << 0, 1, m + 7;  // invalid: exercises the fall-back

    QpSolver s(n, m, me);
    QpSolver s0(n, m);
    Settings capped;
    capped.max_iterations = 2;
    QpSolver sc(n, m, 0, capped);

    EXPECT_EQ(guarded([&] { return s.solve(H, f, G, w, A, b); }), Status::kSolved);
    EXPECT_GT(s.info().active_constraints, 0);
    EXPECT_EQ(guarded([&] { return s.solve(H, f, G, w, A, b, WarmStart::kActiveSet); }),
              Status::kSolved);
    EXPECT_TRUE(s.info().warm_started);
    const VectorXd f2 = f + 0.1 * gaussian(rng, n, 1);
    EXPECT_EQ(guarded([&] { return s.solve(H, f2, G, w, A, b, WarmStart::kActiveSet); }),
              Status::kSolved);
    s.setWarmStart(warm);
    EXPECT_EQ(guarded([&] { return s.solve(H, f, G, w, A, b, WarmStart::kActiveSet); }),
              Status::kSolved);
    EXPECT_TRUE(s.info().warm_start_rejected);
    EXPECT_EQ(guarded([&] { return s0.solve(H, f, G, w); }), Status::kSolved);
    EXPECT_EQ(guarded([&] { return s0.solve(H, f, Ginf, winf); }), Status::kInfeasible);
    EXPECT_EQ(guarded([&] { return s0.solve(Hbad, f, G, w); }), Status::kNonConvex);
    EXPECT_EQ(guarded([&] { return sc.solve(H, f, G, w); }), Status::kMaxIterations);
    // Blocks of larger matrices (unit inner stride) are passed without copies too.
    MatrixXd big = MatrixXd::Zero(m + 3, n + 2);
    big.topLeftCorner(m, n) = G;
    EXPECT_EQ(guarded([&] { return s0.solve(H, f, big.topLeftCorner(m, n), w); }), Status::kSolved);
  }
}

}  // namespace
}  // namespace tcmpc::qp
