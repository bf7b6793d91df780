// Dense strictly convex QP solver: the dual active-set method of Goldfarb and Idnani.
//
//   D. Goldfarb, A. Idnani, "A numerically stable dual method for solving strictly convex
//   quadratic programs", Mathematical Programming 27 (1983) 1-33.
//
// Used by the MPC family (docs/qp.md): 4N variables, up to ~20N inequalities, the
// same structure re-solved every frame, so the solver is sized once and warm-started from
// the previous active set.
#pragma once

#include <Eigen/Core>
#include <memory>

namespace tcmpc::qp {

/// Outcome of QpSolver::solve(). Outcomes are values, never exceptions.
enum class Status {
  kSolved,         ///< KKT point found within the tolerances of Settings.
  kInfeasible,     ///< The constraints have no common point (exact dual certificate).
  kMaxIterations,  ///< Settings::max_iterations reached; x() minimises the cost on the
                   ///< current active set (dual feasible: lambda >= 0, stationarity
                   ///< holds) but may violate inactive rows. Warm-start to continue.
  kNonConvex,      ///< H is not (numerically) positive definite: Cholesky failed.
  kInvalid,        ///< NaN or Inf in the data, or an internal numerical breakdown.
  kNotRun,         ///< No solve yet: the status of a new solver's info().
};

/// "Solved", "Infeasible", "MaxIterations", "NonConvex", "Invalid" or "NotRun".
const char* toString(Status status);

/// Where QpSolver::solve() starts the Goldfarb-Idnani iteration.
enum class WarmStart {
  /// From the unconstrained minimum -H^-1 f. The warm active set is not used (a solve that
  /// returns an iterate still replaces it by its own active set, see QpSolver::solve()).
  kCold,
  /// From the minimum on the warm active set: the active set of the previous solve that
  /// returned an iterate, or the one given by QpSolver::setWarmStart() since then. An empty
  /// warm set is a cold start (Info::warm_started stays false).
  kActiveSet,
};

/// Solver options. Checked by validate() (called by the QpSolver constructor and
/// setSettings()).
struct Settings {
  /// Maximum number of Goldfarb-Idnani steps (constraint additions plus drops) per solve.
  /// Bounds the worst-case solve time. >= 1.
  int max_iterations{1000};
  /// Primal feasibility tolerance: row i is taken as satisfied when
  /// (G_i x - w_i) / ||G_i||_2 <= primal_tol. > 0. The reported primal residual is the
  /// unscaled max_i (G_i x - w_i)+, so rows of norm ~1 give residuals ~primal_tol at most.
  double primal_tol{1e-9};
  /// Linear-dependence tolerance: a constraint normal n is taken as lying in the span of the
  /// active normals when ||J2' n|| <= dependence_tol * ||J' n|| (J = L^-T Q, see solve()).
  /// In (0, 1).
  double dependence_tol{1e-10};
  /// Cholesky pivot threshold: H is declared non-convex when a pivot falls below
  /// pd_tol * max_i H_ii. In (0, 1).
  double pd_tol{1e-14};

  /// @throws std::invalid_argument naming the field, e.g.
  /// "qp.max_iterations = 0: must be >= 1".
  void validate() const;
};

/// Diagnostics of the last solve. All residuals are evaluated on the returned x and
/// multipliers with the data as passed (H in full).
struct Info {
  Status status{Status::kNotRun};   ///< kNotRun until the first solve().
  int iterations{0};                ///< Goldfarb-Idnani steps (adds + drops), warm-start set-up
                                    ///< excluded.
  int active_constraints{0};        ///< Active inequalities at exit (equalities not counted).
  double objective{0.0};            ///< 1/2 x'Hx + f'x.
  double primal_residual{0.0};      ///< max(max_i (G_i x - w_i)+, max_j |A_j x - b_j|).
  double dual_residual{0.0};        ///< ||H x + f + G' lambda + A' mu||_inf.
  double complementarity{0.0};      ///< max_i |lambda_i (G_i x - w_i)|.
  double solve_time_us{0.0};        ///< Wall time of solve(), std::chrono::steady_clock, us.
  bool warm_started{false};         ///< A non-empty warm active set was used.
  bool warm_start_rejected{false};  ///< The warm set was inconsistent (bad or repeated
                                    ///< index, numerical breakdown): solved cold instead.
};

/// Owning copy of one QP, e.g. for benchmarks that re-solve recorded problems.
/// Sizes as in QpSolver::solve(); A and b may be empty (0 x n, 0) when m_eq = 0.
struct Problem {
  Eigen::MatrixXd H{};
  Eigen::VectorXd f{};
  Eigen::MatrixXd G{};
  Eigen::VectorXd w{};
  Eigen::MatrixXd A{};
  Eigen::VectorXd b{};
};

/// Dense strictly convex QP
///
///   minimise  1/2 x'Hx + f'x   subject to   G x <= w,   A x = b,
///
/// with x in R^n, G (m x n), A (m_eq x n) and H (n x n) symmetric positive definite.
/// KKT conditions with the multipliers returned here:
///   H x + f + G' lambda + A' mu = 0,  G x <= w,  A x = b,  lambda >= 0,
///   lambda_i (G_i x - w_i) = 0.
///
/// Method (Goldfarb-Idnani): start from the unconstrained minimum -H^-1 f (or from the
/// minimum on a warm active set), which is dual feasible; repeatedly pick the most violated
/// inequality (scaled by its row norm) and move along the primal/dual path that makes it
/// tight, dropping active constraints whose multiplier reaches zero. Needs no feasible start
/// and detects primal infeasibility exactly (the violated row lies in the span of active
/// rows and no multiplier can decrease). The active-set factorisation
/// L^-1 N_A = Q [R; 0] (H = L L') is kept in the form J = L^-T Q and R, updated by Givens
/// rotations; x and the multipliers follow the method's updates and are recomputed from J
/// and R every few additions and before the solve returns, which bounds their drift and
/// makes the returned iterate the exact minimum on its active set. Cost per step
/// O(m n + n^2); the
/// Cholesky of H (n^3/3) is redone on every call because H changes every MPC step.
///
/// Sizes are fixed at construction and every workspace is allocated there: solve() does not
/// touch the heap when its arguments are plain Eigen::MatrixXd / Eigen::VectorXd (or blocks
/// of them with unit inner stride); other expressions make Eigen::Ref copy them.
/// Degenerate (duplicated or dependent) rows are handled: a dependent row is never added to
/// the factorisation. Not thread-safe; use one solver per thread.
class QpSolver {
 public:
  /// @param n       number of variables, >= 1.
  /// @param m_ineq  number of inequality rows (G, w), >= 0.
  /// @param m_eq    number of equality rows (A, b), >= 0.
  /// @throws std::invalid_argument on a negative or zero size, or invalid settings.
  QpSolver(int n, int m_ineq, int m_eq = 0, const Settings& settings = {});
  ~QpSolver();
  /// Movable (the workspace moves with it), not copyable. A moved-from solver may only be
  /// assigned to or destroyed.
  QpSolver(QpSolver&& other) noexcept;
  QpSolver& operator=(QpSolver&& other) noexcept;
  QpSolver(const QpSolver&) = delete;
  QpSolver& operator=(const QpSolver&) = delete;

