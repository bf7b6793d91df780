#include "tcmpc/detection/detector.h"

#include <visp3/core/vpImagePoint.h>
#include <visp3/detection/vpDetectorAprilTag.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>
#include <vector>

#include "roi.h"
#include "tcmpc/common/luma.h"

namespace tcmpc::detection {
namespace {
using internal::Roi;

vpDetectorAprilTag::vpAprilTagFamily vispFamily(const std::string& family) {
  if (family == "tag36h11") return vpDetectorAprilTag::TAG_36h11;
  if (family == "tag25h9") return vpDetectorAprilTag::TAG_25h9;
  if (family == "tag16h5") return vpDetectorAprilTag::TAG_16h5;
  if (family == "tagStandard41h12") return vpDetectorAprilTag::TAG_STANDARD41h12;
  if (family == "tagStandard52h13") return vpDetectorAprilTag::TAG_STANDARD52h13;
  throw std::invalid_argument("detection.family = '" + family + "': no ViSP detector for it");
}

/// |shoelace area| of a polygon, px^2.
double polygonArea(const std::vector<vpImagePoint>& p) {
  double a = 0.0;
  for (size_t i = 0; i < p.size(); ++i) {
    const vpImagePoint& p0 = p[i];
    const vpImagePoint& p1 = p[(i + 1) % p.size()];
    a += p0.get_u() * p1.get_v() - p1.get_u() * p0.get_v();
  }
  return 0.5 * std::abs(a);
}

std::unique_ptr<vpDetectorAprilTag> makeDetector(const DetectorSettings& s, double decimate) {
  auto d = std::make_unique<vpDetectorAprilTag>(vispFamily(s.family));
  d->setAprilTagQuadDecimate(static_cast<float>(decimate));
  d->setAprilTagNbThreads(s.threads);
  d->setAprilTagRefineEdges(s.refine_edges);
  d->setAprilTagQuadSigma(static_cast<float>(s.quad_sigma));
  return d;
}

}  // namespace

/// Automatic ROI decimation: the largest integer factor that leaves the predicted tag's
/// shortest edge at least this long in the decimated image (quads shorter than about
/// 10 px are lost; 24 px keeps a margin for the tag growing between frames), at most 4.
constexpr double kAutoDecimateEdgePx = 24.0;
constexpr int kMaxAutoDecimate = 4;

/// One ViSP detector for every search: each vpDetectorAprilTag builds the tag family's
/// error-correcting decode table when it is made (most of a rendered run's start-up after
/// the dynamic loading), while the decimation is a plain setting of apriltag's detector,
/// read at each detect. So the full frame and the ROI share the detector and each search
/// sets its own decimation first.
struct TagDetector::Impl {
  std::unique_ptr<vpDetectorAprilTag> detector;
  vpImage<unsigned char> roi_image;
  vpImage<unsigned char> grey;  // colour input, converted

