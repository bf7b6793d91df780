// What the MPC tests plan with: the control period, a forward-camera-like interaction
// matrix (translations about -1, small couplings) and the paper's formulation.
#pragma once

#include <Eigen/Core>

#include "tcmpc/control/controller.h"

namespace tcmpc::control::testing {

constexpr double kTs = 1.0 / 30.0;

inline Eigen::Matrix4d typicalL() {
  Eigen::Matrix4d L;
  L << 0.05, -1.0, 0.02, 0.3, 0.01, 0.03, -1.0, 0.0, -1.0, 0.02, 0.01, 0.0, 0.0, 0.0, 0.0, -1.0;
  return L;
}

/// The paper's formulation, which the tests of the condensed integrator QP are written
/// for: the integrator prediction, the moment visibility rows with their 40 x 110 px
/// margin, no rate bound (the defaults plan with the lag, the corners and the tilt).
inline MpcSettings paperSettings() {
  MpcSettings s;
  s.model = PredictionModel::kIntegrator;
  s.state_set = StateSet::kVisibility;
  s.tilt_prediction = false;
  s.du_max.setZero();
  s.visibility_margin_px = Eigen::Vector2d(40.0, 110.0);
  return s;
}

}  // namespace tcmpc::control::testing
