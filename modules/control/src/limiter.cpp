#include "tcmpc/control/limiter.h"

#include <algorithm>
#include <cmath>

namespace tcmpc::control {

LimitedCommand limitCommand(const Eigen::Vector4d& u, const LimiterSettings& s) {
  LimitedCommand out;
  if (!u.allFinite()) {
    out.fault = true;  // non-finite controller output: hover
    return out;
  }
  out.u = u;
  const double speed = u.head<3>().norm();
  if (speed > s.max_speed) {
    // Scale down, then step the factor below any rounding so |v| <= max_speed exactly.
    double k = s.max_speed / speed;
    // Rounding of the norm is a few ulp, so a few steps always suffice; the bound keeps a
    // wrong speed (or a future edit) from turning this into an endless loop in flight.
    for (int i = 0; i < 64 && (k * u.head<3>()).norm() > s.max_speed; ++i)
      k = std::nextafter(k, 0.0);
    out.u.head<3>() = k * u.head<3>();
    out.scaled = true;
  }
  if (std::abs(u[3]) > s.max_yaw_rate) {
    out.u[3] = std::clamp(u[3], -s.max_yaw_rate, s.max_yaw_rate);
    out.scaled = true;
  }
  return out;
}

}  // namespace tcmpc::control
