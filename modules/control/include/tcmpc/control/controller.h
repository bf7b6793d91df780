// The controller interface shared by IBVS and the MPC family (paper Sec. 2.1-2.2,
// docs/control.md). A controller maps the feature error and the current interaction
// matrix to a body command; it never sees images, clocks or sockets.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"
#include "tcmpc/control/limiter.h"
#include "tcmpc/qp/qp.h"

namespace tcmpc::control {

/// What a controller sees at one control step.
struct ControlInput {
  Eigen::Vector4d e{Eigen::Vector4d::Zero()};        // q - q*, (m, m, m, rad)
  Eigen::Matrix4d L_u{Eigen::Matrix4d::Identity()};  // de/dt = L_u u for body inputs
  /// The vehicle's velocity now (vx, vy, vz, wz; m/s, rad/s) when the caller knows it (the
  /// pipeline passes the Kalman filter's vehicle model). Only control.mpc.model =
  /// velocity_lag reads it; without it that model runs the lag on its own last commands.
  bool has_velocity{false};
  Eigen::Vector4d velocity{Eigen::Vector4d::Zero()};
  /// The tag's corners in the level camera as point features (features::cornerInteraction),
  /// read by the visibility rows of control.mpc.state_set = corners; without them (has_corners
  /// false) those rows are left out of this step's problem.
  bool has_corners{false};
  Eigen::Matrix<double, 8, 1> corners{Eigen::Matrix<double, 8, 1>::Zero()};  // (x0, y0, ..)
  Eigen::Matrix<double, 8, 4> L_corners{Eigen::Matrix<double, 8, 4>::Zero()};  // d/dt = L u
  /// d (corners in the real, tilted image) / d (roll, pitch), 1/rad
  Eigen::Matrix<double, 8, 2> corner_tilt{Eigen::Matrix<double, 8, 2>::Zero()};
};

/// How a control step ended. Anything but kOk is a fault of this frame: u is zero and the
/// pipeline hovers (docs/design.md: data-dependent failures are values, not exceptions).
enum class ControlStatus {
  kOk,                   ///< u is the control law's command
  kSingularInteraction,  ///< L_u has rank < 4 (ibvs cannot invert it)
  kQpFailed,             ///< no usable QP solution (infeasible even softened, non-convex,
                         ///< invalid data); qp_status says which
};

/// What it returns. u is the raw controller output, before the safety limiter.
struct ControlOutput {
  ControlStatus status{ControlStatus::kOk};
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};  // (vx, vy, vz, wz) body FRD, m/s and rad/s
  bool has_qp{false};                          // a QP was solved at this step
  qp::Status qp_status{qp::Status::kNotRun};   // of the QP whose solution is used
  int qp_iterations{0};
  double qp_solve_us{0.0};   // wall time of the QP solve, microseconds
  bool softened{false};      // the hard problem was infeasible; the softened one was used
  double objective{0.0};     // optimal cost of the problem that was solved
  double bound_excess{0.0};  // how far the solver's u(k) was outside [u_min, u_max] (and,
                             // input_set = speed_polytope, outside the polytope's faces)
                             // before the final clamp (solver tolerance), m/s or rad/s
};

/// Classical IBVS, u = -lambda L_u^{-1} e, with the optional adaptive gain of ViSP's
/// vpAdaptiveGain: lambda(|e|) = (l0 - linf) exp(-l0' |e| / (l0 - linf)) + linf.
struct IbvsSettings {
  double lambda{0.6};  // 1/s, > 0 (constant gain, used when adaptive is false)
  bool adaptive{false};
  double lambda_0{1.2};       // 1/s, gain at |e| = 0
  double lambda_inf{0.4};     // 1/s, gain for large |e|
  double lambda_slope{10.0};  // 1/s, slope of lambda at |e| = 0

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"lambda", "1/s", Rule::gt(0)}, s.lambda);
    v({"adaptive", "", Rule::any()}, s.adaptive);
    v({"lambda_0", "1/s", Rule::gt(0)}, s.lambda_0);
    v({"lambda_inf", "1/s", Rule::gt(0)}, s.lambda_inf);
    v({"lambda_slope", "1/s", Rule::gt(0)}, s.lambda_slope);
    v.require(!s.adaptive || s.lambda_0 > s.lambda_inf, "lambda_0", "must exceed lambda_inf");
  }
};