  /// Solve with equality constraints. H: n x n (symmetric; its lower triangle is factorised),
  /// f: n, G: m_ineq x n, w: m_ineq, A: m_eq x n, b: m_eq.
  /// @param warm_start  WarmStart::kCold: start from -H^-1 f. WarmStart::kActiveSet: start
  ///   from the warm active set (the active set of the previous solve, or the one given by
  ///   setWarmStart() since then). Rows of the warm set that are dependent are skipped,
  ///   rows with negative multipliers are dropped before the first step; an inconsistent
  ///   set (out-of-range or repeated index, breakdown) falls back to a cold start
  ///   (Info::warm_start_rejected).
  /// Whatever the mode, a solve that returns an iterate (kSolved, kInfeasible,
  /// kMaxIterations) makes its own active set the warm set of the next solve; kNonConvex
  /// and kInvalid leave the warm set as it was.
  /// @return the status (also in info().status). Never throws for data values.
  /// @throws std::invalid_argument if an argument's size differs from the constructor's.
  Status solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
               const Eigen::Ref<const Eigen::VectorXd>& f,
               const Eigen::Ref<const Eigen::MatrixXd>& G,
               const Eigen::Ref<const Eigen::VectorXd>& w,
               const Eigen::Ref<const Eigen::MatrixXd>& A,
               const Eigen::Ref<const Eigen::VectorXd>& b, WarmStart warm_start = WarmStart::kCold);

  /// Solve without equality constraints (requires m_eq = 0); warm_start as above.
  /// @throws std::invalid_argument on size mismatch or if m_eq != 0.
  Status solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
               const Eigen::Ref<const Eigen::VectorXd>& f,
               const Eigen::Ref<const Eigen::MatrixXd>& G,
               const Eigen::Ref<const Eigen::VectorXd>& w, WarmStart warm_start = WarmStart::kCold);

  /// Solve a stored problem (empty A/b when m_eq = 0). @throws as the overloads above.
  Status solve(const Problem& p, WarmStart warm_start = WarmStart::kCold);

  /// Set the warm active set used by the next solve(..., WarmStart::kActiveSet): indices
  /// into the rows of G, e.g. the previous MPC active set shifted by one stage. At most n
  /// indices are kept (the rest are ignored); validity is checked by solve(), not here.
  void setWarmStart(const Eigen::Ref<const Eigen::VectorXi>& active_rows);
  /// Forget the warm active set (the next kActiveSet solve is a cold one).
  void resetWarmStart();

  /// Solution of the last solve (n); zero before the first solve and after kNonConvex or
  /// kInvalid. Meaningful for kSolved; see Status otherwise.
  const Eigen::VectorXd& x() const;
  /// Inequality multipliers lambda (m_ineq), >= 0, zero on inactive rows.
  const Eigen::VectorXd& lambda() const;
  /// Equality multipliers mu (m_eq), any sign.
  const Eigen::VectorXd& mu() const;
  /// Indices of the active inequality rows at exit, in activation order.
  Eigen::VectorBlock<const Eigen::VectorXi> activeSet() const;
  /// True if inequality row i was active at exit. Requires 0 <= i < m_ineq.
  bool isActive(int i) const;
  /// Diagnostics of the last solve; status kNotRun before the first one.
  const Info& info() const { return info_; }

  /// n, m_ineq and m_eq of the constructor.
  int numVariables() const { return n_; }
  int numInequalities() const { return m_; }
  int numEqualities() const { return me_; }
  const Settings& settings() const { return settings_; }
  /// @throws std::invalid_argument if the settings are invalid.
  void setSettings(const Settings& settings);

 private:
  // Iterate, active-set factorisation, warm set, results and scratch, all sized at
  // construction; defined in qp.cpp together with the steps of the method.
  struct Workspace;

  int n_{0};
  int m_{0};
  int me_{0};
  Settings settings_{};
  Info info_{};
  std::unique_ptr<Workspace> work_{};
};

}  // namespace tcmpc::qp
