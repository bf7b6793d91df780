#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <memory>

#include "tcmpc/control/controller.h"
#include "tcmpc/qp/qp.h"

namespace tcmpc::control {

/// Which constraints the MPC carries (paper Sec. 3 baselines and the proposed TC-MPC).
enum class MpcVariant {
  kUnconstrained,  ///< `mpc`: closed form, no constraints
  kInput,          ///< `mpc1`: u_min <= u(k+i) <= u_max (Allibert et al. style)
  kInputState,     ///< `mpc2`: input bounds and state rows on e(k+i), i = 1..N (box or
                   ///< visibility, MpcSettings::state_set)
  kTerminal,       ///< `tcmpc`: mpc2 + |e(k+N)| <= eps_term + DARE terminal cost
};

/// Where each block of constraint rows of the hard problem G U <= w sits (DESIGN section
/// 5), for U = [u(k); ...; u(k+N-1)]: input upper and lower bounds (4N each, row 4i + d
/// of a block is dimension d of stage i), state upper and lower bounds on e(k+i+1)
/// (4N each, mpc2 and tcmpc), terminal upper and lower bounds on e(k+N) (4 each, tcmpc).
/// An absent block has size 0 and starts where the next would. State row 4i + d is, with
/// state_set = box, e_d(k+i+1) <= e_max_d (upper block) or >= e_min_d (lower block); with
/// state_set = visibility, rows d = 0, 1 are the visibility rows of x and y instead
/// (upper: x_n <= a_n x_hi - S/2, lower: x_n >= a_n x_lo + S/2, see VisibilityWindow),
/// multiplied by px (x) or py (y) so that they and their slacks are in pixels at
/// a_n = 1 m, and d = 2, 3 keep the box on a_n and theta.
struct MpcRowLayout {
  int input_upper{0};
  int input_lower{0};
  int state_upper{0};
  int state_lower{0};
  int terminal_upper{0};
  int terminal_lower{0};
  int staged{0};  ///< rows [0, staged) belong to a horizon stage (input and state blocks)
  int rows{0};    ///< all hard rows

  static MpcRowLayout of(MpcVariant variant, int horizon);
  bool hasState() const { return state_lower > state_upper; }
  bool hasTerminal() const { return rows > staged; }
};

/// Condensed linear MPC on the feature error (paper eq. 12-20, DESIGN section 5).
///
/// Model, re-linearised at every step: e(k+i+1) = e(k+i) + B u(k+i), B = Ts L_u, so that
/// e(k+i) = e(k) + B (u(k) + ... + u(k+i-1)) (A = I makes Phi = [I..I] and Gamma block
/// lower-triangular with every block B). Cost
///   J = sum_{i=0}^{N-1} e(k+i)'Q e(k+i) + u(k+i)'R u(k+i) + (u(k+i)-u(k+i-1))'R_d (..)
///       + e(k+N)'P e(k+N),
/// with P = Q for mpc/mpc1/mpc2 and, for tcmpc, the DARE solution of (I, B, Q, R)
/// (terminal_cost = dare; Q if the DARE iteration does not converge), Q (q) or 0 (none). As a QP in
/// U = [u(k); ...; u(k+N-1)] (4N):
///   min 1/2 U'HU + f'U,  H = 2 (Gamma' Qbar Gamma + Rbar + D'R_d D), f = 2 (...)' e,
/// so that J = 1/2 U'HU + f'U + e'(N Q + P) e.
/// Constraint rows: see MpcRowLayout. A QP that fails (non-convex, invalid data) gives
/// ControlStatus::kQpFailed and u = 0; one that hits the iteration cap returns its
/// dual-feasible iterate clamped to the input bounds (qp_status says MaxIterations).
///
/// When the hard problem is infeasible (far from the target the terminal set is out of
/// reach in N steps) the softened problem is solved: the state and terminal rows get
/// per-dimension slacks s >= 0 (shared along the horizon, an L-infinity softening) with
/// the exact penalty soft_l1 * sum(s) + soft_l2 * |s|^2; input bounds stay hard, so the
/// command never leaves [u_min, u_max]. After a softened step the softened problem is
/// solved first (one solve instead of a failed hard one plus the soft one); zero slacks
/// then mean the hard problem was feasible and its solution is the one returned.
/// Every buffer is sized at construction; update() does not allocate.
class MpcController final : public Controller {
 public:
  /// @throws std::invalid_argument if settings break their rules.
  /// @param geometry camera and target of the visibility rows (state_set = visibility).
  /// @throws std::invalid_argument if settings break their rules, or (state_set =
  ///   visibility, mpc2/tcmpc) if the desired view q* itself lies outside the window.
  MpcController(const MpcSettings& settings, double ts, MpcVariant variant,
                const ImageGeometry& geometry = {});

  ControlOutput update(const ControlInput& in) override;
  void reset() override;
  ControllerKind kind() const override;
  bool lastQp(qp::Problem* problem, Eigen::VectorXd* x, qp::Info* info) const override;

  /// U of the last update (4N): the planned command sequence.
  const Eigen::VectorXd& plan() const { return plan_; }
  /// Terminal weight P of the last update.
  const Eigen::Matrix4d& terminalWeight() const { return P_; }
  int horizon() const { return N_; }
  MpcVariant variant() const { return variant_; }
  const MpcRowLayout& rows() const { return rows_; }
  /// The window of the visibility rows (from the geometry and visibility_margin_px).
  const VisibilityWindow& window() const { return window_; }

 private:
  void buildCost(const Eigen::Matrix4d& B, const Eigen::Vector4d& e);
  void buildHardConstraints(const Eigen::Matrix4d& B, const Eigen::Vector4d& e);
  void buildSoftProblem();
  void shiftWarmStart(const qp::QpSolver& solver, int rows, qp::QpSolver* target);

  MpcSettings s_;
  double ts_;
  MpcVariant variant_;
  int N_;
  int n_;  // 4N decision variables
  MpcRowLayout rows_;
  int m_;   // hard constraint rows (rows_.rows)
  int ns_;  // slack variables of the softened problem (0, 4 or 8)
  Eigen::Matrix4d Q_, R_, Rd_, P_;
  VisibilityWindow window_{};
  // State rows of stage i: C_up e(k+i) <= h_up and C_lo e(k+i) <= h_lo (box: C = +-I;
  // visibility: rows 0, 1 from the window, written in e = q - q*).
  Eigen::Matrix4d C_up_{Eigen::Matrix4d::Identity()}, C_lo_{-Eigen::Matrix4d::Identity()};
  Eigen::Vector4d h_up_{Eigen::Vector4d::Zero()}, h_lo_{Eigen::Vector4d::Zero()};
  Eigen::Vector4d u_prev_{Eigen::Vector4d::Zero()};
  Eigen::MatrixXd H_;
  Eigen::VectorXd f_;
  Eigen::MatrixXd G_;
  Eigen::VectorXd w_;
  Eigen::MatrixXd Hs_;
  Eigen::VectorXd fs_;
  Eigen::MatrixXd Gs_;
  Eigen::VectorXd ws_;
  Eigen::VectorXd plan_;
  Eigen::VectorXd Hx_;  // H U, for the objective without a temporary
  Eigen::VectorXi warm_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  std::unique_ptr<qp::QpSolver> hard_;
  std::unique_ptr<qp::QpSolver> soft_;
  bool have_warm_{false};
  bool last_soft_{false};      // the last QP solved was the softened one
  bool last_softened_{false};  // ... and its slacks were active
  bool last_has_qp_{false};
};

}  // namespace tcmpc::control
