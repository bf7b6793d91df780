// Goldfarb-Idnani dual active-set method; see qp.h for the maths and the conventions.
//
// Internal convention (the paper's): constraint c has normal n_c and right-hand side
// b_c, satisfied when n_c' x >= b_c. An inequality row i of G x <= w is n = -G_i',
// b = -w_i; an equality row j of A x = b is n = -A_j', b = -b_j. Then the multipliers u of
// H x + f = N u are exactly lambda (inequalities) and mu (equalities) of qp.h.
#include "tcmpc/qp/qp.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "tcmpc/common/cpu_clones.h"

// The dense kernels (Cholesky, L^-T, rotations, triangular solves) are plain loops that the
// compiler vectorises, built for AVX2 too (TCMPC_AVX2_CLONES: 4 doubles per instruction
// instead of SSE2's 2). The kernels of the steps and of the scan (w - G x, factor updates,
// step) are also built with fused multiply-add (TCMPC_FMA_CLONES: a x + b y is one multiply
// and one fused multiply-add), which makes the softened solves faster. The Cholesky and the
// unconstrained minimum, on the path of every solve, are not: with it the median QP (no
// step) was slower (docs/qp.md, "third pass").

namespace tcmpc::qp {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string sizeMessage(const char* what, Eigen::Index rows, Eigen::Index cols,
                        Eigen::Index want_rows, Eigen::Index want_cols) {
  std::ostringstream os;
  os << "qp::QpSolver::solve: " << what << " is " << rows << "x" << cols << ", expected "
     << want_rows << "x" << want_cols;
  return os.str();
}

void checkSize(const char* what, Eigen::Index rows, Eigen::Index cols, Eigen::Index want_rows,
               Eigen::Index want_cols) {
  if (rows != want_rows || cols != want_cols) {
    throw std::invalid_argument(sizeMessage(what, rows, cols, want_rows, want_cols));
  }
}

// Givens rotation (c, s) with [c s; -s c] [a; b] = [h; 0]; returns h.
inline double givens(double a, double b, double* c, double* s) {
  // sqrt(a^2 + b^2); std::hypot (several times slower) only where the squares could
  // overflow or underflow.
  const double big = std::max(std::abs(a), std::abs(b));
  const double h = big < 1e150 && big > 1e-150 ? std::sqrt(a * a + b * b) : std::hypot(a, b);
  if (h == 0.0) {
    *c = 1.0;
    *s = 0.0;
    return 0.0;
  }
  *c = a / h;
  *s = b / h;
  return h;
}

// (x, y) <- (c x + s y, -s x + c y) on the first `rows` rows of two columns of a
// column-major matrix (the rows below are zero in both).
TCMPC_FMA_CLONES void rotateColumns(Eigen::MatrixXd& m, int i, int j, double c, double s,
                                    int rows) {
  double* __restrict x = m.col(i).data();
  double* __restrict y = m.col(j).data();
  for (int k = 0; k < rows; ++k) {
    const double xi = x[k];
    const double yi = y[k];
    x[k] = c * xi + s * yi;
    y[k] = -s * xi + c * yi;
  }
}

// y = w - G x for column-major G (m x n, column stride ld): four columns per pass of axpy.
TCMPC_FMA_CLONES void slackKernel(const double* g, Eigen::Index ld, int m, int n, const double* x,
                                  const double* w, double* y) {
  for (int i = 0; i < m; ++i) y[i] = w[i];
  int j = 0;
  for (; j + 4 <= n; j += 4) {
    const double* __restrict c0 = g + j * ld;
    const double* __restrict c1 = c0 + ld;
    const double* __restrict c2 = c1 + ld;
    const double* __restrict c3 = c2 + ld;
    const double x0 = x[j], x1 = x[j + 1], x2 = x[j + 2], x3 = x[j + 3];
    double* __restrict out = y;
    for (int i = 0; i < m; ++i) out[i] -= x0 * c0[i] + x1 * c1[i] + x2 * c2[i] + x3 * c3[i];
  }
  for (; j < n; ++j) {
    const double* __restrict c = g + j * ld;
    const double xj = x[j];
    double* __restrict out = y;
    for (int i = 0; i < m; ++i) out[i] -= xj * c[i];
  }
}

// y = sum_c coef[c] * column c of a column-major matrix m (rows x cols, column stride ld):
// four columns per pass (a quarter of the loads and stores of y). Eigen's matrix-vector
// product costs more in set-up than in arithmetic at these sizes (a few columns of 48).
TCMPC_FMA_CLONES void combineColumns(const double* m, Eigen::Index ld, int rows, int cols,
                                     const double* coef, double* y) {
  for (int i = 0; i < rows; ++i) y[i] = 0.0;
  int c = 0;
  for (; c + 4 <= cols; c += 4) {
    const double* __restrict c0 = m + c * ld;
    const double* __restrict c1 = c0 + ld;
    const double* __restrict c2 = c1 + ld;
    const double* __restrict c3 = c2 + ld;
    const double a0 = coef[c], a1 = coef[c + 1], a2 = coef[c + 2], a3 = coef[c + 3];
    double* __restrict out = y;
    for (int i = 0; i < rows; ++i) out[i] += a0 * c0[i] + a1 * c1[i] + a2 * c2[i] + a3 * c3[i];
  }
  for (; c < cols; ++c) {
    const double* __restrict col = m + c * ld;
    const double a = coef[c];
    double* __restrict out = y;
    for (int i = 0; i < rows; ++i) out[i] += a * col[i];
  }
}

// True if none of y[0..m) is a NaN or Inf: an all-ones exponent marks both. Integer
// operations only, which the compiler vectorises (std::isfinite in the scan's loop, with
// its branches, it does not).
TCMPC_AVX2_CLONES bool allFinite(const double* y, int m) {
  constexpr std::uint64_t kExponent = 0x7ff0000000000000ULL;
  std::uint64_t non_finite = 0;
  for (int i = 0; i < m; ++i) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, y + i, sizeof bits);
    non_finite |= static_cast<std::uint64_t>((bits & kExponent) == kExponent);
  }
  return non_finite == 0;
}

}  // namespace

const char* toString(Status status) {
  switch (status) {
    case Status::kSolved:
      return "Solved";
    case Status::kInfeasible:
      return "Infeasible";
    case Status::kMaxIterations:
      return "MaxIterations";
    case Status::kNonConvex:
      return "NonConvex";
    case Status::kInvalid:
      return "Invalid";
    case Status::kNotRun:
      return "NotRun";
  }
  return "Invalid";
}

