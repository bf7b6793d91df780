// The controller interface shared by IBVS and the MPC family (paper Sec. 2.1-2.2,
// DESIGN section 5). A controller maps the feature error and the current interaction
// matrix to a body command; it never sees images, clocks or sockets.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "tcmpc/common/params.h"

namespace tcmpc::control {

/// What a controller sees at one control step.
struct ControlInput {
  Eigen::Vector4d e{Eigen::Vector4d::Zero()};        // q - q*, (m, m, m, rad)
  Eigen::Matrix4d L_u{Eigen::Matrix4d::Identity()};  // de/dt = L_u u for body inputs
};

/// What it returns. u is the raw controller output, before the safety limiter.
struct ControlOutput {
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};  // (vx, vy, vz, wz) body FRD, m/s and rad/s
  bool has_qp{false};                          // a QP was solved at this step
  std::string qp_status{};                     // qp::toString(status) when has_qp, else empty
  int qp_iterations{0};
  double qp_solve_us{0.0};   // wall time of the QP solve, microseconds
  bool softened{false};      // the hard problem was infeasible; the softened one was used
  double objective{0.0};     // optimal cost of the problem that was solved
  double bound_excess{0.0};  // how far the solver's u(k) was outside [u_min, u_max] before
                             // the final clamp (solver tolerance), m/s or rad/s
};

/// Classical IBVS, u = -lambda L_u^{-1} e, with the optional adaptive gain of ViSP's
/// vpAdaptiveGain: lambda(|e|) = (l0 - linf) exp(-l0' |e| / (l0 - linf)) + linf.
struct IbvsSettings {
  double lambda{0.6};  // 1/s, > 0 (constant gain, used when adaptive is false)
  bool adaptive{false};
  double lambda_0{1.2};       // 1/s, gain at |e| = 0
  double lambda_inf{0.4};     // 1/s, gain for large |e|
  double lambda_slope{10.0};  // 1/s, slope of lambda at |e| = 0

  template <class V>
  void visit(V& v) {
    using common::Rule;
    v({"lambda", "1/s", Rule::gt(0)}, lambda);
    v({"adaptive", "", Rule::any()}, adaptive);
    v({"lambda_0", "1/s", Rule::gt(0)}, lambda_0);
    v({"lambda_inf", "1/s", Rule::gt(0)}, lambda_inf);
    v({"lambda_slope", "1/s", Rule::gt(0)}, lambda_slope);
    v.require(!adaptive || lambda_0 > lambda_inf, "lambda_0", "must exceed lambda_inf");
  }
};

/// MPC family (paper eq. 11-20): model e(k+1) = e(k) + Ts L_u u(k), horizon N, cost
/// sum_{i=0}^{N-1} e'Qe + u'Ru (+ du'R_delta du) + e(N)'P e(N).
struct MpcSettings {
  int horizon{10};                                // steps, 1..60
  Eigen::Vector4d q{10.0, 10.0, 10.0, 10.0};      // diag(Q), 1/(m^2) and 1/rad^2, >= 0
  Eigen::Vector4d r{1.0, 1.0, 1.0, 1.0};          // diag(R), s^2/m^2 and s^2/rad^2, > 0
  Eigen::Vector4d r_delta{0.0, 0.0, 0.0, 0.0};    // diag(R_delta), >= 0
  Eigen::Vector4d u_max{1.0, 1.0, 1.0, 1.0};      // m/s, m/s, m/s, rad/s, > 0
  Eigen::Vector4d u_min{-1.0, -1.0, -1.0, -1.0};  // m/s, m/s, m/s, rad/s, < 0
  Eigen::Vector4d e_max{0.8, 0.6, 3.0, 0.8};      // visibility bound on e (m, m, m, rad)
  Eigen::Vector4d e_min{-0.8, -0.6, -3.0, -0.8};
  Eigen::Vector4d eps_term{0.5, 0.5, 1.0, 0.5};  // |e(k+N)| <= eps_term (paper)
  std::string terminal_cost{"dare"};             // dare | q | none
  double soft_l1{1000.0};   // exact L1 penalty on slacks of softened constraints, > 0
  double soft_l2{1.0};      // small quadratic slack penalty, > 0
  int max_iterations{200};  // QP active-set iteration cap, >= 1

  template <class V>
  void visit(V& v) {
    using common::Rule;
    v({"horizon", "steps", Rule::range(1, 60)}, horizon);
    v({"q", "1/m^2, 1/rad^2", Rule::ge(0)}, q);
    v({"r", "s^2/m^2, s^2/rad^2", Rule::gt(0)}, r);
    v({"r_delta", "s^2/m^2, s^2/rad^2", Rule::ge(0)}, r_delta);
    v({"u_max", "m/s, m/s, m/s, rad/s", Rule::gt(0)}, u_max);
    v({"u_min", "m/s, m/s, m/s, rad/s", Rule::lt(0)}, u_min);
    v({"e_max", "m, m, m, rad", Rule::gt(0)}, e_max);
    v({"e_min", "m, m, m, rad", Rule::lt(0)}, e_min);
    v({"eps_term", "m, m, m, rad", Rule::gt(0)}, eps_term);
    v({"terminal_cost", "", Rule::oneOf({"dare", "q", "none"})}, terminal_cost);
    v({"soft_l1", "", Rule::gt(0)}, soft_l1);
    v({"soft_l2", "", Rule::gt(0)}, soft_l2);
    v({"max_iterations", "", Rule::range(1, 100000)}, max_iterations);
  }
};

/// Config section `control`.
struct ControlSettings {
  std::string controller{"tcmpc"};  // ibvs | mpc | mpc1 | mpc2 | tcmpc
  double ts{1.0 / 30.0};            // control period, s, > 0
  IbvsSettings ibvs{};
  MpcSettings mpc{};

  template <class V>
  void visit(V& v) {
    using common::Rule;
    v({"controller", "", Rule::oneOf({"ibvs", "mpc", "mpc1", "mpc2", "tcmpc"})}, controller);
    v({"ts", "s", Rule::range(1e-4, 1.0)}, ts);
    v.section("ibvs", ibvs);
    v.section("mpc", mpc);
  }
};

/// The QP of the last update, dense and row-major in spirit, for `--dump-qp`:
/// min 1/2 x'Hx + f'x  s.t.  Gx <= w (and Ax = b when A has rows).
struct QpRecord {
  Eigen::MatrixXd H;
  Eigen::VectorXd f;
  Eigen::MatrixXd G;
  Eigen::VectorXd w;
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  Eigen::VectorXd x;     // the solution returned
  std::string status{};  // qp::toString(status)
  double objective{0.0};
};

/// A feedback law on the feature error. Implementations are deterministic and keep only
/// their warm-start state between calls.
class Controller {
 public:
  virtual ~Controller() = default;
  virtual ControlOutput update(const ControlInput& in) = 0;
  /// Forget warm-start state (target lost, new run).
  virtual void reset() {}
  virtual std::string name() const = 0;
  /// Copies the last QP into *out; false when the controller solves no QP.
  virtual bool lastQp(QpRecord* /*out*/) const { return false; }
};

/// Names of the controllers this build provides, comma separated, for messages.
std::string availableControllers();

/// Builds the controller named by settings.controller.
/// @throws std::invalid_argument for a name this build does not provide.
std::unique_ptr<Controller> makeController(const ControlSettings& settings);

}  // namespace tcmpc::control
