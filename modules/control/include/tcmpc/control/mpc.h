#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <memory>

#include "tcmpc/control/controller.h"
#include "tcmpc/control/terminal.h"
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

/// The speed polytope of input_set = speed_polytope: the rows
/// n_j' v <= b_j, j = 0..11, on the translational input v = (vx, vy, vz) of every stage, a
/// regular dodecahedron inscribed in the ball |v| <= max_speed (limiter.max_speed).
/// - Faces: unit normals n_j = (0, +-phi, +-1) / sqrt(phi^2 + 1) and their two cyclic
///   permutations ((+-1, 0, +-phi), (+-phi, +-1, 0)), phi = (1 + sqrt 5) / 2 (the 12
///   vertices of an icosahedron); offsets b_j = rho (1 - kRoundingMargin) max_speed with
///   rho = phi^2 / sqrt(3 (phi^2 + 1)) = 0.794654 (inradius / circumradius).
/// - Vertices: 20, all on the sphere of radius (1 - kRoundingMargin) max_speed: the 8 cube
///   vertices (+-1, +-1, +-1) / sqrt 3 and (0, +-1/phi, +-phi) / sqrt 3 cyclically (times
///   that radius). Orientation: the one whose symmetry includes the three coordinate
///   reflections, so forward/back, left/right and up/down are bounded alike.
/// - Volume fraction of the ball: 0.66491 (kVolumeFraction).
/// - Worst case: along a face normal it reaches only rho max_speed, 20.5 % short of
///   max_speed (0.205 m/s at 1 m/s); along each axis phi / sqrt 3 = 0.934 max_speed (an
///   edge midpoint), along a cube diagonal the full max_speed.
/// Why a dodecahedron: 12 rows per stage (the QP is dense, 4N variables, so every row
/// costs in each active-set step) for the largest volume and the smallest worst-case
/// shortfall of the few-faced polytopes inscribed in a sphere: cube (6 faces) and octahedron
/// (8) keep 37 % and 32 % of the ball and fall 42 % short, the cuboctahedron (14) 56 % and
/// 29 % short, the truncated octahedron (14) 68 % but 22.5 % short, the icosahedron (20)
/// 61 % and 20.5 % short; the rhombicuboctahedron (26) keeps 76 % and falls 13.7 % short
/// for more than twice the rows.
/// The margin kRoundingMargin (1e-9) keeps a plan that sits on a vertex inside the ball
/// after rounding: the limiter scales any |v| > max_speed, even by one ulp.
struct SpeedPolytope {
  static constexpr int kFaces = 12;
  static constexpr double kInradiusRatio = 0.7946544722917661;   // rho = r / R
  static constexpr double kVolumeFraction = 0.6649088942053267;  // of the ball |v| <= R
  static constexpr double kRoundingMargin = 1e-9;
  Eigen::Matrix<double, kFaces, 3> normals{Eigen::Matrix<double, kFaces, 3>::Zero()};  // unit
  Eigen::Matrix<double, kFaces, 1> offsets{Eigen::Matrix<double, kFaces, 1>::Zero()};  // m/s
  /// @throws std::invalid_argument unless max_speed > 0 and finite.
  static SpeedPolytope of(double max_speed);
};