void Settings::validate() const {
  auto fail = [](const char* field, double value, const char* rule) {
    std::ostringstream os;
    os << "qp." << field << " = " << value << ": " << rule;
    throw std::invalid_argument(os.str());
  };
  if (max_iterations < 1) fail("max_iterations", max_iterations, "must be >= 1");
  if (!(primal_tol > 0.0) || !std::isfinite(primal_tol))
    fail("primal_tol", primal_tol, "must be > 0");
  if (!(dependence_tol > 0.0 && dependence_tol < 1.0)) {
    fail("dependence_tol", dependence_tol, "must be in (0, 1)");
  }
  if (!(pd_tol > 0.0 && pd_tol < 1.0)) fail("pd_tol", pd_tol, "must be in (0, 1)");
}

// Everything solve() touches, sized once by the constructor, and the steps of the method.
struct QpSolver::Workspace {
  Workspace(int n, int m, int me);

  // The whole solve after the size checks: data check, Cholesky, one attempt (two when a
  // warm set is rejected), results and diagnostics in *info.
  Status solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
               const Eigen::Ref<const Eigen::VectorXd>& f,
               const Eigen::Ref<const Eigen::MatrixXd>& G,
               const Eigen::Ref<const Eigen::VectorXd>& w,
               const Eigen::Ref<const Eigen::MatrixXd>& A,
               const Eigen::Ref<const Eigen::VectorXd>& b, const Settings& settings, bool warm,
               Info* info);
  // One attempt from a given start set; returns kInvalid on breakdown and sets *rejected
  // when the warm set is unusable.
  Status run(const Eigen::Ref<const Eigen::MatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& w,
             const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
             const Eigen::Ref<const Eigen::VectorXd>& f, const Settings& settings, bool warm,
             bool* rejected);

  // Steps of run(), in the order it calls them.
  // True if warm_ has no out-of-range or repeated row (uses active_flag_ as scratch).
  bool warmSetIsConsistent();
  // Factorises the equalities (always active). False if a dependent one contradicts the
  // others: the problem is infeasible.
  bool addEqualities(const Eigen::Ref<const Eigen::MatrixXd>& G,
                     const Eigen::Ref<const Eigen::MatrixXd>& A,
                     const Eigen::Ref<const Eigen::VectorXd>& f,
                     const Eigen::Ref<const Eigen::VectorXd>& w,
                     const Eigen::Ref<const Eigen::VectorXd>& b, double primal_tol,
                     double dependence_tol);
  // Factorises the warm rows as if they were equalities (dependent rows skipped), then drops
  // rows with negative multipliers (near a vertex all of them per round) until (x, u) is
  // dual feasible. False on breakdown.
  bool loadWarmSet(const Eigen::Ref<const Eigen::MatrixXd>& G,
                   const Eigen::Ref<const Eigen::MatrixXd>& A,
                   const Eigen::Ref<const Eigen::VectorXd>& f,
                   const Eigen::Ref<const Eigen::VectorXd>& w,
                   const Eigen::Ref<const Eigen::VectorXd>& b, double dependence_tol);
  // Sets slack_ = w - G x and returns the inactive row with the largest scaled violation
  // -slack_i / ||G_i|| above primal_tol, or -1 if there is none (x is primal feasible);
  // kNonFiniteRow if G has a NaN or Inf (x finite), kZeroRowInfeasible if a zero row
  // has w_i < -primal_tol.
  static constexpr int kNonFiniteRow = -2;
  static constexpr int kZeroRowInfeasible = -3;
  int mostViolatedRow(const Eigen::Ref<const Eigen::MatrixXd>& G,
                      const Eigen::Ref<const Eigen::VectorXd>& w, double primal_tol);
  // Goldfarb-Idnani steps towards making the violated row p active: partial steps, each
  // dropping the active constraint whose multiplier reaches zero, until a full step adds p.
  // std::nullopt once p is active and (x, u) is the minimum on the enlarged set; otherwise
  // the status the solve ends with (kInfeasible, kMaxIterations, kInvalid).
  std::optional<Status> takeStep(int p, const Eigen::Ref<const Eigen::MatrixXd>& G,
                                 const Eigen::Ref<const Eigen::VectorXd>& w,
                                 const Eigen::Ref<const Eigen::MatrixXd>& A,
                                 const Eigen::Ref<const Eigen::VectorXd>& b,
                                 const Eigen::Ref<const Eigen::VectorXd>& f,
                                 const Settings& settings);
  // Multipliers, active set, warm set for the next solve and the residuals into *info.
  void finish(const Eigen::Ref<const Eigen::MatrixXd>& H,
              const Eigen::Ref<const Eigen::VectorXd>& f,
              const Eigen::Ref<const Eigen::MatrixXd>& G,
              const Eigen::Ref<const Eigen::VectorXd>& w,
              const Eigen::Ref<const Eigen::MatrixXd>& A,
              const Eigen::Ref<const Eigen::VectorXd>& b, Status status, Info* info);

  // Linear algebra of the active set.
  // H = L L'; false if H is not numerically positive definite. Marks J as not formed.
  bool factorize(const Eigen::Ref<const Eigen::MatrixXd>& H, double pd_tol);
  // J = L^-T, no active constraint (q = 0).
  void resetFactorization();
  // J formed on first need only: a solve whose unconstrained minimum is feasible (most
  // MPC steps) never forms it.
  void ensureFactorization();
  // x_ = -H^-1 f from L, with no active constraint; J is not touched.
  void unconstrainedMinimum(const Eigen::Ref<const Eigen::VectorXd>& f);
  // Adds constraint `code` (its normal already in np_) to active slot q_ and the
  // factorisation; false if the active set is full or the normal is dependent.
  // d_current: d_ = J' np_ already (computeStep() ran for this J and np_).
  bool addToFactorization(int code, double dependence_tol, bool d_current = false);
  void dropFromFactorization(int k);
  // The rotation (c, s) of J's columns (j, j + 1) applied to jtf_ = J' f, if formed.
  void rotateJtf(int j, double c, double s) {
    if (!jtf_ready_) return;
    const double a = jtf_[j];
    const double b = jtf_[j + 1];
    jtf_[j] = c * a + s * b;
    jtf_[j + 1] = -s * a + c * b;
  }
  // d_ = J' np_, z_ = J2 d2, r_ = R^-1 d1; returns ||d2||.
  double computeStep();
  // x_ and u_ from J, R for the current active set.
  void recomputePrimalDual(const Eigen::Ref<const Eigen::VectorXd>& f,
                           const Eigen::Ref<const Eigen::VectorXd>& w,
                           const Eigen::Ref<const Eigen::VectorXd>& b);
  void clipMultipliers();
  // y <- R^-1 y and y <- R^-T y on the leading q x q triangle of R_.
  void upperSolveInPlace(int q, double* y) const;
  void upperTransposeSolveInPlace(int q, double* y) const;
  // d_ = J' np_, from the rows of J at np_'s non-zeros when loadNormal() found few.
  void formD();
  void loadNormal(const Eigen::Ref<const Eigen::MatrixXd>& G,
                  const Eigen::Ref<const Eigen::MatrixXd>& A, int code);

  const int n_;
  const int m_;
  const int me_;

  // Factorisation H = L L' (lower, in L_), J = L^-T Q (n x n), R upper (q x q in n x n).
  Eigen::MatrixXd L_{};
  Eigen::MatrixXd J_{};
  Eigen::MatrixXd R_{};
  Eigen::VectorXi ext_{};     // per column of J: its last row that may be non-zero
  // J' f for the current J, formed by the first recomputePrimalDual() after J = L^-T and
  // then rotated and permuted with J's columns (f is fixed during a solve): the minimum on
  // the active set needs no product with J' after that.
  Eigen::VectorXd jtf_{};
  bool jtf_ready_{false};
  bool j_ready_{false};       // J_ = L^-T Q for the current L (else not formed yet)
  int q_{0};                  // active constraints (equalities first, then inequalities)
  int num_eq_active_{0};      // equalities in the factorisation (the first slots)
  Eigen::VectorXi active_{};  // code per active slot: j >= 0 inequality row,
                              // -1 - j equality row j
  Eigen::VectorXd u_{};       // multipliers of the active slots (n)
  Eigen::VectorXd np_{};      // normal of the constraint being added (n)
  Eigen::VectorXi nz_{};      // its non-zero entries, when at most n/4 (n/4 + 1)
  int num_nz_{0};             // their count; > n/4: np_ is taken as dense
  Eigen::VectorXd d_{};       // J' np (n)
  Eigen::VectorXd z_{};       // primal step direction (n)
  Eigen::VectorXd r_{};       // dual step direction (n)
  Eigen::VectorXd tmp_{};     // scratch (n)
  Eigen::VectorXd x_{};       // primal iterate (n)
  // Slack of the inequalities, slack_ = w - G x (m): >= 0 on a satisfied row, its negative
  // part is the violation. Set by mostViolatedRow() for the iterate of that scan; finish()
  // reuses it when slack_current_ says that x_ has not moved since.
  Eigen::VectorXd slack_{};
  bool bad_data_{false};           // the violation scan found a NaN or Inf in G
  bool slack_current_{false};      // slack_ = w - G x for the current x_
  Eigen::VectorXd row_norm_{};     // ||G_i||_2 (m), -1 until needed in this solve
  Eigen::VectorXd lambda_{};       // (m)
  Eigen::VectorXd mu_{};           // (m_eq)
  Eigen::VectorXd res_n_{};        // residual scratch (n)
  Eigen::VectorXd res_eq_{};       // residual scratch (m_eq)
  Eigen::VectorXi active_flag_{};  // per inequality row: 1 if active (m)
  Eigen::VectorXi warm_{};         // warm active set (n)
  int num_warm_{0};
  Eigen::MatrixXd empty_A_{};  // 0 x n, for solves without equalities
  Eigen::VectorXd empty_b_{};
  Eigen::VectorXi active_out_{};  // active inequality rows at exit (n)
  int num_active_out_{0};
  int iterations_{0};
  // loadWarmSet(): with at most this many free directions after the load, all negative
  // multipliers leave per round.
  static constexpr int kNearVertexFree = 8;
  // Additions since x_ and u_ were last formed by recomputePrimalDual().
  static constexpr int kRecomputeEvery = 8;
  int adds_since_recompute_{0};
};

