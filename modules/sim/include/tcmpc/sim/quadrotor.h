// A quadrotor with a PX4-like velocity loop (docs/design.md): velocity error -> PI ->
// acceleration demand (limited, integral held while limited) -> tilt (limited) and
// collective thrust, with a first-order attitude response and a first-order yaw-rate
// response. The thrust is set for the demanded tilt (as PX4 does), so while the attitude
// lags the tilt couples into the vertical channel. World frame NED, body FRD.
#pragma once

#include <Eigen/Core>

#include "tcmpc/common/params.h"

namespace tcmpc::sim {

struct QuadSettings {
  double vel_gain_xy{1.8};    // 1/s, horizontal velocity-loop gain, > 0
  double vel_gain_z{2.5};     // 1/s, vertical velocity-loop gain, > 0
  double vel_i_xy{0.4};       // 1/s^2, horizontal integral gain (PX4 MPC_XY_VEL_I_ACC), >= 0
  double vel_i_z{1.0};        // 1/s^2, vertical integral gain, >= 0
  double max_accel_xy{3.0};   // m/s^2, horizontal acceleration limit, > 0
  double max_accel_z{2.0};    // m/s^2, vertical acceleration limit, > 0
  double max_tilt_deg{25.0};  // deg, tilt limit, (0, 60]
  double tau_att{0.10};       // s, roll/pitch first-order time constant, > 0
  double tau_yaw{0.15};       // s, yaw-rate first-order time constant, > 0
  double drag{0.05};          // 1/s, linear aerodynamic drag, >= 0

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"vel_gain_xy", "1/s", Rule::gt(0)}, s.vel_gain_xy);
    v({"vel_gain_z", "1/s", Rule::gt(0)}, s.vel_gain_z);
    v({"vel_i_xy", "1/s^2", Rule::range(0, 100)}, s.vel_i_xy);
    v({"vel_i_z", "1/s^2", Rule::range(0, 100)}, s.vel_i_z);
    v({"max_accel_xy", "m/s^2", Rule::gt(0)}, s.max_accel_xy);
    v({"max_accel_z", "m/s^2", Rule::gt(0)}, s.max_accel_z);
    v({"max_tilt_deg", "deg", Rule::range(1, 60)}, s.max_tilt_deg);
    v({"tau_att", "s", Rule::gt(0)}, s.tau_att);
    v({"tau_yaw", "s", Rule::gt(0)}, s.tau_yaw);
    v({"drag", "1/s", Rule::ge(0)}, s.drag);
  }
};

/// Rigid-body state. Angles in rad, Z-Y-X Euler (yaw, pitch, roll).
struct QuadState {
  Eigen::Vector3d p{Eigen::Vector3d::Zero()};  // position, world NED, m
  Eigen::Vector3d v{Eigen::Vector3d::Zero()};  // velocity, world NED, m/s
  double roll{0.0};
  double pitch{0.0};
  double yaw{0.0};
  double yaw_rate{0.0};  // rad/s
  /// The velocity loop's integral of the error (forward, right in the yaw frame; down), m/s*s.
  Eigen::Vector3d vel_integral{Eigen::Vector3d::Zero()};
};

class Quadrotor {
 public:
  explicit Quadrotor(const QuadSettings& settings, const QuadState& initial = {});

  /// Advances by dt (s) following the body velocity command u = (vx, vy, vz, wz):
  /// vx, vy in the yaw-rotated horizontal frame and vz down (PX4 BODY_NED semantics).
  void step(const Eigen::Vector4d& u, double dt);

  const QuadState& state() const { return state_; }
  /// Body velocity in FRD axes of the yaw frame (what PX4 would report), m/s.
  Eigen::Vector3d bodyVelocity() const;

 private:
  QuadSettings settings_;
  QuadState state_;
};

}  // namespace tcmpc::sim