/// Where each block of constraint rows of the hard problem G U <= w sits (docs/control.md),
/// for U = [u(k); ...; u(k+N-1)], in this order: input upper and lower bounds (4N each,
/// row 4i + d of a block is dimension d of stage i), input speed rows (input_set =
/// speed_polytope only: 12N, row 12i + j is face j of SpeedPolytope on (vx, vy, vz) of
/// stage i), input rate upper and lower bounds (du_max > 0 only: 4N each, row 4i + d bounds
/// u_d(k+i) - u_d(k+i-1), u(k-1) the last command), state upper and lower bounds on
/// e(k+i+1) (4N each, mpc2 and tcmpc), corner rows (state_set = corners only: 8N, row 8i +
/// 2j + c is corner j's coordinate c (0: x, 1: y) at stage i + 1, on the side of the window
/// it faces), terminal upper and lower bounds on e(k+N) (4 each, tcmpc). An absent block has size 0 and starts
/// where the next would. State row 4i + d is, with state_set = box, e_d(k+i+1) <= e_max_d
/// (upper block) or >= e_min_d (lower block); with state_set = visibility, rows d = 0, 1 are
/// the visibility rows of x and y instead (upper: x_n <= a_n x_hi - S/2, lower: x_n >= a_n
/// x_lo + S/2, see VisibilityWindow), multiplied by px (x) or py (y) so that they and their
/// slacks are in pixels at a_n = 1 m, and d = 2, 3 keep the box on a_n and theta; with
/// state_set = corners, rows d = 0, 1 are 0 <= 1 (the corner rows replace them). Input,
/// speed and rate rows are hard in the softened problem too; state and terminal rows get
/// slacks.
struct MpcRowLayout {
  int input_upper{0};
  int input_lower{0};
  int input_speed{0};
  int rate_upper{0};  ///< u(k+i) - u(k+i-1) <= du_max (control.mpc.du_max > 0 only)
  int rate_lower{0};  ///< u(k+i-1) - u(k+i) <= du_max
  int state_upper{0};
  int state_lower{0};
  int corners{0};  ///< the corner rows (state_set = corners only), 8 per stage
  int terminal_upper{0};
  int terminal_lower{0};
  int staged{0};       ///< rows [0, staged) belong to a horizon stage (input, speed, state)
  int rows{0};         ///< all hard rows
  int speed_faces{0};  ///< speed rows per stage (SpeedPolytope::kFaces, or 0: no speed rows)

  static MpcRowLayout of(MpcVariant variant, int horizon, InputSet input_set = InputSet::kBox,
                         bool rate = false, bool corners = false);
  bool hasSpeed() const { return rate_upper > input_speed; }
  bool hasRate() const { return state_upper > rate_upper; }
  bool hasState() const { return state_lower > state_upper; }
  bool hasCorners() const { return staged > corners; }
  bool hasTerminal() const { return rows > staged; }
  /// The row of the next step's problem that is row r of this one moved one stage earlier
  /// (the warm start after a hard solve: stage i becomes stage i-1), -1 for a stage-0 row
  /// (consumed);
  /// terminal and any later rows (slacks) stay where they are.
  int shiftedOneStage(int r) const;
};

/// Condensed linear MPC on the feature error (paper eq. 12-20, docs/control.md).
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
/// model = velocity_lag (docs/control.md) adds the vehicle's velocity to the state,
/// x = (e, v): per axis v(k+1) = a v(k) + (1 - a) u(k), a = exp(-Ts / tau), and
/// e(k+1) = e(k) + L_u [T_v v(k) + (Ts - T_v) u(k)], T_v = diag(tau (1 - a)), the exact
/// integral of the lagged velocity over the step. Condensed:
///   e(k+i) = e(k) + L_u diag(tau (1 - a^i)) v(k) + sum_{l<i} L_u D_{i-1-l} u(k+l),
///   D_m = diag(Ts - tau (1 - a) a^m),
/// still a QP in U alone (v(k) is a known parameter: ControlInput::velocity, else the
/// lag run on the last commands). Stage cost e'Qe + u'Ru as above; the terminal weight
/// is 8 x 8 on x(N) (tcmpc dare: the DARE solution of the augmented (A, B, diag(Q, 0),
/// R); otherwise diag(P, 0)); the state and terminal rows are on the augmented model's
/// e(k+i). tau = 0 gives D_m = Ts: the integrator's prediction.
/// Constraint rows: see MpcRowLayout. A QP that fails (non-convex, invalid data) gives
/// ControlStatus::kQpFailed and u = 0; one that hits the iteration cap returns its
/// dual-feasible iterate clamped to the input bounds (qp_status says MaxIterations).
///
/// When the hard problem is infeasible (far from the target the terminal set is out of
/// reach in N steps) the softened problem is solved: the state and terminal rows get
/// per-dimension slacks s >= 0 (shared along the horizon, an L-infinity softening) with
/// the exact penalty soft_l1 * sum(s) + soft_l2 * |s|^2, every slack in pixels at a_n =
/// 1 m (rows in feature units take it divided by the focal length), so that the hard
/// problem's multipliers stay far below soft_l1 (measured: 0.3 % of it, soft_fallback_test)
/// and the softened answer is the hard one wherever that is feasible; input bounds (box,
/// speed and rate rows) stay hard, so the command never leaves [u_min, u_max] (nor the
/// speed polytope, nor du_max of the last command). After a
/// softened step the softened problem is solved first (one solve instead of a failed hard
/// one plus the soft one); zero slacks then mean the hard problem was feasible and its
/// solution is the one returned. So is it when a terminal row is out of reach of every
/// input within the bounds (the box narrowed by the rate rows from the last command): the
/// hard attempt would only end Infeasible.
///
/// input_set = speed_polytope (mpc1, mpc2, tcmpc; `mpc` has no constraints and ignores it)
/// adds the SpeedPolytope rows of limiter.max_speed on every u(k+i), so that every planned
/// command is inside the limiter's ball and flown as planned. After the solve, each u(k+i)
/// is clamped to the box and then, if the solver's tolerance (or an iteration cap) left it
/// outside a face, scaled towards zero onto the polytope (the box contains zero, so it
/// stays inside the box).
/// Every buffer is sized at construction; update() does not allocate.
class MpcController final : public Controller {
 public:
  /// @param geometry camera and target of the visibility rows (state_set = visibility).
  /// @param limiter the limiter after the controller: its max_speed sizes the speed
  ///   polytope (input_set = speed_polytope); unused otherwise.
  /// @throws std::invalid_argument if settings break their rules, (state_set =
  ///   visibility, mpc2/tcmpc) if the desired view q* itself lies outside the window, or
  ///   (input_set = speed_polytope) if limiter.max_speed is not > 0.
  /// @param lag the vehicle's velocity time constants of model = velocity_lag (unused by
  ///   the integrator).
  /// @throws std::invalid_argument also (velocity_lag) for a time constant outside [0, 10] s.
  MpcController(const MpcSettings& settings, double ts, MpcVariant variant,
                const ImageGeometry& geometry = {}, const LimiterSettings& limiter = {},
                const VelocityLag& lag = {});