QpSolver::Workspace::Workspace(int n, int m, int me) : n_(n), m_(m), me_(me) {
  L_.setZero(n, n);
  J_.setZero(n, n);
  R_.setZero(n, n);
  active_.setZero(n);
  u_.setZero(n);
  np_.setZero(n);
  ext_.setZero(n);
  jtf_.setZero(n);
  nz_.setZero(n / 4 + 1);
  d_.setZero(n);
  z_.setZero(n);
  r_.setZero(n);
  tmp_.setZero(n);
  x_.setZero(n);
  slack_.setZero(m);
  row_norm_.setZero(m);
  lambda_.setZero(m);
  mu_.setZero(me);
  res_n_.setZero(n);
  res_eq_.setZero(me);
  active_flag_.setZero(m);
  warm_.setZero(n);
  active_out_.setZero(n);
  empty_A_.resize(0, n);
  empty_b_.resize(0);
}

QpSolver::QpSolver(int n, int m_ineq, int m_eq, const Settings& settings)
    : n_(n), m_(m_ineq), me_(m_eq), settings_(settings) {
  if (n < 1) {
    throw std::invalid_argument("qp::QpSolver: n = " + std::to_string(n) + ": must be >= 1");
  }
  if (m_ineq < 0) {
    throw std::invalid_argument("qp::QpSolver: m_ineq = " + std::to_string(m_ineq) +
                                ": must be >= 0");
  }
  if (m_eq < 0) {
    throw std::invalid_argument("qp::QpSolver: m_eq = " + std::to_string(m_eq) + ": must be >= 0");
  }
  settings_.validate();
  work_ = std::make_unique<Workspace>(n, m_ineq, m_eq);
}

QpSolver::~QpSolver() = default;
QpSolver::QpSolver(QpSolver&& other) noexcept = default;
QpSolver& QpSolver::operator=(QpSolver&& other) noexcept = default;

void QpSolver::setSettings(const Settings& settings) {
  settings.validate();
  settings_ = settings;
}

void QpSolver::setWarmStart(const Eigen::Ref<const Eigen::VectorXi>& active_rows) {
  Workspace& ws = *work_;
  ws.num_warm_ = static_cast<int>(std::min<Eigen::Index>(active_rows.size(), n_));
  ws.warm_.head(ws.num_warm_) = active_rows.head(ws.num_warm_);
}

void QpSolver::resetWarmStart() { work_->num_warm_ = 0; }