/// Terminal weight P of tcmpc (config `control.mpc.terminal_cost`): the DARE solution of
/// (I, Ts L_u, Q, R) (paper eq. 16), Q, or none (P = 0). The baselines always use P = Q.
enum class TerminalCost { kDare, kQ, kNone };

/// State constraint of mpc2 and tcmpc on e(k+1) .. e(k+N) (config `control.mpc.state_set`,
/// docs/control.md).
enum class StateSet {
  kBox,         ///< the paper's box e_min <= e <= e_max on all four errors
  kVisibility,  ///< the tag's four corners stay inside the image window (x_n, y_n rows,
                ///< written for a fronto-parallel square, see VisibilityWindow); the box stays
                ///< on a_n and theta
  kCorners,     ///< each of the four corners, with its own point interaction matrix
                ///< (ControlInput::corners), inside the window: 8 rows per stage; with
                ///< MpcSettings::tilt_prediction also the image shift of the predicted tilt;
                ///< the box stays on a_n and theta
};

/// Input constraint of mpc1, mpc2 and tcmpc on u(k) .. u(k+N-1) (config
/// `control.mpc.input_set`). The limiter after the controller caps the
/// translational speed |v| = |(vx, vy, vz)| at limiter.max_speed; the box alone lets the plan
/// ask for more (sqrt(3) m/s with the default box), which the limiter then rescales: the
/// flown input is not the planned one. `mpc` has no constraints and ignores this.
enum class InputSet {
  kBox,            ///< u_min <= u <= u_max only (the paper's)
  kSpeedPolytope,  ///< the box and, on (vx, vy, vz), a dodecahedron inscribed in the ball
                   ///< |v| <= limiter.max_speed (SpeedPolytope, mpc.h): every plan is flown
                   ///< as planned
};

/// What the MPC predicts the feature error with (config `control.mpc.model`,
/// docs/control.md).
enum class PredictionModel {
  kIntegrator,   ///< e(k+1) = e(k) + Ts L_u u(k): the command is flown at once (the paper's)
  kVelocityLag,  ///< the vehicle's velocity v joins the state and follows u through the
                 ///< first-order lag of VelocityLag, v(k+1) = a v(k) + (1 - a) u(k) with
                 ///< a = exp(-Ts / tau); e moves by L_u times the exact integral of v
};

/// The vehicle's closed-loop velocity time constants (vx, vy, vz, wz), s, each in [0, 10]
/// (0: that input is flown at once). The pipeline passes kf.velocity_lag_s, the one
/// number the Kalman filter predicts with too, so that the two models cannot disagree;
/// the default is config/default.yaml's.
struct VelocityLag {
  Eigen::Vector4d tau_s{0.57, 0.54, 0.38, 0.15};
};

