#pragma once

#include <Eigen/Core>

#include "tcmpc/common/params.h"

namespace tcmpc::control {

/// Safety limiter after the controller (paper Sec. 3): the translational speed is capped
/// by scaling the vector (direction kept), the yaw rate is clipped, and a non-finite
/// command becomes zero (hover) with a fault flag.
struct LimiterSettings {
  double max_speed{1.0};     // m/s, > 0 (paper: 1 m/s)
  double max_yaw_rate{1.0};  // rad/s, > 0

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"max_speed", "m/s", Rule::gt(0)}, s.max_speed);
    v({"max_yaw_rate", "rad/s", Rule::gt(0)}, s.max_yaw_rate);
  }
};

struct LimitedCommand {
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};  // (vx, vy, vz, wz), m/s and rad/s
  bool scaled{false};                          // speed or yaw rate was reduced
  bool fault{false};                           // input was non-finite; u is zero
};

LimitedCommand limitCommand(const Eigen::Vector4d& u, const LimiterSettings& s);

}  // namespace tcmpc::control