const Eigen::VectorXd& QpSolver::x() const { return work_->x_; }
const Eigen::VectorXd& QpSolver::lambda() const { return work_->lambda_; }
const Eigen::VectorXd& QpSolver::mu() const { return work_->mu_; }

Eigen::VectorBlock<const Eigen::VectorXi> QpSolver::activeSet() const {
  const Workspace& ws = *work_;
  return ws.active_out_.head(ws.num_active_out_);
}

bool QpSolver::isActive(int i) const { return work_->active_flag_[i] != 0; }

Status QpSolver::solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
                       const Eigen::Ref<const Eigen::VectorXd>& f,
                       const Eigen::Ref<const Eigen::MatrixXd>& G,
                       const Eigen::Ref<const Eigen::VectorXd>& w,
                       const Eigen::Ref<const Eigen::MatrixXd>& A,
                       const Eigen::Ref<const Eigen::VectorXd>& b, WarmStart warm_start) {
  checkSize("H", H.rows(), H.cols(), n_, n_);
  checkSize("f", f.rows(), f.cols(), n_, 1);
  checkSize("G", G.rows(), G.cols(), m_, n_);
  checkSize("w", w.rows(), w.cols(), m_, 1);
  checkSize("A", A.rows(), A.cols(), me_, n_);
  checkSize("b", b.rows(), b.cols(), me_, 1);
  const auto t0 = std::chrono::steady_clock::now();
  const Status status =
      work_->solve(H, f, G, w, A, b, settings_, warm_start == WarmStart::kActiveSet, &info_);
  const auto t1 = std::chrono::steady_clock::now();
  info_.solve_time_us = std::chrono::duration<double, std::micro>(t1 - t0).count();
  return status;
}

Status QpSolver::solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
                       const Eigen::Ref<const Eigen::VectorXd>& f,
                       const Eigen::Ref<const Eigen::MatrixXd>& G,
                       const Eigen::Ref<const Eigen::VectorXd>& w, WarmStart warm_start) {
  if (me_ != 0) {
    throw std::invalid_argument("qp::QpSolver::solve: the solver was built with m_eq = " +
                                std::to_string(me_) + ": pass A and b");
  }
  return solve(H, f, G, w, work_->empty_A_, work_->empty_b_, warm_start);
}

Status QpSolver::solve(const Problem& p, WarmStart warm_start) {
  if (me_ == 0 && p.A.size() == 0 && p.b.size() == 0) {
    return solve(p.H, p.f, p.G, p.w, warm_start);
  }
  return solve(p.H, p.f, p.G, p.w, p.A, p.b, warm_start);
}

Status QpSolver::Workspace::solve(const Eigen::Ref<const Eigen::MatrixXd>& H,
                                  const Eigen::Ref<const Eigen::VectorXd>& f,
                                  const Eigen::Ref<const Eigen::MatrixXd>& G,
                                  const Eigen::Ref<const Eigen::VectorXd>& w,
                                  const Eigen::Ref<const Eigen::MatrixXd>& A,
                                  const Eigen::Ref<const Eigen::VectorXd>& b,
                                  const Settings& settings, bool warm, Info* info) {
  *info = Info{};
  bad_data_ = false;
  slack_current_ = false;
  iterations_ = 0;
  q_ = 0;
  x_.setZero();
  u_.setZero();

  // Data check. G is checked by the first violation scan instead of a pass of its own:
  // with x finite, a NaN or Inf in row i makes (G x)_i non-finite (Inf * 0 is NaN).
  row_norm_.setConstant(-1.0);  // ||G_i|| computed by mostViolatedRow() when row i is violated
  if (!H.allFinite() || !f.allFinite() || !w.allFinite() || !A.allFinite() || !b.allFinite()) {
    finish(H, f, G, w, A, b, Status::kInvalid, info);
    return Status::kInvalid;
  }
  if (!factorize(H, settings.pd_tol)) {
    // Non-finite pivots were excluded above, so this is a genuine loss of definiteness.
    finish(H, f, G, w, A, b, Status::kNonConvex, info);
    return Status::kNonConvex;
  }

  const bool use_warm = warm && num_warm_ > 0;
  bool rejected = false;
  Status status = run(G, w, A, b, f, settings, use_warm, &rejected);
  if (use_warm && !bad_data_ && (rejected || status == Status::kInvalid)) {
    rejected = true;
    iterations_ = 0;
    status = run(G, w, A, b, f, settings, false, &rejected);
  }
  info->warm_started = use_warm && !rejected;
  info->warm_start_rejected = use_warm && rejected;
  finish(H, f, G, w, A, b, status, info);
  return status;
}

TCMPC_AVX2_CLONES bool QpSolver::Workspace::factorize(const Eigen::Ref<const Eigen::MatrixXd>& H,
                                                      double pd_tol) {
  // Left-looking Cholesky on the lower triangle, in place in L_: column j is H's minus an
  // axpy of every earlier column, on contiguous memory (the compiler vectorises the loops;
  // Eigen block products of these small sizes cost several times more in set-up).
  const double max_diag = H.diagonal().maxCoeff();
  if (!(max_diag > 0.0)) return false;
  const double threshold = pd_tol * max_diag;
  const Eigen::Index ld = L_.outerStride();
  double* const l = L_.data();
  for (int j = 0; j < n_; ++j) {
    double* const cj = l + j * ld;
    const double* const hj = H.col(j).data();
    for (int i = j; i < n_; ++i) cj[i] = hj[i];
    int k = 0;
    for (; k + 4 <= j; k += 4) {  // four columns per pass: a quarter of the loads of cj
      const double* __restrict c0 = l + k * ld;
      const double* __restrict c1 = c0 + ld;
      const double* __restrict c2 = c1 + ld;
      const double* __restrict c3 = c2 + ld;
      const double a0 = c0[j], a1 = c1[j], a2 = c2[j], a3 = c3[j];
      // Zero blocks (a block-diagonal H, e.g. the slack block of a softened MPC) cost nothing.
      if (a0 == 0.0 && a1 == 0.0 && a2 == 0.0 && a3 == 0.0) continue;
      double* __restrict out = cj;
      for (int i = j; i < n_; ++i) out[i] -= a0 * c0[i] + a1 * c1[i] + a2 * c2[i] + a3 * c3[i];
    }
    for (; k < j; ++k) {
      const double* __restrict ck = l + k * ld;
      const double a = ck[j];
      double* __restrict out = cj;
      for (int i = j; i < n_; ++i) out[i] -= a * ck[i];
    }
    const double pivot = cj[j];
    if (!(pivot > threshold)) return false;
    const double d = std::sqrt(pivot);
    cj[j] = d;
    const double inv = 1.0 / d;
    for (int i = j + 1; i < n_; ++i) cj[i] *= inv;
  }
  j_ready_ = false;
  return true;
}

