// The one pi and the one angle wrap of the project (every module uses these).
#pragma once

#include <cmath>

namespace tcmpc::common {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;

/// Wraps an angle to (-pi, pi], rad. Exact: an angle already in range is returned
/// unchanged, and std::remainder is exact, so no rounding is added; NaN and Inf pass through.
inline double wrapAngle(double a) {
  if (!std::isfinite(a) || (a > -kPi && a <= kPi)) return a;
  a = std::remainder(a, 2.0 * kPi);  // in [-pi, pi]
  return a <= -kPi ? a + 2.0 * kPi : a;
}

}  // namespace tcmpc::common