/// MPC family (paper eq. 11-20): model e(k+1) = e(k) + Ts L_u u(k) (or, model =
/// velocity_lag, the lagged velocity of VelocityLag), horizon N, cost
/// sum_{i=0}^{N-1} e'Qe + u'Ru (+ du'R_delta du) + e(N)'P e(N) (x(N)'P x(N), x = (e, v)).
struct MpcSettings {
  int horizon{10};                                // steps, 1..60
  PredictionModel model{PredictionModel::kVelocityLag};  // velocity_lag | integrator (paper)
  Eigen::Vector4d q{10.0, 10.0, 10.0, 10.0};      // diag(Q), 1/(m^2) and 1/rad^2, >= 0
  Eigen::Vector4d r{1.0, 1.0, 1.0, 1.0};          // diag(R), s^2/m^2 and s^2/rad^2, > 0
  Eigen::Vector4d r_delta{0.0, 0.0, 0.0, 0.0};    // diag(R_delta), >= 0
  /// Rate bound |u_d(k+i) - u_d(k+i-1)| <= du_max_d on every stage, u(k-1) the last
  /// command (mpc1, mpc2, tcmpc; hard rows, also when softened): all four > 0, or all 0
  /// for none. m/s, m/s, m/s, rad/s per control period. Default: sqrt(3) 0.115 < 0.2 m/s
  /// and 0.3 rad/s per frame (about 6 m/s^2 and 9 rad/s^2 at 30 Hz; docs/control.md).
  Eigen::Vector4d du_max{0.115, 0.115, 0.115, 0.3};
  Eigen::Vector4d u_max{1.0, 1.0, 1.0, 1.0};      // m/s, m/s, m/s, rad/s, > 0
  Eigen::Vector4d u_min{-1.0, -1.0, -1.0, -1.0};  // m/s, m/s, m/s, rad/s, < 0
  Eigen::Vector4d e_max{0.8, 0.6, 3.0, 0.8};      // visibility bound on e (m, m, m, rad)
  Eigen::Vector4d e_min{-0.8, -0.6, -3.0, -0.8};
  StateSet state_set{StateSet::kCorners};  // mpc2/tcmpc: corners | visibility | box (paper)
  /// state_set = corners with model = velocity_lag: each stage's corner rows add the shift
  /// of the real image by the tilt the planned acceleration needs (a multirotor
  /// accelerates by tilting: roll = a_y / g, pitch = -a_x / g, a the mean acceleration of
  /// the lagged velocity over the step), so that the tilted camera keeps the tag in view.
  /// It has no effect otherwise: the integrator plans no acceleration, and the moment rows
  /// (state_set = visibility) have no corners to shift.
  bool tilt_prediction{true};
  /// mpc1/mpc2/tcmpc input rows: box | speed_polytope (the box and |v| <= limiter.max_speed
  /// through an inscribed dodecahedron; the speed comes from the limiter, see makeController).
  InputSet input_set{InputSet::kBox};
  /// Visibility window: the image shrunk by this many pixels on each side (x: left and
  /// right, y: top and bottom). With the corner rows and the predicted tilt it covers what
  /// they do not model (the attitude's own lag, the detector's reach at the border); the
  /// moment rows (state_set = visibility, written for the level virtual camera and a
  /// fronto-parallel square) need 40 x 110 px for the tilt and the corners of a yawed
  /// tag reaching past S/2 (docs/control.md).
  Eigen::Vector2d visibility_margin_px{40.0, 40.0};  // px, px, >= 0
  Eigen::Vector4d eps_term{0.5, 0.5, 1.0, 0.5};       // |e(k+N)| <= eps_term (paper)
  TerminalCost terminal_cost{TerminalCost::kDare};    // tcmpc's P: dare | q | none
  double soft_l1{1000.0};   // exact L1 penalty on slacks of softened constraints, > 0
  double soft_l2{1.0};      // small quadratic slack penalty, > 0
  /// QP active-set iteration cap, >= 1: above what the cold softened problems of the first
  /// frames need with the corner and rate rows (docs/control.md, "Cost").
  int max_iterations{500};
  /// DARE (terminal cost) doubling iterations before giving up (P = Q is then used), and
  /// the relative change of P at which the iteration stops.
  int dare_max_iterations{60};
  double dare_tolerance{1e-14};

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"horizon", "steps", Rule::range(1, 60)}, s.horizon);
    v({"model", "", Rule::any()}, s.model);
    v({"q", "1/m^2, 1/rad^2", Rule::ge(0)}, s.q);
    v({"r", "s^2/m^2, s^2/rad^2", Rule::gt(0)}, s.r);
    v({"r_delta", "s^2/m^2, s^2/rad^2", Rule::ge(0)}, s.r_delta);
    v({"du_max", "m/s, m/s, m/s, rad/s per step", Rule::ge(0)}, s.du_max);
    v.require(s.du_max.minCoeff() > 0.0 || s.du_max.maxCoeff() == 0.0, "du_max",
              "must be all > 0 (a bound on each input) or all 0 (none)");
    v({"u_max", "m/s, m/s, m/s, rad/s", Rule::gt(0)}, s.u_max);
    v({"u_min", "m/s, m/s, m/s, rad/s", Rule::lt(0)}, s.u_min);
    v({"e_max", "m, m, m, rad", Rule::gt(0)}, s.e_max);
    v({"e_min", "m, m, m, rad", Rule::lt(0)}, s.e_min);
    v({"state_set", "", Rule::any()}, s.state_set);
    v({"tilt_prediction", "", Rule::any()}, s.tilt_prediction);
    v({"input_set", "", Rule::any()}, s.input_set);
    v({"visibility_margin_px", "px", Rule::ge(0)}, s.visibility_margin_px);
    v({"eps_term", "m, m, m, rad", Rule::gt(0)}, s.eps_term);
    v({"terminal_cost", "", Rule::any()}, s.terminal_cost);
    v({"soft_l1", "", Rule::gt(0)}, s.soft_l1);
    v({"soft_l2", "", Rule::gt(0)}, s.soft_l2);
    v({"max_iterations", "", Rule::range(1, 100000)}, s.max_iterations);
    v({"dare_max_iterations", "", Rule::range(1, 1000)}, s.dare_max_iterations);
    v({"dare_tolerance", "", Rule::range(1e-16, 1e-3)}, s.dare_tolerance);
  }
};

