#include "tcmpc/control/limiter.h"

#include <algorithm>
#include <cmath>

namespace tcmpc::control {

LimitedCommand limitCommand(const Eigen::Vector4d& u, const LimiterSettings& s) {
  LimitedCommand out;
  if (!u.allFinite()) {
    out.fault = true;
    out.reason = "non-finite controller output replaced by hover";
    return out;
  }
  out.u = u;
  const double speed = u.head<3>().norm();
  if (speed > s.max_speed) {
    out.u.head<3>() *= s.max_speed / speed;
    out.scaled = true;
  }
  if (std::abs(u[3]) > s.max_yaw_rate) {
    out.u[3] = std::clamp(u[3], -s.max_yaw_rate, s.max_yaw_rate);
    out.scaled = true;
  }
  return out;
}

}  // namespace tcmpc::control
