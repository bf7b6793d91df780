// The region of interest around predicted corners, shared by the tag and gate detectors.
#pragma once

#include <optional>

#include "tcmpc/detection/detector.h"

namespace tcmpc::detection::internal {

/// ROI origin and size are multiples of this: apriltag thresholds on 4x4-pixel tiles of
/// the decimated image, so an ROI on a 16 px grid sees the same tiles as the full frame at
/// decimation 1, 2 and 4 (same corners), and ROI sizes change in steps, not every frame.
constexpr int kRoiGrid = 16;

struct Roi {
  int u0{0}, v0{0}, width{0}, height{0};
  double shortest_edge{0.0};  // of the predicted quad, px
};

/// The ROI for `predicted` in a W x H image: the corners' box grown by roi_margin, at least
/// roi_min_px a side, on the grid, shifted into the image. Nothing when the prediction is
/// absent, not finite, absurdly large, entirely outside the image, or when the ROI would
/// be the whole image.
std::optional<Roi> roiFor(const DetectorSettings& s,
                          const std::optional<features::Corners>& predicted, int W, int H);

}  // namespace tcmpc::detection::internal
