// Gate detection without a marker: the four inner corners of a gate's opening found in a
// grey image from its edges (OpenCV), checked against what a gate must look like.
#pragma once

#include <visp3/core/vpImage.h>

#include <memory>
#include <optional>

#include "tcmpc/detection/detector.h"
#include "tcmpc/features/features.h"

namespace tcmpc::detection {

/// What the detector knows of the gate: its opening (inside the bars) and the bars' width.
struct GateShape {
  double width{1.0};   // m, > 0
  double height{1.0};  // m, > 0
  double frame{0.08};  // bar width, m, > 0
};

/// Finds a gate's opening: edges (Canny on the lightly blurred image, dilated by a pixel
/// so that the opening's boundary closes where its contrast changes sign), the holes of the
/// edge-free regions (the bars around the opening are one region whatever is seen through
/// it), those whose outline simplifies to a convex quadrilateral, each edge refit as a line
/// through the sub-pixel gradient maxima across it, the corners as the lines' crossings.
/// A quadrilateral is the gate only when it passes every test:
///  - shape: through the camera's pinhole, a rectangle of the opening's aspect ratio
///    (the homography's two plane axes orthogonal and of equal scale within 12 %),
///    upright (the opening's vertical within 30 deg of the image's);
///  - frame: the band a bar wide around it uniform (the four bars one grey), and the
///    inside differs from it along most of each edge;
///  - fit: each edge's gradient maxima on a line (most within 1 px).
/// Two quadrilaterals that pass and lie outside each other: unsure, none reported (a
/// quadrilateral inside the one reported, such as a tag seen through the opening, does
/// not count). The ROI is the tag detector's (DetectorSettings roi, roi_margin,
/// roi_min_px); not found there, the full frame.
///
/// Corners are in the tag's order (0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left
/// as seen from the camera), pixel centres at integers. Lens distortion is not modelled in
/// the shape test (the pinhole px, py, u0, v0 are used).
class GateDetector {
 public:
  /// @throws std::invalid_argument for bad settings or a non-positive shape.
  GateDetector(const DetectorSettings& s, const GateShape& shape,
               const features::CameraIntrinsics& intrinsics);
  ~GateDetector();
  GateDetector(GateDetector&&) noexcept;
  GateDetector& operator=(GateDetector&&) noexcept;

  /// Detection: found, pixels, source; tags_seen = quadrilaterals that passed every test
  /// (in the image searched last); id 0 when found. `unsure` when two were apart.
  Detection detect(const vpImage<unsigned char>& image,
                   const std::optional<features::Corners>& predicted = std::nullopt);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tcmpc::detection