TCMPC_FMA_CLONES void QpSolver::Workspace::resetFactorization() {
  // J = L^-T (upper triangular). From L (L^-1) = I, column r of J (row r of L^-1) is
  //   J_r = (e_r - sum_{i<r} L_ri J_i) / L_rr,
  // whose terms J_i are zero below row i: the left-looking loop of factorize(), four
  // columns per pass, on contiguous columns of J.
  const Eigen::Index ld = J_.outerStride();
  const Eigen::Index ll = L_.outerStride();
  double* const jm = J_.data();
  const double* const l = L_.data();
  for (int r = 0; r < n_; ++r) {
    double* __restrict out = jm + r * ld;
    for (int i = 0; i < n_; ++i) out[i] = 0.0;
    out[r] = 1.0;
    int i = 0;
    for (; i + 4 <= r; i += 4) {
      const double* __restrict c0 = jm + i * ld;
      const double* __restrict c1 = c0 + ld;
      const double* __restrict c2 = c1 + ld;
      const double* __restrict c3 = c2 + ld;
      const double a0 = l[r + i * ll], a1 = l[r + (i + 1) * ll], a2 = l[r + (i + 2) * ll],
                   a3 = l[r + (i + 3) * ll];
      if (a0 == 0.0 && a1 == 0.0 && a2 == 0.0 && a3 == 0.0) continue;
      for (int k = 0; k <= i + 3; ++k) out[k] -= a0 * c0[k] + a1 * c1[k] + a2 * c2[k] + a3 * c3[k];
    }
    for (; i < r; ++i) {
      const double* __restrict ci = jm + i * ld;
      const double a = l[r + i * ll];
      for (int k = 0; k <= i; ++k) out[k] -= a * ci[k];
    }
    const double inv = 1.0 / l[r + r * ll];
    for (int k = 0; k <= r; ++k) out[k] *= inv;
  }
  for (int c = 0; c < n_; ++c) ext_[c] = c;
  q_ = 0;
  j_ready_ = true;
  jtf_ready_ = false;
}

void QpSolver::Workspace::ensureFactorization() {
  if (!j_ready_) resetFactorization();
}

TCMPC_AVX2_CLONES void QpSolver::Workspace::unconstrainedMinimum(
    const Eigen::Ref<const Eigen::VectorXd>& f) {
  // x = -H^-1 f = -L^-T (L^-1 f): forward substitution in axpy form, then back substitution
  // in dot form, both on contiguous columns of L.
  const Eigen::Index ld = L_.outerStride();
  const double* const l = L_.data();
  double* const y = x_.data();
  for (int i = 0; i < n_; ++i) y[i] = -f[i];
  for (int i = 0; i < n_; ++i) {
    const double* const ci = l + i * ld;
    const double yi = y[i] / ci[i];
    y[i] = yi;
    for (int r = i + 1; r < n_; ++r) y[r] -= yi * ci[r];
  }
  for (int i = n_ - 1; i >= 0; --i) {
    // Four partial sums: a quarter of the chain of dependent additions, which bounds the
    // time of a solve that ends at the unconstrained minimum (most MPC steps).
    const double* __restrict ci = l + i * ld;
    double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
    int r = i + 1;
    for (; r + 4 <= n_; r += 4) {
      a0 += ci[r] * y[r];
      a1 += ci[r + 1] * y[r + 1];
      a2 += ci[r + 2] * y[r + 2];
      a3 += ci[r + 3] * y[r + 3];
    }
    for (; r < n_; ++r) a0 += ci[r] * y[r];
    y[i] = (y[i] - ((a0 + a1) + (a2 + a3))) / ci[i];
  }
  q_ = 0;
}

TCMPC_FMA_CLONES void QpSolver::Workspace::loadNormal(const Eigen::Ref<const Eigen::MatrixXd>& G,
                                                      const Eigen::Ref<const Eigen::MatrixXd>& A,
                                                      int code) {
  if (code >= 0) {
    np_ = -G.row(code).transpose();
  } else {
    np_ = -A.row(-1 - code).transpose();
  }
  // MPC rows are sparse (a bound has one entry, a stage-i state row 4 i of 4 N): note the
  // non-zeros so that J' np costs one row of J per entry when there are few of them.
  num_nz_ = 0;
  for (int i = 0; i < n_ && num_nz_ <= n_ / 4; ++i) {
    if (np_[i] != 0.0) nz_[num_nz_++] = i;
  }
}

TCMPC_FMA_CLONES void QpSolver::Workspace::formD() {
  if (num_nz_ > n_ / 4) {
    d_.noalias() = J_.transpose() * np_;
    return;
  }
  d_.setZero();
  for (int k = 0; k < num_nz_; ++k) d_.noalias() += np_[nz_[k]] * J_.row(nz_[k]).transpose();
}

TCMPC_FMA_CLONES double QpSolver::Workspace::computeStep() {
  formD();
  const int free = n_ - q_;
  // z = J2 d2 (zero at a vertex, free = 0).
  combineColumns(J_.data() + q_ * J_.outerStride(), J_.outerStride(), n_, free, d_.data() + q_,
                 z_.data());
  // r = R^-1 d1 by back substitution.
  r_.head(q_) = d_.head(q_);
  upperSolveInPlace(q_, r_.data());
  return free > 0 ? d_.tail(free).norm() : 0.0;
}

