#pragma once

#include <Eigen/Core>

#include "tcmpc/common/params.h"
#include "tcmpc/features/features.h"

namespace tcmpc::features {

/// The target (config section `target`): a square AprilTag and the desired camera-to-tag
/// geometry from which q* is computed (docs/paper.md).
struct TargetSettings {
  double tag_size{0.3};                      // side of the tag's outer black border, m, > 0
  double desired_distance{1.0};              // Z*: desired depth of the tag centre, m, > 0
  Eigen::Vector2d desired_offset{0.0, 0.0};  // desired tag centre in the camera (x right,
                                             // y down), m
  int tag_id{-1};                            // AprilTag id to servo on; -1: the first one detected

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"tag_size", "m", Rule::gt(0)}, s.tag_size);
    v({"desired_distance", "m", Rule::gt(0)}, s.desired_distance);
    v({"desired_offset", "m", Rule::any()}, s.desired_offset);
    v({"tag_id", "", Rule::ge(-1)}, s.tag_id);
  }
};

/// q* for a target straight ahead of the camera at the desired distance and offset.
inline Desired desiredFor(const TargetSettings& t, MountKind mount) {
  const Eigen::Vector3d c_t_tag(t.desired_offset.x(), t.desired_offset.y(), t.desired_distance);
  return FeatureModel::makeDesired(Eigen::Matrix3d::Identity(), c_t_tag, t.tag_size, mount);
}

}  // namespace tcmpc::features
