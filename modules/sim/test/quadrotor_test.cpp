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
  for (int i = 0; i < 2000; ++i) q.step(u, 0.005);  // 10 s
  EXPECT_LT((q.bodyVelocity() - u.head<3>()).norm(), 1e-3);
  EXPECT_NEAR(q.state().yaw, 0.7, 1e-9);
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
