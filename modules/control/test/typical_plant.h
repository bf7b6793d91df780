// What the MPC tests plan with: the control period and a forward-camera-like interaction
// matrix (translations about -1, small couplings).
#pragma once

#include <Eigen/Core>

namespace tcmpc::control::testing {

constexpr double kTs = 1.0 / 30.0;

inline Eigen::Matrix4d typicalL() {
  Eigen::Matrix4d L;
  L << 0.05, -1.0, 0.02, 0.3, 0.01, 0.03, -1.0, 0.0, -1.0, 0.02, 0.01, 0.0, 0.0, 0.0, 0.0, -1.0;
  return L;
}

}  // namespace tcmpc::control::testing
