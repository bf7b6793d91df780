// What PX4's receiver flies for a setpoint: in a file of its own so that a program
// checking it links no simulator.
#include <Eigen/Geometry>

#include "tcmpc/sitl/sitl.h"

namespace tcmpc::sitl {
namespace px4 = mavlink::px4;

std::optional<Eigen::Vector4d> px4VelocitySetpoint(const mavlink::SetPositionTargetLocalNed& sp,
                                                   const mavlink::Euler& att) {
  if (sp.type_mask != px4::kMaskVelocityYawRate) return std::nullopt;
  const Eigen::Vector3d v(sp.vx, sp.vy, sp.vz);
  if (sp.coordinate_frame == px4::kFrameLocalNed)
    return Eigen::Vector4d(v.x(), v.y(), v.z(), sp.yaw_rate);
  if (sp.coordinate_frame != px4::kFrameBodyNed) return std::nullopt;  // PX4: "unsupported"
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(att.yaw, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(att.pitch, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(att.roll, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d n = r * v;
  return Eigen::Vector4d(n.x(), n.y(), n.z(), sp.yaw_rate);
}

}  // namespace tcmpc::sitl
