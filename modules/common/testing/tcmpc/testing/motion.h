// Rigid motions for the finite-difference checks of the interaction matrix (features_test,
// runtime_interaction_test): one pose constructor and one body motion under an input.
#pragma once

#include <Eigen/Geometry>

#include "tcmpc/common/geometry.h"

namespace tcmpc::testing {

using Iso = Eigen::Isometry3d;

inline Iso makeIso(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Iso T = Iso::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

/// Body displacement after time t under the constant body input u = (vx, vy, vz, wz)
/// (FRD twist, exact for a constant twist's rotation, first order in the translation).
inline Iso bodyMotion(const Eigen::Vector4d& u, double t) {
  const common::Vector6d tw = common::multirotorJacobian() * u;
  const Eigen::Vector3d w = tw.tail<3>() * t;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (w.norm() > 0.0) R = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  return makeIso(R, tw.head<3>() * t);
}

}  // namespace tcmpc::testing