TCMPC_FMA_CLONES bool QpSolver::Workspace::addToFactorization(int code, double dependence_tol,
                                                              bool d_current) {
  // d = J' np for the current J (unless computeStep() just formed it for this J and np).
  // Rotations of the free columns (j, j+1), j = q .. n-2, carry d(q..n-1) into d(n-1);
  // then that column moves to slot q and the others one to the right (a permutation of
  // free columns, as harmless as the rotations: only J2 J2' and the new column matter).
  // Sweeping upwards keeps a fresh J = L^-T (upper triangular) sparse: rotation j touches
  // rows 0..j+1 only (ext_ tracks each column's last non-zero row), about half the work of
  // sweeping down into column q, which fills every column at the first rotation.
  if (q_ >= n_) return false;
  if (!d_current) formD();
  const int free = n_ - q_;
  if (!(d_.tail(free).norm() > dependence_tol * d_.norm())) return false;
  active_[q_] = code;
  for (int j = q_; j < n_ - 1; ++j) {
    if (d_[j] == 0.0) continue;
    double c = 1.0;
    double s = 0.0;
    d_[j + 1] = givens(d_[j + 1], d_[j], &c, &s);  // c = d_{j+1} / h, s = d_j / h
    d_[j] = 0.0;
    const int last = std::max(ext_[j], ext_[j + 1]);
    rotateColumns(J_, j, j + 1, c, -s, last + 1);
    rotateJtf(j, c, -s);
    ext_[j] = ext_[j + 1] = last;
  }
  if (free > 1) {
    tmp_ = J_.col(n_ - 1);
    const int last = ext_[n_ - 1];
    std::memmove(J_.col(q_ + 1).data(), J_.col(q_).data(),
                 sizeof(double) * static_cast<size_t>(J_.outerStride()) * (free - 1));
    J_.col(q_) = tmp_;
    for (int c = n_ - 1; c > q_; --c) ext_[c] = ext_[c - 1];
    ext_[q_] = last;
    d_[q_] = d_[n_ - 1];
    d_[n_ - 1] = 0.0;
    if (jtf_ready_) {
      const double moved = jtf_[n_ - 1];
      for (int c = n_ - 1; c > q_; --c) jtf_[c] = jtf_[c - 1];
      jtf_[q_] = moved;
    }
  }
  R_.col(q_).head(q_ + 1) = d_.head(q_ + 1);
  ++q_;
  return true;
}

TCMPC_FMA_CLONES void QpSolver::Workspace::dropFromFactorization(int k) {
  // Remove slot k: shift R's columns left, then restore the triangle with rotations of
  // rows (j, j+1), applied to the columns (j, j+1) of J as well.
  for (int c = k; c < q_ - 1; ++c) {
    R_.col(c).head(c + 2) = R_.col(c + 1).head(c + 2);
    active_[c] = active_[c + 1];
    u_[c] = u_[c + 1];
  }
  for (int j = k; j < q_ - 1; ++j) {
    double c = 1.0;
    double s = 0.0;
    R_(j, j) = givens(R_(j, j), R_(j + 1, j), &c, &s);
    R_(j + 1, j) = 0.0;
    for (int col = j + 1; col < q_ - 1; ++col) {
      const double a = R_(j, col);
      const double bb = R_(j + 1, col);
      R_(j, col) = c * a + s * bb;
      R_(j + 1, col) = -s * a + c * bb;
    }
    const int last = std::max(ext_[j], ext_[j + 1]);
    rotateColumns(J_, j, j + 1, c, s, last + 1);
    rotateJtf(j, c, s);
    ext_[j] = ext_[j + 1] = last;
  }
  --q_;
  u_[q_] = 0.0;
}

void QpSolver::Workspace::recomputePrimalDual(const Eigen::Ref<const Eigen::VectorXd>& f,
                                              const Eigen::Ref<const Eigen::VectorXd>& w,
                                              const Eigen::Ref<const Eigen::VectorXd>& b) {
  // With L^-1 N = Q1 R and J = L^-T [Q1 Q2]: the minimum on the active set (N' x = b_A) is
  //   x = J1 R^-T b_A - J2 J2' f,   u = R^-1 (R^-T b_A + J1' f).
  for (int i = 0; i < q_; ++i) {  // tmp = R^-T b_A (forward substitution)
    const int code = active_[i];
    tmp_[i] = code >= 0 ? -w[code] : -b[-1 - code];
  }
  upperTransposeSolveInPlace(q_, tmp_.data());
  const int free = n_ - q_;
  if (!jtf_ready_) {  // once per factorisation; the rotations of J keep it current after
    jtf_.noalias() = J_.transpose() * f;
    jtf_ready_ = true;
  }
  if (q_ > 0) u_.head(q_) = jtf_.head(q_) + tmp_.head(q_);
  // x = J [R^-T b_A; -J2' f], one pass over J.
  if (free > 0) tmp_.tail(free) = -jtf_.tail(free);
  combineColumns(J_.data(), J_.outerStride(), n_, n_, tmp_.data(), x_.data());
  if (q_ > 0) upperSolveInPlace(q_, u_.data());
}

TCMPC_FMA_CLONES void QpSolver::Workspace::upperSolveInPlace(int q, double* y) const {
  // Column (axpy) form: y_i is final once the columns right of it are subtracted, and each
  // subtraction is a contiguous column of R, with no chain of dependent additions (the dot
  // form, along R's rows, is one long chain of them per entry). Four columns per pass
  // above the diagonal block: a quarter of the loads and stores of y.
  const Eigen::Index ld = R_.outerStride();
  const double* const r = R_.data();
  int i = q - 1;
  for (; i >= 0 && (i + 1) % 4 != 0; --i) {  // single columns until i + 1 is a multiple of 4
    const double* __restrict ci = r + i * ld;
    const double yi = y[i] / ci[i];
    y[i] = yi;
    double* __restrict out = y;
    for (int k = 0; k < i; ++k) out[k] -= yi * ci[k];
  }
  for (; i >= 3; i -= 4) {  // columns i-3 .. i: their 4 x 4 triangle, then one pass above it
    const int b = i - 3;
    const double* __restrict c0 = r + b * ld;
    const double* __restrict c1 = c0 + ld;
    const double* __restrict c2 = c1 + ld;
    const double* __restrict c3 = c2 + ld;
    const double y3 = y[b + 3] / c3[b + 3];
    const double y2 = (y[b + 2] - y3 * c3[b + 2]) / c2[b + 2];
    const double y1 = (y[b + 1] - y3 * c3[b + 1] - y2 * c2[b + 1]) / c1[b + 1];
    const double y0 = (y[b] - y3 * c3[b] - y2 * c2[b] - y1 * c1[b]) / c0[b];
    y[b] = y0;
    y[b + 1] = y1;
    y[b + 2] = y2;
    y[b + 3] = y3;
    double* __restrict out = y;
    for (int k = 0; k < b; ++k) out[k] -= y0 * c0[k] + y1 * c1[k] + y2 * c2[k] + y3 * c3[k];
  }
}

