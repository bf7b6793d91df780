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
  // Velocity loop in the yaw frame (forward, right) and down: PI on the velocity error.
  const Eigen::Vector2d v_h(c * x.v.x() + s * x.v.y(), -s * x.v.x() + c * x.v.y());
  const Eigen::Vector2d e_h = u.head<2>() - v_h;
  const double e_z = u[2] - x.v.z();
  Eigen::Vector2d a_h = settings_.vel_gain_xy * e_h + settings_.vel_i_xy * x.vel_integral.head<2>();
  const bool sat_h = a_h.norm() > settings_.max_accel_xy;
  if (sat_h) a_h *= settings_.max_accel_xy / a_h.norm();
  const double a_z_raw = settings_.vel_gain_z * e_z + settings_.vel_i_z * x.vel_integral.z();
  const double a_zd = std::clamp(a_z_raw, -settings_.max_accel_z, settings_.max_accel_z);
  // Anti-windup: the integral holds while its channel's demand is limited.
  if (!sat_h) x.vel_integral.head<2>() += e_h * dt;
  if (a_z_raw == a_zd) x.vel_integral.z() += e_z * dt;
  // Tilt demand: pitch nose-down accelerates forward, roll right accelerates right.
  const double tilt_max = settings_.max_tilt_deg * kDegToRad;
  const double pitch_d = std::clamp(-std::atan(a_h.x() / kGravity), -tilt_max, tilt_max);
  const double roll_d = std::clamp(std::atan(a_h.y() / kGravity), -tilt_max, tilt_max);
  // Specific thrust for the demanded tilt and vertical acceleration (NED: a_z = g - T cos).
  const double thrust = std::max(0.0, (kGravity - a_zd) / (std::cos(roll_d) * std::cos(pitch_d)));
  // First-order attitude and yaw-rate responses (exact discretisation).
  const double k_att = 1.0 - std::exp(-dt / settings_.tau_att);
  const double k_yaw = 1.0 - std::exp(-dt / settings_.tau_yaw);
  x.roll += k_att * (roll_d - x.roll);
  x.pitch += k_att * (pitch_d - x.pitch);
  x.yaw_rate += k_yaw * (u[3] - x.yaw_rate);
  x.yaw = common::wrapAngle(x.yaw + x.yaw_rate * dt);
  // The thrust along body -z at the actual attitude, in the yaw frame, plus gravity.
  const double cr = std::cos(x.roll), sr = std::sin(x.roll), cp = std::cos(x.pitch),
               sp = std::sin(x.pitch);
  const double ax_h = -thrust * cr * sp;
  const double ay_h = thrust * sr;
  const double a_z = kGravity - thrust * cr * cp;
  const Eigen::Vector3d a(c * ax_h - s * ay_h, s * ax_h + c * ay_h, a_z);
  x.v += (a - settings_.drag * x.v) * dt;
  x.p += x.v * dt;
}

}  // namespace tcmpc::sim