  ControlOutput update(const ControlInput& in) override;
  void reset() override;
  ControllerKind kind() const override;
  bool lastQp(qp::Problem* problem, Eigen::VectorXd* x, qp::Info* info) const override;

  /// U of the last update (4N): the planned command sequence.
  const Eigen::VectorXd& plan() const { return plan_; }
  /// Terminal weight P of the last update (model = velocity_lag: its error block).
  const Eigen::Matrix4d& terminalWeight() const { return P_; }
  /// model = velocity_lag: the terminal weight of x(N) = (e(N), v(N)) of the last update
  /// (8 x 8; the DARE solution of the augmented model for tcmpc with terminal_cost = dare).
  const Matrix8d& augmentedTerminalWeight() const { return P8_; }
  /// model = velocity_lag: the vehicle velocity v(k) the last update predicted from
  /// (ControlInput::velocity, or the lag run on this controller's own commands).
  const Eigen::Vector4d& initialVelocity() const { return v0_; }
  int horizon() const { return N_; }
  MpcVariant variant() const { return variant_; }
  const MpcRowLayout& rows() const { return rows_; }
  /// The window of the visibility rows (from the geometry and visibility_margin_px).
  const VisibilityWindow& window() const { return window_; }
  /// The speed rows' polytope (input_set = speed_polytope; all zero otherwise).
  const SpeedPolytope& speedPolytope() const { return speed_; }

