// The detector of the configured target (target.kind): the AprilTag detector or the gate
// detector, behind one detect().
#pragma once

#include <memory>
#include <optional>

#include "tcmpc/detection/detector.h"
#include "tcmpc/detection/gate_detector.h"
#include "tcmpc/features/target.h"

namespace tcmpc::detection {

class TargetDetector {
 public:
  /// @throws std::invalid_argument for bad settings (the detectors' own).
  TargetDetector(const DetectorSettings& s, const features::TargetSettings& target,
                 const features::CameraIntrinsics& intrinsics);

  /// The AprilTag detector: servo on tag `id` from now on (a gate detector ignores it).
  void setTagId(int id) {
    if (tag_) tag_->setTagId(id);
  }
  /// The tag the AprilTag detector servos on (-1: the largest; a gate detector: -1).
  int tagId() const { return tag_ ? tag_->tagId() : -1; }

  Detection detect(const vpImage<unsigned char>& image,
                   const std::optional<features::Corners>& predicted = std::nullopt) {
    return tag_ ? tag_->detect(image, predicted) : gate_->detect(image, predicted);
  }

 private:
  std::optional<TagDetector> tag_;
  std::optional<GateDetector> gate_;
};

inline TargetDetector::TargetDetector(const DetectorSettings& s,
                                      const features::TargetSettings& target,
                                      const features::CameraIntrinsics& intrinsics) {
  if (target.gate())
    gate_.emplace(s, GateShape{target.gate_size, target.gate_size, target.gate_frame}, intrinsics);
  else
    tag_.emplace(s, target.tag_id);
}

}  // namespace tcmpc::detection
