#include "tcmpc/sim/quadrotor.h"

#include <algorithm>
#include <cmath>

#include "tcmpc/common/angles.h"

namespace tcmpc::sim {
namespace {
constexpr double kGravity = 9.80665;  // m/s^2
using common::kDegToRad;
}  // namespace

Quadrotor::Quadrotor(const QuadSettings& settings, const QuadState& initial)
    : settings_(settings), state_(initial) {}

Eigen::Vector3d Quadrotor::bodyVelocity() const {
  const double c = std::cos(state_.yaw), s = std::sin(state_.yaw);
  return {c * state_.v.x() + s * state_.v.y(), -s * state_.v.x() + c * state_.v.y(), state_.v.z()};
}

void Quadrotor::step(const Eigen::Vector4d& u, double dt) {
  QuadState& x = state_;
  const double c = std::cos(x.yaw), s = std::sin(x.yaw);
  // Velocity loop in the yaw frame (forward, right): acceleration demand, limited.
  const Eigen::Vector2d v_h(c * x.v.x() + s * x.v.y(), -s * x.v.x() + c * x.v.y());
  Eigen::Vector2d a_h = settings_.vel_gain_xy * (u.head<2>() - v_h);
  if (a_h.norm() > settings_.max_accel_xy) a_h *= settings_.max_accel_xy / a_h.norm();
  const double a_z = std::clamp(settings_.vel_gain_z * (u[2] - x.v.z()), -settings_.max_accel_z,
                                settings_.max_accel_z);
  // Tilt demand: pitch nose-down accelerates forward, roll right accelerates right.
  const double tilt_max = settings_.max_tilt_deg * kDegToRad;
  const double pitch_d = std::clamp(-std::atan(a_h.x() / kGravity), -tilt_max, tilt_max);
  const double roll_d = std::clamp(std::atan(a_h.y() / kGravity), -tilt_max, tilt_max);
  // First-order attitude and yaw-rate responses (exact discretisation).
  const double k_att = 1.0 - std::exp(-dt / settings_.tau_att);
  const double k_yaw = 1.0 - std::exp(-dt / settings_.tau_yaw);
  x.roll += k_att * (roll_d - x.roll);
  x.pitch += k_att * (pitch_d - x.pitch);
  x.yaw_rate += k_yaw * (u[3] - x.yaw_rate);
  x.yaw = common::wrapAngle(x.yaw + x.yaw_rate * dt);
  // The tilt produces the horizontal acceleration; thrust tracks the vertical demand.
  const double ax_h = -kGravity * std::tan(x.pitch);
  const double ay_h = kGravity * std::tan(x.roll);
  const Eigen::Vector3d a(c * ax_h - s * ay_h, s * ax_h + c * ay_h, a_z);
  x.v += (a - settings_.drag * x.v) * dt;
  x.p += x.v * dt;
}

}  // namespace tcmpc::sim