TCMPC_FMA_CLONES void QpSolver::Workspace::upperTransposeSolveInPlace(int q, double* y) const {
  // R' is lower triangular with R's columns as its rows: entry i is a dot of column i with
  // y(0..i-1), summed in four independent partial sums (a chain a quarter as long).
  const Eigen::Index ld = R_.outerStride();
  const double* const r = R_.data();
  for (int i = 0; i < q; ++i) {
    const double* __restrict ci = r + i * ld;
    double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
    int k = 0;
    for (; k + 4 <= i; k += 4) {
      a0 += ci[k] * y[k];
      a1 += ci[k + 1] * y[k + 1];
      a2 += ci[k + 2] * y[k + 2];
      a3 += ci[k + 3] * y[k + 3];
    }
    for (; k < i; ++k) a0 += ci[k] * y[k];
    y[i] = (y[i] - ((a0 + a1) + (a2 + a3))) / ci[i];
  }
}

void QpSolver::Workspace::clipMultipliers() {
  // Inequality multipliers of an S-pair are >= 0 in exact arithmetic; clip rounding so
  // that the ratio test never produces a negative step.
  for (int i = 0; i < q_; ++i) {
    if (active_[i] >= 0 && u_[i] < 0.0) u_[i] = 0.0;
  }
}

Status QpSolver::Workspace::run(const Eigen::Ref<const Eigen::MatrixXd>& G,
                                const Eigen::Ref<const Eigen::VectorXd>& w,
                                const Eigen::Ref<const Eigen::MatrixXd>& A,
                                const Eigen::Ref<const Eigen::VectorXd>& b,
                                const Eigen::Ref<const Eigen::VectorXd>& f,
                                const Settings& settings, bool warm, bool* rejected) {
  slack_current_ = false;
  active_flag_.setZero();
  if (warm && !warmSetIsConsistent()) {  // before doing any work
    *rejected = true;
    return Status::kInvalid;
  }
  q_ = 0;
  adds_since_recompute_ = 0;
  j_ready_ = false;  // a retry after a rejected warm set starts from J = L^-T again
  if (me_ > 0 || warm) ensureFactorization();
  if (!addEqualities(G, A, f, w, b, settings.primal_tol, settings.dependence_tol)) {
    return Status::kInfeasible;
  }
  num_eq_active_ = q_;
  if (warm) {
    if (!loadWarmSet(G, A, f, w, b, settings.dependence_tol)) {
      *rejected = true;
      return Status::kInvalid;
    }
  } else if (j_ready_) {
    recomputePrimalDual(f, w, b);
  } else {
    unconstrainedMinimum(f);
  }
  for (;;) {
    const int p = mostViolatedRow(G, w, settings.primal_tol);
    if (p == kNonFiniteRow) {
      bad_data_ = true;  // not the warm set's fault: no cold retry
      return Status::kInvalid;
    }
    if (p == kZeroRowInfeasible) return Status::kInfeasible;
    if (p < 0 && adds_since_recompute_ > 0) {
      // x and u were updated along the steps since the last recomputation: form them
      // exactly on the final active set, then scan again.
      recomputePrimalDual(f, w, b);
      clipMultipliers();
      adds_since_recompute_ = 0;
      continue;
    }
    if (p < 0) {
      slack_current_ = true;  // slack_ = w - G x for the x returned: finish() reuses it
      return x_.allFinite() ? Status::kSolved : Status::kInvalid;
    }
    if (const std::optional<Status> stop = takeStep(p, G, w, A, b, f, settings)) return *stop;
  }
}

bool QpSolver::Workspace::warmSetIsConsistent() {
  // active_flag_ is zero on entry and on exit.
  for (int i = 0; i < num_warm_; ++i) {
    const int row = warm_[i];
    if (row < 0 || row >= m_ || active_flag_[row] != 0) {
      active_flag_.setZero();
      return false;
    }
    active_flag_[row] = 1;
  }
  active_flag_.setZero();
  return true;
}

bool QpSolver::Workspace::addEqualities(const Eigen::Ref<const Eigen::MatrixXd>& G,
                                        const Eigen::Ref<const Eigen::MatrixXd>& A,
                                        const Eigen::Ref<const Eigen::VectorXd>& f,
                                        const Eigen::Ref<const Eigen::VectorXd>& w,
                                        const Eigen::Ref<const Eigen::VectorXd>& b,
                                        double primal_tol, double dependence_tol) {
  // A dependent equality is either redundant or contradicts the others.
  bool skipped_equality = false;
  for (int j = 0; j < me_; ++j) {
    loadNormal(G, A, -1 - j);
    if (!addToFactorization(-1 - j, dependence_tol)) skipped_equality = true;
  }
  if (skipped_equality) {
    recomputePrimalDual(f, w, b);
    res_eq_.noalias() = A * x_;
    for (int j = 0; j < me_; ++j) {
      const double rn = A.row(j).norm();
      if (std::abs(res_eq_[j] - b[j]) > primal_tol * std::max(rn, 1.0)) return false;
    }
  }
  return true;
}

bool QpSolver::Workspace::loadWarmSet(const Eigen::Ref<const Eigen::MatrixXd>& G,
                                      const Eigen::Ref<const Eigen::MatrixXd>& A,
                                      const Eigen::Ref<const Eigen::VectorXd>& f,
                                      const Eigen::Ref<const Eigen::VectorXd>& w,
                                      const Eigen::Ref<const Eigen::VectorXd>& b,
                                      double dependence_tol) {
  for (int i = 0; i < num_warm_ && q_ < n_; ++i) {
    const int row = warm_[i];
    loadNormal(G, A, row);
    if (addToFactorization(row, dependence_tol)) active_flag_[row] = 1;
  }
  // Rounds until no multiplier is negative: drop, then form the minimum on the smaller set
  // again. Near a vertex (at most kNearVertexFree free directions after the load) every
  // row with a negative multiplier leaves in the same round (from the last slot down, so
  // the slots still to be visited keep their index); elsewhere the most negative one. The
  // softened MPC's warm sets (40-48 rows of 48, bang-bang plans that reverse) end with
  // fewer rows to re-enter with the former (the softened tail of the recorded flight: 997
  // -> 903 iterations); the shifted warm sets of the hard problem, further from a vertex,
  // with the latter (all at once, a run of hard frames of the rendered flight took 6-13
  // iterations instead of 3-5).
  const bool near_vertex = n_ - q_ <= kNearVertexFree;
  for (;;) {
    recomputePrimalDual(f, w, b);
    int worst = -1;
    double worst_value = 0.0;
    for (int i = num_eq_active_; i < q_; ++i) {
      if (u_[i] < worst_value) {
        worst_value = u_[i];
        worst = i;
      }
    }
    if (worst < 0) break;
    if (!near_vertex) {
      active_flag_[active_[worst]] = 0;
      dropFromFactorization(worst);
      continue;
    }
    for (int i = q_ - 1; i >= num_eq_active_; --i) {
      if (!(u_[i] < 0.0)) continue;
      active_flag_[active_[i]] = 0;
      dropFromFactorization(i);
    }
  }
  return x_.allFinite();
}