/// The control law (config `control.controller`, CLI `--controller`).
enum class ControllerKind {
  kIbvs,   ///< classical IBVS
  kMpc,    ///< MPC without constraints (closed form)
  kMpc1,   ///< MPC with input bounds
  kMpc2,   ///< MPC with input and state bounds
  kTcmpc,  ///< mpc2 + terminal constraint and terminal cost (the paper's TC-MPC)
};

/// Config section `control`.
struct ControlSettings {
  ControllerKind controller{ControllerKind::kTcmpc};
  double ts{1.0 / 30.0};  // control period, s, > 0
  IbvsSettings ibvs{};
  MpcSettings mpc{};

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"controller", "", Rule::any()}, s.controller);
    v({"ts", "s", Rule::range(1e-4, 1.0)}, s.ts);
    v.section("ibvs", s.ibvs);
    v.section("mpc", s.mpc);
  }
};

/// A feedback law on the feature error. Implementations are deterministic and keep only
/// their warm-start state between calls.
class Controller {
 public:
  virtual ~Controller() = default;
  virtual ControlOutput update(const ControlInput& in) = 0;
  /// Forget warm-start state (target lost, new run).
  virtual void reset() {}
  virtual ControllerKind kind() const = 0;
  /// The controller's name, from the one name table ("ibvs", ..., "tcmpc").
  const char* name() const { return common::enumName(kind()); }
  /// The QP of the last update (the problem whose solution was used: the softened one
  /// after a fallback), its solution x and the solver's info, for `--dump-qp`. Copies
  /// (allocates): not for the control loop's hot path. false when no QP was solved.
  virtual bool lastQp(qp::Problem* /*problem*/, Eigen::VectorXd* /*x*/, qp::Info* /*info*/) const {
    return false;
  }
};

/// What the visibility constraint needs of the camera and the target (docs/control.md).
/// The pipeline fills it from the camera intrinsics and the desired view; the defaults
/// are those of config/default.yaml (camera 615 px, 640 x 480, tag 0.3 m, Z* = 1 m).
struct ImageGeometry {
  double px{615.0};  // focal lengths and principal point, px (features::CameraIntrinsics)
  double py{615.0};
  double u0{320.0};
  double v0{240.0};
  int width{640};  // px
  int height{480};
  Eigen::Vector4d q_star{0.0, 0.0, 1.0, 0.0};  // desired features: q = e + q*
  /// S = Z* sqrt(a*), m: the side of the square tag in the units of x_n (for the
  /// fronto-parallel desired view the features use, exactly the tag's side).
  double tag_side{0.3};
};

