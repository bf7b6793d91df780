#include "tcmpc/sim/quadrotor.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tcmpc/common/angles.h"

namespace tcmpc::sim {
namespace {

TEST(Quadrotor, GivenConstantCommandWhenSettledThenBodyVelocityTracksIt) {
  QuadSettings s;
  s.drag = 0.0;
  QuadState x0;
  x0.yaw = 0.7;
  Quadrotor q(s, x0);
  const Eigen::Vector4d u(0.6, -0.3, 0.2, 0.0);
  // 30 s: the integral's overshoot decays with a time constant of about vel_gain /
  // vel_i = 4.5 s (as PX4's PI velocity loop does).
  for (int i = 0; i < 6000; ++i) q.step(u, 0.005);
  EXPECT_LT((q.bodyVelocity() - u.head<3>()).norm(), 1e-3);
  EXPECT_NEAR(q.state().yaw, 0.7, 1e-9);
}

// With drag a P-only loop settles short of the command (v = k u / (k + drag): 2.7 % short
// at the defaults); the integral removes the shortfall.
TEST(Quadrotor, GivenDragThenTheIntegralRemovesTheSteadyStateShortfall) {
  QuadSettings s;  // drag 0.05 1/s
  const Eigen::Vector4d u(0.8, 0.0, -0.3, 0.0);
  Quadrotor pi(s);
  s.vel_i_xy = s.vel_i_z = 0.0;
  Quadrotor p_only(s);
  for (int i = 0; i < 8000; ++i) {  // 40 s
    pi.step(u, 0.005);
    p_only.step(u, 0.005);
  }
  EXPECT_NEAR(p_only.bodyVelocity().x(), 0.8 * 1.8 / (1.8 + 0.05), 1e-4);
  EXPECT_LT((pi.bodyVelocity() - u.head<3>()).norm(), 1e-3);
}

// The thrust is set for the demanded tilt; while the attitude lags it (tau_att), a forward
// step with no vertical command moves the vehicle vertically, then the loop recovers.
TEST(Quadrotor, TiltCouplesIntoTheVerticalChannelWhileTheAttitudeLags) {
  Quadrotor q(QuadSettings{});
  double peak = 0.0;
  for (int i = 0; i < 200; ++i) {  // 1 s
    q.step(Eigen::Vector4d(1.0, 0.0, 0.0, 0.0), 0.005);
    peak = std::max(peak, std::abs(q.state().v.z()));
  }
  EXPECT_GT(peak, 1e-3);  // m/s
  for (int i = 0; i < 4000; ++i) q.step(Eigen::Vector4d(1.0, 0.0, 0.0, 0.0), 0.005);
  EXPECT_LT(std::abs(q.state().v.z()), 1e-4);
}

TEST(Quadrotor, TiltNeverExceedsLimit) {
  QuadSettings s;
  s.max_tilt_deg = 15.0;
  s.max_accel_xy = 50.0;  // so that the tilt limit is the active one
  Quadrotor q(s);
  double max_tilt = 0.0;
  for (int i = 0; i < 400; ++i) {
    q.step(Eigen::Vector4d(10.0, -10.0, 0.0, 0.0), 0.005);
    max_tilt = std::max({max_tilt, std::abs(q.state().roll), std::abs(q.state().pitch)});
  }
  EXPECT_LE(max_tilt, 15.0 * common::kPi / 180.0 + 1e-12);
  EXPECT_GT(max_tilt, 14.0 * common::kPi / 180.0);
}

// Vertical channel: a_z = vel_gain_z (u_z - v_z), clamped to +-max_accel_z (its own
// limit, not the horizontal one). From rest without drag one step gives v_z = a_z dt.
TEST(Quadrotor, VerticalAccelerationIsTheGainTimesTheErrorCappedAtMaxAccelZ) {
  QuadSettings s;
  s.drag = 0.0;
  s.max_accel_z = 1.2;
  s.max_accel_xy = 3.0;
  const double dt = 0.005;
  for (const double uz : {0.2, -0.4, 5.0, -5.0}) {
    Quadrotor q(s);
    q.step(Eigen::Vector4d(0.0, 0.0, uz, 0.0), dt);
    const double a = std::clamp(s.vel_gain_z * uz, -s.max_accel_z, s.max_accel_z);
    EXPECT_NEAR(q.state().v.z(), a * dt, 1e-15) << "u_z = " << uz;
    EXPECT_NEAR(q.state().p.z(), a * dt * dt, 1e-15) << "u_z = " << uz;
  }
}

TEST(Quadrotor, ForwardCommandPitchesNoseDownAndMovesAlongHeading) {
  QuadState x0;
  x0.yaw = common::kPi / 2;  // facing east
  Quadrotor q(QuadSettings{}, x0);
  for (int i = 0; i < 100; ++i) q.step(Eigen::Vector4d(1.0, 0.0, 0.0, 0.0), 0.005);
  EXPECT_LT(q.state().pitch, 0.0);
  EXPECT_GT(q.state().v.y(), 0.1);
  EXPECT_NEAR(q.state().v.x(), 0.0, 1e-9);
}

TEST(Quadrotor, YawRateFollowsFirstOrderResponse) {
  QuadSettings s;
  Quadrotor q(s);
  const double dt = 0.001;
  const int n = static_cast<int>(std::lround(s.tau_yaw / dt));
  for (int i = 0; i < n; ++i) q.step(Eigen::Vector4d(0, 0, 0, 1.0), dt);
  EXPECT_NEAR(q.state().yaw_rate, 1.0 - std::exp(-1.0), 1e-9);
}

}  // namespace
}  // namespace tcmpc::sim