TCMPC_FMA_CLONES int QpSolver::Workspace::mostViolatedRow(
    const Eigen::Ref<const Eigen::MatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& w,
    double primal_tol) {
  slackKernel(G.data(), G.outerStride(), m_, n_, x_.data(), w.data(), slack_.data());
  if (!allFinite(slack_.data(), m_)) return kNonFiniteRow;
  int p = -1;
  double best = primal_tol;
  for (int i = 0; i < m_; ++i) {
    const double si = slack_[i];
    // Only a row with negative slack can be violated: its norm is needed there alone.
    if (!(si < 0.0) || active_flag_[i] != 0) continue;
    if (row_norm_[i] < 0.0) row_norm_[i] = G.row(i).norm();
    if (row_norm_[i] == 0.0) {  // a zero row reads 0 <= w_i
      if (si < -primal_tol) return kZeroRowInfeasible;
      continue;
    }
    const double v = -si / row_norm_[i];
    if (v > best) {
      best = v;
      p = i;
    }
  }
  return p;
}

std::optional<Status> QpSolver::Workspace::takeStep(
    int p, const Eigen::Ref<const Eigen::MatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& w,
    const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
    const Eigen::Ref<const Eigen::VectorXd>& f, const Settings& settings) {
  ensureFactorization();  // a no-op unless this is the first step from -H^-1 f
  loadNormal(G, A, p);
  double up = 0.0;  // multiplier of p along the path
  for (;;) {
    if (iterations_ >= settings.max_iterations) {
      // After partial steps x is between two S-pairs; return the minimum on the current
      // active set instead, so that the capped iterate is dual feasible.
      recomputePrimalDual(f, w, b);
      clipMultipliers();
      return Status::kMaxIterations;
    }
    // Primal direction z, dual direction r, step lengths.
    const double d2 = computeStep();
    const bool primal_step = d2 > settings.dependence_tol * d_.norm();
    int k = -1;
    double t1 = kInf;
    for (int i = num_eq_active_; i < q_; ++i) {
      if (r_[i] > 0.0) {
        const double ratio = u_[i] / r_[i];
        if (ratio < t1) {
          t1 = ratio;
          k = i;
        }
      }
    }
    if (!primal_step && k < 0) return Status::kInfeasible;
    ++iterations_;
    const double slack_p = w[p] - G.row(p).dot(x_);  // < 0 until p is reached
    const double t2 = primal_step ? std::max(-slack_p, 0.0) / (d2 * d2) : kInf;
    const double t = std::min(t1, t2);
    if (primal_step) x_ += t * z_;
    u_.head(q_) -= t * r_.head(q_);
    up += t;
    if (primal_step && t2 <= t1) {
      // Full step: p becomes active; x is now the minimum on the enlarged set.
      if (!addToFactorization(p, settings.dependence_tol, true)) return Status::kInvalid;
      u_[q_ - 1] = up;
      active_flag_[p] = 1;
      // x and u are the Goldfarb-Idnani updates along the path; the exact minimum on the
      // active set (recomputePrimalDual(), about a seventh of a softened solve's time) is
      // formed every kRecomputeEvery additions, which bounds their drift, and always before
      // the solve ends (run()).
      if (++adds_since_recompute_ >= kRecomputeEvery) {
        recomputePrimalDual(f, w, b);
        adds_since_recompute_ = 0;
      }
      clipMultipliers();
      return std::nullopt;
    }
    // Partial step: constraint in slot k reached a zero multiplier; drop it, same p.
    active_flag_[active_[k]] = 0;
    dropFromFactorization(k);
  }
}

void QpSolver::Workspace::finish(const Eigen::Ref<const Eigen::MatrixXd>& H,
                                 const Eigen::Ref<const Eigen::VectorXd>& f,
                                 const Eigen::Ref<const Eigen::MatrixXd>& G,
                                 const Eigen::Ref<const Eigen::VectorXd>& w,
                                 const Eigen::Ref<const Eigen::MatrixXd>& A,
                                 const Eigen::Ref<const Eigen::VectorXd>& b, Status status,
                                 Info* info) {
  info->status = status;
  info->iterations = iterations_;
  lambda_.setZero();
  mu_.setZero();
  active_flag_.setZero();
  num_active_out_ = 0;
  const bool have_iterate = status != Status::kInvalid && status != Status::kNonConvex;
  if (!have_iterate) {
    x_.setZero();
    q_ = 0;
    return;
  }
  for (int i = 0; i < q_; ++i) {
    const int code = active_[i];
    if (code >= 0) {
      lambda_[code] = u_[i];
      active_flag_[code] = 1;
      active_out_[num_active_out_++] = code;
    } else {
      mu_[-1 - code] = u_[i];
    }
  }
  info->active_constraints = num_active_out_;
  // The next warm solve starts from this active set unless setWarmStart() says otherwise.
  num_warm_ = num_active_out_;
  warm_.head(num_warm_) = active_out_.head(num_warm_);

  res_n_.noalias() = H * x_;
  info->objective = 0.5 * x_.dot(res_n_) + f.dot(x_);
  res_n_ += f;
  // G' lambda over the active rows only (lambda is zero elsewhere).
  for (int i = 0; i < num_active_out_; ++i) {
    const int row = active_out_[i];
    res_n_.noalias() += lambda_[row] * G.row(row).transpose();
  }
  res_n_.noalias() += A.transpose() * mu_;
  info->dual_residual = res_n_.lpNorm<Eigen::Infinity>();
  if (!slack_current_) {  // otherwise the last violation scan's slack_ is at this very x
    slackKernel(G.data(), G.outerStride(), m_, n_, x_.data(), w.data(), slack_.data());
  }
  double primal = 0.0;
  double comp = 0.0;
  for (int i = 0; i < m_; ++i) {
    primal = std::max(primal, -slack_[i]);
    comp = std::max(comp, std::abs(lambda_[i] * slack_[i]));
  }
  if (me_ > 0) {
    res_eq_.noalias() = A * x_;
    res_eq_ -= b;
    primal = std::max(primal, res_eq_.lpNorm<Eigen::Infinity>());
  }
  info->primal_residual = primal;
  info->complementarity = comp;
}

}  // namespace tcmpc::qp
