#pragma once

#include <Eigen/Core>

#include "tcmpc/common/params.h"

namespace tcmpc::control {

/// Safety limiter after the controller (paper Sec. 3): the translational speed is capped
/// by scaling the vector (direction kept), the yaw rate is clipped, and a non-finite
/// command becomes zero (hover) with a fault flag. The ceilings are what a small
/// multicopter flying at a tag indoors can follow: a limit above them is a typo or a
/// unit mistake (km/h, deg/s), not a setting, and is refused.
struct LimiterSettings {
  static constexpr double kMaxSpeedCeiling = 5.0;    // m/s
  static constexpr double kMaxYawRateCeiling = 2.0;  // rad/s
  double max_speed{1.0};     // m/s, (0, 5] (paper: 1 m/s)
  double max_yaw_rate{1.0};  // rad/s, (0, 2]

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"max_speed", "m/s", Rule::aboveUpTo(0, kMaxSpeedCeiling)}, s.max_speed);
    v({"max_yaw_rate", "rad/s", Rule::aboveUpTo(0, kMaxYawRateCeiling)}, s.max_yaw_rate);
  }
};

struct LimitedCommand {
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};  // (vx, vy, vz, wz), m/s and rad/s
  bool scaled{false};                          // speed or yaw rate was reduced
  bool fault{false};                           // input was non-finite; u is zero
};

LimitedCommand limitCommand(const Eigen::Vector4d& u, const LimiterSettings& s);

}  // namespace tcmpc::control
