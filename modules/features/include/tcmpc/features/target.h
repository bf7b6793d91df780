#pragma once

#include <Eigen/Core>
#include <array>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"
#include "tcmpc/features/features.h"

namespace tcmpc::features {

/// What the camera servos on (config `target.kind`, `--target`).
enum class TargetKind {
  kApriltag,  ///< the corners of a square AprilTag's black border (target.tag_size)
  kGate,      ///< the inner corners of a gate's square opening, found without a marker
              ///< (target.gate_size, target.gate_frame)
};

/// The target (config section `target`): a square AprilTag or a gate's square opening, and
/// the desired camera-to-target geometry from which q* is computed (docs/paper.md).
struct TargetSettings {
  TargetKind kind{TargetKind::kApriltag};
  double tag_size{0.3};                      // side of the tag's outer black border, m, > 0
  double desired_distance{1.0};              // Z*: desired depth of the tag centre, m, > 0
  Eigen::Vector2d desired_offset{0.0, 0.0};  // desired target centre in the camera (x right,
                                             // y down), m (both kinds)
  int tag_id{-1};                            // AprilTag id to servo on; -1: the first one detected
  /// kind = gate: the side of the square opening (inside the bars), m, and the bars' width
  /// (the detector checks the band of that width around the opening), m.
  double gate_size{1.0};
  double gate_frame{0.08};
  /// kind = gate: Z*, the desired depth of the opening's centre, m. The opening must fit in
  /// the image with the controller's visibility margins: 1 m at 2.5 m spans 246 px of 480.
  double gate_distance{2.5};

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"kind", "", Rule::any()}, s.kind);
    v({"tag_size", "m", Rule::gt(0)}, s.tag_size);
    v({"desired_distance", "m", Rule::gt(0)}, s.desired_distance);
    v({"desired_offset", "m", Rule::any()}, s.desired_offset);
    v({"tag_id", "", Rule::ge(-1)}, s.tag_id);
    v({"gate_size", "m", Rule::gt(0)}, s.gate_size);
    v({"gate_frame", "m", Rule::gt(0)}, s.gate_frame);
    v({"gate_distance", "m", Rule::gt(0)}, s.gate_distance);
  }

  bool gate() const { return kind == TargetKind::kGate; }
  /// The side of the square the features are moments of, m.
  double squareSide() const { return gate() ? gate_size : tag_size; }
  /// Z* of that square's centre, m.
  double desiredDepth() const { return gate() ? gate_distance : desired_distance; }
};

/// q* for a target straight ahead of the camera at the desired distance and offset.
inline Desired desiredFor(const TargetSettings& t, MountKind mount) {
  const Eigen::Vector3d c_t_tag(t.desired_offset.x(), t.desired_offset.y(), t.desiredDepth());
  return FeatureModel::makeDesired(Eigen::Matrix3d::Identity(), c_t_tag, t.squareSide(), mount);
}

}  // namespace tcmpc::features

namespace tcmpc::common {
template <>
struct EnumTable<features::TargetKind> {
  static constexpr std::array<EnumEntry<features::TargetKind>, 2> entries{
      {{features::TargetKind::kApriltag, "apriltag"}, {features::TargetKind::kGate, "gate"}}};
};
}  // namespace tcmpc::common
