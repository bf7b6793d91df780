// Frames and rigid-body helpers shared by every module (docs/paper.md).
// Camera: x right, y down, z optical axis. Body: FRD. World: NED (x north, y east, z down).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tcmpc::common {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Matrix64d = Eigen::Matrix<double, 6, 4>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Skew-symmetric matrix [v]x such that [v]x w = v x w.
inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

/// Rotation from body FRD to world NED for Z-Y-X Euler angles (yaw, pitch, roll), rad.
inline Eigen::Matrix3d rotationFromRpy(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// Velocity twist transform aVb (6x6) mapping a twist (v; w) expressed at frame b to
/// frame a, given the pose of b in a (a_R_b, a_t_b): [R, [t]x R; 0, R] (ViSP convention).
inline Matrix6d twistTransform(const Eigen::Matrix3d& a_R_b, const Eigen::Vector3d& a_t_b) {
  Matrix6d V = Matrix6d::Zero();
  V.topLeftCorner<3, 3>() = a_R_b;
  V.topRightCorner<3, 3>() = skew(a_t_b) * a_R_b;
  V.bottomRightCorner<3, 3>() = a_R_b;
  return V;
}

/// eJe for a multirotor: maps the four commandable body inputs u = (vx, vy, vz, wz)
/// (m/s, m/s, m/s, rad/s) to the 6-dof body twist (vx, vy, vz, 0, 0, wz).
inline Matrix64d multirotorJacobian() {
  Matrix64d J = Matrix64d::Zero();
  J(0, 0) = J(1, 1) = J(2, 2) = 1.0;
  J(5, 3) = 1.0;
  return J;
}

}  // namespace tcmpc::common