  /// The detector set to decimate by d (an assignment in apriltag's settings).
  vpDetectorAprilTag& at(double d) {
    detector->setAprilTagQuadDecimate(static_cast<float>(d));
    return *detector;
  }
};

TagDetector::TagDetector(const DetectorSettings& s, int tag_id)
    : settings_(s), tag_id_(tag_id), impl_(std::make_unique<Impl>()) {
  const auto errors = common::validate(s, "detection");
  if (!errors.empty()) {
    std::string msg = errors.front();
    for (size_t i = 1; i < errors.size(); ++i) msg += "; " + errors[i];
    throw std::invalid_argument(msg);
  }
  const int codes = tagFamilyCodes(s.family);
  if (tag_id < -1 || tag_id >= codes)
    throw std::invalid_argument("target.tag_id = " + std::to_string(tag_id) +
                                ": must be -1 (largest tag) or an id of " + s.family + " (0.." +
                                std::to_string(codes - 1) + ")");
  impl_->detector = makeDetector(s, s.quad_decimate);
}

TagDetector::~TagDetector() = default;
TagDetector::TagDetector(TagDetector&&) noexcept = default;
TagDetector& TagDetector::operator=(TagDetector&&) noexcept = default;

namespace {

/// Index of the wanted tag among the detector's results, -1 if absent.
int pick(vpDetectorAprilTag& d, int tag_id) {
  const std::vector<int> ids = d.getTagsId();
  int best = -1;
  double best_area = -1.0;
  for (size_t i = 0; i < d.getNbObjects() && i < ids.size(); ++i) {
    if (tag_id >= 0) {
      if (ids[i] == tag_id) return static_cast<int>(i);
      continue;
    }
    const double a = polygonArea(d.getPolygon(i));
    if (a > best_area) {
      best_area = a;
      best = static_cast<int>(i);
    }
  }
  return best;
}

/// apriltag places pixel i's centre at i + 0.5 (pixel i spans [i, i + 1]; see its
/// decimation rescale (p - 0.5) d + 0.5) and ViSP passes its corners through unchanged; the
/// project puts pixel centres at integers. Measured on rendered tags (0.7-4 m, yaw up to
/// 40 deg): mean offset (+0.44, +0.46) px before this correction.
constexpr double kApriltagPixelCentre = 0.5;

/// Corners of result i in the project's order and pixel convention, shifted by the ROI
/// origin (du, dv). ViSP's polygon is (bottom-left, bottom-right, top-right, top-left) of
/// the printed tag; ours is (top-left, top-right, bottom-right, bottom-left):
/// ours[k] = visp[3 - k].
features::Corners cornersOf(vpDetectorAprilTag& d, int i, double du, double dv) {
  const std::vector<vpImagePoint>& p = d.getPolygon(static_cast<size_t>(i));
  features::Corners c = features::zeroCorners();
  for (int k = 0; k < 4; ++k) {
    const vpImagePoint& q = p[static_cast<size_t>(3 - k)];
    c[k] = Eigen::Vector2d(q.get_u() - kApriltagPixelCentre + du,
                           q.get_v() - kApriltagPixelCentre + dv);
  }
  return c;
}

}  // namespace

Detection TagDetector::detect(const vpImage<unsigned char>& image,
                              const std::optional<features::Corners>& predicted) {
  const auto t0 = std::chrono::steady_clock::now();
  Detection out;
  const int W = static_cast<int>(image.getWidth());
  const int H = static_cast<int>(image.getHeight());
  auto finish = [&]() {
    out.detect_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    return out;
  };
  if (W == 0 || H == 0) return finish();

  const std::optional<Roi> found_roi = internal::roiFor(settings_, predicted, W, H);
  const bool use_roi = found_roi.has_value();
  const Roi roi = found_roi.value_or(Roi{});
  const double shortest_edge = roi.shortest_edge;

  if (use_roi) {
    out.roi_tried = true;
    vpImage<unsigned char>& sub = impl_->roi_image;
    if (static_cast<int>(sub.getWidth()) != roi.width ||
        static_cast<int>(sub.getHeight()) != roi.height)
      sub.resize(static_cast<unsigned>(roi.height), static_cast<unsigned>(roi.width));
    for (int r = 0; r < roi.height; ++r)
      std::memcpy(sub[r], image[roi.v0 + r] + roi.u0, static_cast<size_t>(roi.width));
    const size_t level = static_cast<size_t>(
        std::clamp(static_cast<int>(shortest_edge / kAutoDecimateEdgePx), 1, kMaxAutoDecimate) -
        1);
    const double decimate =
        settings_.roi_decimate > 0.0 ? settings_.roi_decimate : static_cast<double>(level + 1);
    vpDetectorAprilTag& d = impl_->at(decimate);
    d.detect(sub);
    const int i = pick(d, tag_id_);
    if (i >= 0) {
      out.found = true;
      out.pixels = cornersOf(d, i, roi.u0, roi.v0);
      out.id = d.getTagsId()[static_cast<size_t>(i)];
      out.source = Source::kRoi;
      out.tags_seen = static_cast<int>(d.getNbObjects());
      return finish();
    }
  }

  vpDetectorAprilTag& d = impl_->at(settings_.quad_decimate);
  d.detect(image);
  out.tags_seen = static_cast<int>(d.getNbObjects());
  const int i = pick(d, tag_id_);
  if (i >= 0) {
    out.found = true;
    out.pixels = cornersOf(d, i, 0.0, 0.0);
    out.id = d.getTagsId()[static_cast<size_t>(i)];
    out.source = Source::kFullFrame;
  }
  return finish();
}

Detection TagDetector::detect(const vpImage<vpRGBa>& image,
                              const std::optional<features::Corners>& predicted) {
  const auto t0 = std::chrono::steady_clock::now();
  // Luma (vpImageConvert would pull OpenCV's headers in).
  vpImage<unsigned char>& grey = impl_->grey;
  if (grey.getWidth() != image.getWidth() || grey.getHeight() != image.getHeight())
    grey.resize(image.getHeight(), image.getWidth());
  for (unsigned i = 0; i < image.getSize(); ++i) {
    const vpRGBa& p = image.bitmap[i];
    grey.bitmap[i] = common::luma601(p.R, p.G, p.B);
  }
  const double convert_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  Detection d = detect(impl_->grey, predicted);
  d.detect_us += convert_us;
  return d;
}

}  // namespace tcmpc::detection
