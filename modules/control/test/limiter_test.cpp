#include "tcmpc/control/limiter.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>

namespace tcmpc::control {
namespace {

TEST(Limiter, SpeedIsScaledKeepingDirection) {
  LimiterSettings s;
  const Eigen::Vector4d u(3.0, 4.0, 0.0, 0.2);
  const LimitedCommand c = limitCommand(u, s);
  EXPECT_NEAR(c.u.head<3>().norm(), 1.0, 1e-12);
  EXPECT_NEAR(c.u[0] / c.u[1], 0.75, 1e-12);
  EXPECT_DOUBLE_EQ(c.u[3], 0.2);
  EXPECT_TRUE(c.scaled);
  EXPECT_FALSE(c.fault);
}

TEST(Limiter, ScaledSpeedNeverExceedsTheLimitEvenByRounding) {
  LimiterSettings s;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> d(-5.0, 5.0);
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector4d u(d(rng), d(rng), d(rng), 0.0);
    const LimitedCommand c = limitCommand(u, s);
    ASSERT_LE(c.u.head<3>().norm(), s.max_speed) << u.transpose();
    if (u.head<3>().norm() > s.max_speed) ASSERT_NEAR(c.u.head<3>().norm(), 1.0, 1e-12);
  }
}

TEST(Limiter, EveryTranslationalAxisCountsTowardsTheSpeed) {
  LimiterSettings s;
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::Vector4d u = Eigen::Vector4d::Zero();
    u[axis] = -3.0;
    const LimitedCommand c = limitCommand(u, s);
    EXPECT_TRUE(c.scaled) << "axis " << axis;
    EXPECT_NEAR(c.u[axis], -1.0, 1e-12) << "axis " << axis;
    EXPECT_LE(c.u.head<3>().norm(), s.max_speed);
  }
}

TEST(Limiter, YawRateIsClipped) {
  LimiterSettings s;
  s.max_yaw_rate = 0.5;
  const LimitedCommand c = limitCommand(Eigen::Vector4d(0.1, 0, 0, -2.0), s);
  EXPECT_DOUBLE_EQ(c.u[3], -0.5);
  EXPECT_DOUBLE_EQ(c.u[0], 0.1);
}

TEST(Limiter, CommandInsideLimitsIsUntouched) {
  const Eigen::Vector4d u(0.3, -0.2, 0.1, 0.4);
  const LimitedCommand c = limitCommand(u, LimiterSettings{});
  EXPECT_EQ(c.u, u);
  EXPECT_FALSE(c.scaled);
}

TEST(Limiter, NonFiniteBecomesHoverWithAFault) {
  const Eigen::Vector4d u(0.3, std::numeric_limits<double>::quiet_NaN(), 0.1, 0.0);
  const LimitedCommand c = limitCommand(u, LimiterSettings{});
  EXPECT_TRUE(c.fault);
  EXPECT_EQ(c.u, Eigen::Vector4d::Zero());
  const LimitedCommand d =
      limitCommand(Eigen::Vector4d(std::numeric_limits<double>::infinity(), 0, 0, 0), {});
  EXPECT_TRUE(d.fault);
  EXPECT_EQ(d.u, Eigen::Vector4d::Zero());
}

}  // namespace
}  // namespace tcmpc::control
