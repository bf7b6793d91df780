// The region of interest around predicted corners (roi.h): in a file of its own so that
// the gate detector, which shares it, does not pull the tag detector's object in with it.
#include "roi.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tcmpc::detection {
namespace internal {
namespace {

/// One side of the ROI: [lo, hi] (px) grown, at least min_side, snapped outward to the grid,
/// then shifted (not cut) to fit in [0, extent), at most the extent.
void roiSide(double lo, double hi, double margin, int min_side, int extent, int& start, int& size) {
  const double grow = margin * (hi - lo);
  lo -= grow;
  hi += grow;
  if (hi - lo < min_side) {
    const double c = 0.5 * (lo + hi);
    lo = c - 0.5 * min_side;
    hi = c + 0.5 * min_side;
  }
  // Pixels whose centres lie in [lo, hi], snapped to the grid.
  int a = static_cast<int>(std::floor(lo / kRoiGrid)) * kRoiGrid;
  int b = static_cast<int>(std::ceil((hi + 1.0) / kRoiGrid)) * kRoiGrid;  // exclusive
  size = std::min(b - a, extent);
  start = std::clamp(a, 0, extent - size);
}

}  // namespace

std::optional<Roi> roiFor(const DetectorSettings& s,
                          const std::optional<features::Corners>& predicted, int W, int H) {
  if (!s.roi || !predicted) return std::nullopt;
  bool finite = true;
  double umin = 0, umax = 0, vmin = 0, vmax = 0;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d& p = (*predicted)[k];
    finite &= std::isfinite(p.x()) && std::isfinite(p.y());
    if (!finite) break;
    umin = k ? std::min(umin, p.x()) : p.x();
    umax = k ? std::max(umax, p.x()) : p.x();
    vmin = k ? std::min(vmin, p.y()) : p.y();
    vmax = k ? std::max(vmax, p.y()) : p.y();
  }
  // Absurd: a box many images wide (also keeps the integer arithmetic below in range).
  const bool sane = finite && umax - umin <= 10.0 * W && vmax - vmin <= 10.0 * H;
  const bool overlaps = umax >= 0 && vmax >= 0 && umin <= W - 1 && vmin <= H - 1;
  if (!sane || !overlaps) return std::nullopt;
  Roi roi;
  roi.shortest_edge = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 4; ++k)
    roi.shortest_edge =
        std::min(roi.shortest_edge, ((*predicted)[(k + 1) % 4] - (*predicted)[k]).norm());
  roiSide(umin, umax, s.roi_margin, s.roi_min_px, W, roi.u0, roi.width);
  roiSide(vmin, vmax, s.roi_margin, s.roi_min_px, H, roi.v0, roi.height);
  if (roi.width >= W && roi.height >= H) return std::nullopt;  // the full frame is the ROI
  return roi;
}

}  // namespace internal

}  // namespace tcmpc::detection