/// The visibility window of the virtual camera in normalised coordinates, and the tag's
/// half extent in x_n units (docs/control.md). For a square of side s fronto-parallel at
/// depth Z the polygon area is a = (s/Z)^2, so a_n = Z* sqrt(a*/a) = S / sqrt(a) = Z with
/// S = Z* sqrt(a*) = s, and the corners sit at x_g +- S / (2 a_n): in x_n = a_n x_g units
/// at x_n +- S/2, whatever the depth. Keeping them in [x_lo, x_hi] is then
///   a_n x_lo + S/2 <= x_n <= a_n x_hi - S/2   (and likewise y),
/// linear in q. x_lo = (m_x - u0) / px, x_hi = (width - m_x - u0) / px, y from v0, py,
/// height and m_y (the margin of MpcSettings::visibility_margin_px).
struct VisibilityWindow {
  double x_lo{0.0}, x_hi{0.0}, y_lo{0.0}, y_hi{0.0};  // normalised (dimensionless)
  double half_extent{0.0};                            // S/2, m
  static VisibilityWindow of(const ImageGeometry& g, const Eigen::Vector2d& margin_px);
};

/// Builds the controller of settings.controller; mpc2 and tcmpc with state_set =
/// visibility use `geometry` (the default one is config/default.yaml's), and mpc1, mpc2 and
/// tcmpc with input_set = speed_polytope take their speed bound from `limiter.max_speed`,
/// the limiter the command goes through next, so that the two cannot disagree (the
/// default is config/default.yaml's, 1 m/s). The MPCs with model = velocity_lag predict
/// with `lag` (the pipeline passes kf.velocity_lag_s).
/// @throws std::invalid_argument if its settings break their rules, if the visibility
///   window is empty (margins wider than the image), or (velocity_lag) if a time
///   constant is outside [0, 10] s.
std::unique_ptr<Controller> makeController(const ControlSettings& settings,
                                           const ImageGeometry& geometry = {},
                                           const LimiterSettings& limiter = {},
                                           const VelocityLag& lag = {});

}  // namespace tcmpc::control

namespace tcmpc::common {
template <>
struct EnumTable<control::ControllerKind> {
  using K = control::ControllerKind;
  static constexpr std::array<EnumEntry<K>, 5> entries{{{K::kIbvs, "ibvs"},
                                                        {K::kMpc, "mpc"},
                                                        {K::kMpc1, "mpc1"},
                                                        {K::kMpc2, "mpc2"},
                                                        {K::kTcmpc, "tcmpc"}}};
};
template <>
struct EnumTable<control::TerminalCost> {
  using K = control::TerminalCost;
  static constexpr std::array<EnumEntry<K>, 3> entries{
      {{K::kDare, "dare"}, {K::kQ, "q"}, {K::kNone, "none"}}};
};
template <>
struct EnumTable<control::PredictionModel> {
  using K = control::PredictionModel;
  static constexpr std::array<EnumEntry<K>, 2> entries{
      {{K::kIntegrator, "integrator"}, {K::kVelocityLag, "velocity_lag"}}};
};
template <>
struct EnumTable<control::StateSet> {
  using K = control::StateSet;
  static constexpr std::array<EnumEntry<K>, 3> entries{
      {{K::kBox, "box"}, {K::kVisibility, "visibility"}, {K::kCorners, "corners"}}};
};
template <>
struct EnumTable<control::InputSet> {
  using K = control::InputSet;
  static constexpr std::array<EnumEntry<K>, 2> entries{
      {{K::kBox, "box"}, {K::kSpeedPolytope, "speed_polytope"}}};
};
template <>
struct EnumTable<control::ControlStatus> {
  using K = control::ControlStatus;
  static constexpr std::array<EnumEntry<K>, 3> entries{
      {{K::kOk, "ok"},
       {K::kSingularInteraction, "singular interaction matrix"},
       {K::kQpFailed, "QP failed"}}};
};
}  // namespace tcmpc::common
