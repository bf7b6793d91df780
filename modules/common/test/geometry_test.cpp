#include "tcmpc/common/geometry.h"

#include <gtest/gtest.h>

#include "tcmpc/common/angles.h"

namespace tcmpc::common {
namespace {

TEST(WrapAngle, MapsToTheHalfOpenIntervalExactly) {
  EXPECT_EQ(wrapAngle(0.0), 0.0);
  EXPECT_EQ(wrapAngle(kPi), kPi);
  EXPECT_EQ(wrapAngle(-kPi), kPi);
  EXPECT_EQ(wrapAngle(0.3), 0.3);  // in range: unchanged, bit for bit
  EXPECT_NEAR(wrapAngle(3 * kPi / 2), -kPi / 2, 1e-15);
  EXPECT_NEAR(wrapAngle(-6.0), 2 * kPi - 6.0, 1e-15);
  EXPECT_NEAR(wrapAngle(7 * kPi + 0.1), -kPi + 0.1, 1e-14);
  EXPECT_TRUE(std::isnan(wrapAngle(std::nan(""))));
}

TEST(Geometry, SkewIsCrossProduct) {
  const Eigen::Vector3d a(0.3, -1.2, 2.0), b(-0.7, 0.4, 1.1);
  EXPECT_LT((skew(a) * b - a.cross(b)).norm(), 1e-15);
}

TEST(Geometry, RpyIsZyxAndOrthonormal) {
  const Eigen::Matrix3d R = rotationFromRpy(0.1, -0.2, 0.3);
  EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  // Pure yaw rotates north into east for +90 deg.
  const Eigen::Vector3d east = rotationFromRpy(0, 0, kPi / 2) * Eigen::Vector3d::UnitX();
  EXPECT_LT((east - Eigen::Vector3d::UnitY()).norm(), 1e-15);
}

TEST(Geometry, TwistTransformMovesPointVelocity) {
  // A body rotating at w about its origin: a point rigidly attached at t moves with w x t.
  const Eigen::Matrix3d R = rotationFromRpy(0.2, 0.1, -0.4);
  const Eigen::Vector3d t(0.1, -0.05, 0.2);
  Vector6d body;
  body << 0.5, -0.1, 0.2, 0.3, -0.2, 0.7;
  // Frame a is rigidly attached; the twist of a expressed in a is aVb * twist_b with
  // the pose of b in a. Check against the direct formula.
  const Vector6d a = twistTransform(R, t) * body;
  const Eigen::Vector3d v_expected = R * body.head<3>() + t.cross(R * body.tail<3>());
  EXPECT_LT((a.head<3>() - v_expected).norm(), 1e-15);
  EXPECT_LT((a.tail<3>() - R * body.tail<3>()).norm(), 1e-15);
}

TEST(Geometry, MultirotorJacobianSelectsFourInputs) {
  const Eigen::Vector4d u(1, 2, 3, 4);
  const Vector6d tw = multirotorJacobian() * u;
  EXPECT_EQ(tw, (Vector6d() << 1, 2, 3, 0, 0, 4).finished());
}

}  // namespace
}  // namespace tcmpc::common
