// What the image front ends share (simulate's rendered camera, replay, live): where the
// detector looks first (RoiHint), one detection into the observation, and the check of
// the target id against the tag family.
#pragma once

#include <visp3/core/vpImage.h>

#include <Eigen/Core>
#include <optional>
#include <string>

#include "tcmpc/config/config.h"
#include "tcmpc/detection/target_detector.h"
#include "tcmpc/features/features.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/runner/records.h"
#include "tcmpc/runner/summary.h"

namespace tcmpc::runner {

/// Where the detector should look first: the last detected corners, moved by the change
/// of the tag centre the pipeline's latest estimate has seen since (the filter's
/// prediction when it coasts); none once the tag has been missing for a while without
/// the filter.
class RoiHint {
 public:
  explicit RoiHint(const features::CameraIntrinsics& k) : k_(k) {}

  /// After each frame: the pipeline's record and the corners detected in it, if any.
  void update(const pipeline::StepRecord& r, const std::optional<features::Corners>& found) {
    centre_now_ = centre(r);
    if (found) {
      corners_ = found;
      centre_at_detection_ = centre_now_;
      missed_ = 0;
    } else {
      ++missed_;
    }
  }

  /// Forgets the corners seen so far (the target changed: a course's next gate).
  void forget() {
    corners_.reset();
    centre_at_detection_.reset();
    centre_now_.reset();
    missed_ = 0;
  }

  std::optional<features::Corners> predict() const {
    if (!corners_ || missed_ > kMaxMissed) return std::nullopt;
    features::Corners c = *corners_;
    if (centre_now_ && centre_at_detection_) {
      const Eigen::Vector2d shift((centre_now_->x() - centre_at_detection_->x()) * k_.px,
                                  (centre_now_->y() - centre_at_detection_->y()) * k_.py);
      for (auto& p : c) p += shift;
    }
    return c;
  }

 private:
  static constexpr int kMaxMissed = 15;  // frames (0.5 s at 30 Hz)
  // The tag centre in normalised coordinates: x_n / a_n, y_n / a_n.
  static std::optional<Eigen::Vector2d> centre(const pipeline::StepRecord& r) {
    if (!r.servoing || !(r.q[2] > 0.0)) return std::nullopt;
    return Eigen::Vector2d(r.q[0] / r.q[2], r.q[1] / r.q[2]);
  }
  features::CameraIntrinsics k_;
  std::optional<features::Corners> corners_;
  std::optional<Eigen::Vector2d> centre_at_detection_;
  std::optional<Eigen::Vector2d> centre_now_;  // of the latest record
  int missed_{0};
};

/// Runs the detector on `image` where `hint` predicts the tag, fills *row (what the
/// detector did) and, when found, obs->detected and obs->pixels.
/// @return the corners found, for the hint's next update (std::nullopt: not found).
std::optional<features::Corners> detectInto(detection::TargetDetector& detector,
                                            const vpImage<unsigned char>& image,
                                            const RoiHint& hint, pipeline::Observation* obs,
                                            DetectionRow* row);

/// @throws config::ConfigError naming target.tag_id when the tag family has no such tag
/// (in either camera mode: the geometric Monte Carlo user would otherwise fly a tag no
/// detector could find).
void checkTargetId(const config::AppConfig& cfg);

/// @throws replay::InputError naming the frame when an image is not the calibration's
/// size (`what` says what to do about it).
void checkFrameSize(const std::string& name, const vpImage<unsigned char>& image,
                    const features::CameraIntrinsics& k, const std::string& what);

/// The summary's identity fields of a run of `cfg` (controller, kf, seed), for `scenario`
/// with its metrics on `error_source` ("truth" or "measured").
RunSummary runIdentity(const config::AppConfig& cfg, const std::string& scenario,
                       const std::string& error_source);

}  // namespace tcmpc::runner