 private:
  // Construction: the state rows C e <= h (box or visibility, in pixels), the constant
  // rows of G (input bounds, speed polytope, rate bounds) and the softened problem's slacks.
  void setStateRows(const ImageGeometry& geometry);
  void setConstantRows();
  void setSoftProblem(const ImageGeometry& geometry);
  // update()'s steps: the terminal cost P of this step's B, the constrained solve (hard,
  // or softened when the hard problem fails or the last step was softened), and the
  // clamp of the plan into the input bounds and the speed polytope.
  void setTerminalCost(const Eigen::Matrix4d& B);
  void solveConstrained(const Eigen::Matrix4d& B, const ControlInput& in, ControlOutput* out);
  void clampPlan(ControlOutput* out);
  void buildCost(const Eigen::Matrix4d& B, const Eigen::Vector4d& e);
  void buildHardConstraints(const Eigen::Matrix4d& B, const Eigen::Vector4d& e);
  void buildSoftProblem();
  // The warm set of `target` (rows below `rows` only): the active set of `solver`, moved
  // one stage earlier (MpcRowLayout::shiftedOneStage) when `shift`, else as it is.
  void setWarmStart(const qp::QpSolver& solver, int rows, bool shift, qp::QpSolver* target);
  // True if a terminal row of this step's G U <= w holds for no U in the input box narrowed
  // by the rate rows (u(k+i) within (i+1) du_max of u(k-1)): a relaxation of the hard
  // problem's input rows, so the hard problem is then certainly infeasible.
  bool terminalSetOutOfReach() const;
  double speedExcess(const Eigen::Vector3d& v) const;  // max_j n_j'v - b_j, m/s
  void addRateCost();  // the R_delta terms of H and f (both models)
  // model = velocity_lag (mpc_velocity_lag.cpp, docs/control.md): the step-response
  // constants of the lag at construction; per update the initial velocity, the condensed
  // prediction (LD_, ef_), the augmented terminal weight, the cost and the state and
  // terminal rows. lagCost returns the cost's constant term.
  void setLagModel(const VelocityLag& lag);
  void setInitialVelocity(const ControlInput& in);
  void buildLagPrediction(const Eigen::Matrix4d& L, const Eigen::Vector4d& e);
  void setLagTerminalCost(const Eigen::Matrix4d& L);
  double buildLagCost(const Eigen::Matrix4d& L);
  void buildLagConstraints();
  // state_set = corners: this step's corner rows from ControlInput's corners (both models;
  // the tilt with model = velocity_lag and tilt_prediction).
  void buildCornerRows(const ControlInput& in);

  MpcSettings s_;
  double ts_;
  MpcVariant variant_;
  int N_;
  int n_;  // 4N decision variables
  MpcRowLayout rows_;
  int m_;   // hard constraint rows (rows_.rows)
  int ns_;  // slack variables of the softened problem (0, 4 or 8)
  // Pixels per unit of each slack's rows (focal length, or 1 for rows already in pixels).
  Eigen::Matrix<double, 8, 1> slack_unit_{Eigen::Matrix<double, 8, 1>::Ones()};
  Eigen::Matrix4d Q_, R_, Rd_, P_;
  VisibilityWindow window_{};
  Eigen::Vector2d corner_scale_{Eigen::Vector2d::Ones()};  // px, py: the corner rows in pixels
  SpeedPolytope speed_{};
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
  // model = velocity_lag. Per axis a = exp(-Ts / tau); column m of lag_D_ (m = 0..N-1) is
  // Ts - tau (1 - a) a^m, the distance flown in the (m+1)-th step after a unit step of the
  // command; column m of lag_W_ is (1 - a) a^m, the velocity it adds m steps later;
  // column i of lag_F_ (i = 0..N) is tau (1 - a^i), the distance an initial velocity flies
  // in i steps.
  bool lagged_{false};
  Eigen::Vector4d lag_a_{Eigen::Vector4d::Zero()};
  Eigen::Vector4d lag_tau_{Eigen::Vector4d::Zero()};
  Eigen::Matrix<double, 4, Eigen::Dynamic> lag_D_, lag_W_, lag_F_;
  Eigen::Vector4d lag_aN_{Eigen::Vector4d::Zero()};  // a^N
  Eigen::Vector4d v0_{Eigen::Vector4d::Zero()};      // v(k) of the last update
  // This update's condensed prediction: block m of LD_ is L_u diag(lag_D_ col m) (the
  // effect of u(k+l) on e(k+l+m+1)); column i of ef_ is the free response e(k+i), U = 0.
  Eigen::Matrix<double, 4, Eigen::Dynamic> LD_, ef_;
  Eigen::Matrix<double, 4, Eigen::Dynamic> lag_g_;           // column i: L_u'Q e_free(i)
  Eigen::Matrix<double, 4, Eigen::Dynamic> CLD_up_, CLD_lo_;  // block m: C L_u D_m
  Matrix8d P8_{Matrix8d::Zero()};
  Eigen::Matrix<double, 8, Eigen::Dynamic> PGx_;  // block l: P8 times x(N)'s column of u(k+l)
  bool have_warm_{false};
  bool last_soft_{false};      // the last QP solved was the softened one
  bool last_softened_{false};  // ... and its slacks were active
  bool last_has_qp_{false};
};

}  // namespace tcmpc::control
