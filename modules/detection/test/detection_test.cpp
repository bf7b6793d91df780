#include <gtest/gtest.h>
#include <visp3/core/vpConfig.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <iostream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "tcmpc/common/angles.h"
#include "tcmpc/detection/detector.h"
#include "tcmpc/detection/tag_bitmap.h"
#include "test_helpers.h"

namespace tcmpc::detection {
namespace {

using testing::camera;
using testing::thrownMessage;

using common::kDegToRad;
using features::CameraIntrinsics;
using features::Corners;

constexpr double kTagSize = 0.3;  // m, side of the black border (the detected quad)

/// A tag placed in front of the camera: pattern, pose of the tag frame (x right, y down as
/// printed, z into the tag) in the camera, side of its detected quad.
struct PlacedTag {
  TagBitmap bitmap;
  Eigen::Matrix3d c_R_tag{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d c_t_tag{0.0, 0.0, 1.0};
  double size{kTagSize};
};

Eigen::Matrix3d Ry(double deg) {
  return Eigen::AngleAxisd(deg * kDegToRad, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d Rz(double deg) {
  return Eigen::AngleAxisd(deg * kDegToRad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

/// Expected corners (px) of a placed tag, in the project's order.
Corners expectedCorners(const PlacedTag& t, const CameraIntrinsics& k) {
  return features::toPixels(features::projectTag(t.c_R_tag, t.c_t_tag, t.size), k);
}

/// Draws the tags over a grey (128) background: every output pixel is the mean of 4x4
/// samples, each inverse-mapped through the tag's homography to the tag plane and looked
/// up in its bitmap (nearest cell). Pixel (u, v) integer is the pixel centre.
vpImage<unsigned char> render(const std::vector<PlacedTag>& tags, const CameraIntrinsics& k) {
  vpImage<unsigned char> img(static_cast<unsigned>(k.height), static_cast<unsigned>(k.width), 128);
  Eigen::Matrix3d K;
  K << k.px, 0, k.u0, 0, k.py, k.v0, 0, 0, 1;
  std::vector<Eigen::Matrix3d> inv;
  for (const auto& t : tags) {
    Eigen::Matrix3d H;  // (X, Y, 1) on the tag plane -> pixel
    H.col(0) = K * t.c_R_tag.col(0);
    H.col(1) = K * t.c_R_tag.col(1);
    H.col(2) = K * t.c_t_tag;
    inv.push_back(H.inverse());
  }
  constexpr int kSub = 4;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      double sum = 0.0;
      for (int sy = 0; sy < kSub; ++sy)
        for (int sx = 0; sx < kSub; ++sx) {
          const Eigen::Vector3d p(u + (sx + 0.5) / kSub - 0.5, v + (sy + 0.5) / kSub - 0.5, 1.0);
          double value = 128.0;
          for (size_t i = 0; i < tags.size(); ++i) {
            const Eigen::Vector3d q = inv[i] * p;
            if (!(q.z() > 0.0)) continue;
            const TagBitmap& b = tags[i].bitmap;
            const double cell = tags[i].size / b.quadCells();
            const double h = 0.5 * tags[i].size;
            const int col =
                static_cast<int>(std::floor((q.x() / q.z() + h) / cell)) + b.border_cells;
            const int row =
                static_cast<int>(std::floor((q.y() / q.z() + h) / cell)) + b.border_cells;
            if (col < 0 || row < 0 || col >= b.size || row >= b.size) continue;
            value = b.at(row, col);
            break;
          }
          sum += value;
        }
      img[v][u] = static_cast<unsigned char>(std::lround(sum / (kSub * kSub)));
    }
  return img;
}

double maxCornerError(const Corners& a, const Corners& b) {
  double e = 0.0;
  for (int i = 0; i < 4; ++i) e = std::max(e, (a[i] - b[i]).norm());
  return e;
}

/// A tag straight ahead at distance z, yawed about the camera's y axis, then offset.
PlacedTag tagAt(int id, double z, double yaw_deg, double x = 0.0, double y = 0.0,
                double roll_deg = 0.0) {
  return PlacedTag{tagBitmap("tag36h11", id), Ry(yaw_deg) * Rz(roll_deg), {x, y, z}, kTagSize};
}

DetectorSettings fullFrameOnly(double decimate) {
  DetectorSettings s;
  s.quad_decimate = decimate;
  s.roi = false;
  return s;
}

// ---------------------------------------------------------------------------------------
// Settings

TEST(TagDetectorSettings, BadSettingsAndTagIdThrowNamingTheField) {
  DetectorSettings s;
  s.threads = 0;
  s.roi_margin = -1.0;
  const std::string m1 = thrownMessage([&] { TagDetector(s, -1); });
  EXPECT_NE(m1.find("detection.threads = 0: must be in [1, 16]"), std::string::npos) << m1;
  EXPECT_NE(m1.find("detection.roi_margin = -1"), std::string::npos) << m1;
  DetectorSettings f;
  f.family = "tag37h12";
  const std::string m2 = thrownMessage([&] { TagDetector(f, -1); });
  EXPECT_NE(m2.find("detection.family"), std::string::npos) << m2;
  EXPECT_NE(m2.find("tag37h12"), std::string::npos) << m2;
  const std::string m3 = thrownMessage([] { TagDetector(DetectorSettings{}, 587); });
  EXPECT_NE(m3.find("587"), std::string::npos) << m3;
  EXPECT_THROW(TagDetector(DetectorSettings{}, -2), std::invalid_argument);
  EXPECT_TRUE(common::validate(DetectorSettings{}).empty());
}

// ---------------------------------------------------------------------------------------
// Corners

TEST(TagDetector, CornersMatchTheProjectionWithinHalfAPixelInTheProjectsOrder) {
  const auto k = camera();
  for (double decimate : {1.0, 2.0}) {
    TagDetector d(fullFrameOnly(decimate), -1);
    for (double z : {0.7, 1.5, 2.5, 4.0})
      for (double yaw : {0.0, 25.0, -40.0})
        for (double x : {0.0, 0.031}) {
          SCOPED_TRACE("decimate " + std::to_string(decimate) + " z " + std::to_string(z) +
                       " yaw " + std::to_string(yaw) + " x " + std::to_string(x));
          const PlacedTag t = tagAt(3, z, yaw, x, -0.6 * x);
          const Corners expected = expectedCorners(t, k);
          const Detection det = d.detect(render({t}, k));
          ASSERT_TRUE(det.found);
          EXPECT_EQ(det.id, 3);
          EXPECT_EQ(det.source, Source::kFullFrame);
          EXPECT_FALSE(det.roi_tried);
          EXPECT_EQ(det.tags_seen, 1);
          for (int i = 0; i < 4; ++i) {
            EXPECT_LT((det.pixels[i] - expected[i]).norm(), 0.5) << "corner " << i;
            // Order: detected corner i is nearest projected corner i.
            int nearest = 0;
            for (int j = 1; j < 4; ++j)
              if ((det.pixels[i] - expected[j]).norm() < (det.pixels[i] - expected[nearest]).norm())
                nearest = j;
            EXPECT_EQ(nearest, i);
          }
        }
  }
}

// A colour camera's image (a tinted copy of the grey one) gives the grey image's corners:
// the tint changes the luma by a constant factor, which the detector's local threshold
// ignores.
TEST(TagDetector, ColourImagesAreDetectedLikeTheirGreyVersion) {
  const auto k = camera();
  TagDetector d(DetectorSettings{}, -1);
  const PlacedTag t = tagAt(5, 1.8, 20.0, 0.1, -0.05);
  const vpImage<unsigned char> grey = render({t}, k);
  vpImage<vpRGBa> colour(grey.getHeight(), grey.getWidth());
  for (unsigned i = 0; i < grey.getSize(); ++i) {
    const unsigned char g = grey.bitmap[i];
    colour.bitmap[i] =
        vpRGBa(g, static_cast<unsigned char>(0.9 * g), static_cast<unsigned char>(0.8 * g));
  }
  const Detection a = d.detect(grey), b = d.detect(colour);
  ASSERT_TRUE(a.found);
  ASSERT_TRUE(b.found);
  EXPECT_EQ(b.id, 5);
  EXPECT_LT(maxCornerError(b.pixels, expectedCorners(t, k)), 0.5);
  EXPECT_LT(maxCornerError(a.pixels, b.pixels), 0.1);
}

TEST(TagDetector, CornerOrderFollowsTheTagWhenItIsRotatedInTheImagePlane) {
  const auto k = camera();
  TagDetector d(fullFrameOnly(2.0), -1);
  const PlacedTag upright = tagAt(5, 1.2, 0.0);
  const PlacedTag turned = tagAt(5, 1.2, 0.0, 0.0, 0.0, 90.0);  // printed top now on the right
  const Detection a = d.detect(render({upright}, k));
  const Detection b = d.detect(render({turned}, k));
  ASSERT_TRUE(a.found && b.found);
  EXPECT_LT(maxCornerError(b.pixels, expectedCorners(turned, k)), 0.5);
  // Upright: corner 0 is the image's top-left. Turned +90 deg about the optical axis (tag x
  // -> image down): the printed top-left is now at the image's top-right, so the list
  // rotates: b[i] sits where a[(i + 1) % 4] was.
  EXPECT_LT(a.pixels[0].x(), k.u0);
  EXPECT_LT(a.pixels[0].y(), k.v0);
  EXPECT_GT(b.pixels[0].x(), k.u0);
  EXPECT_LT(b.pixels[0].y(), k.v0);
  for (int i = 0; i < 4; ++i) EXPECT_LT((b.pixels[i] - a.pixels[(i + 1) % 4]).norm(), 0.5) << i;
}

TEST(TagDetector, EveryFamilyIsDetectedAtItsQuadCorners) {
  const auto k = camera();
  for (const std::string& family : tagFamilies()) {
    SCOPED_TRACE(family);
    DetectorSettings s = fullFrameOnly(1.0);
    s.family = family;
    TagDetector d(s, 2);
    const PlacedTag t{tagBitmap(family, 2), Ry(15), {0.02, 0.01, 1.0}, kTagSize};
    const Detection det = d.detect(render({t}, k));
    ASSERT_TRUE(det.found);
    EXPECT_EQ(det.id, 2);
    EXPECT_LT(maxCornerError(det.pixels, expectedCorners(t, k)), 0.5);
  }
}

// ---------------------------------------------------------------------------------------
// Tag selection

TEST(TagDetector, TagIdSelectsThatTagAndMinusOneTheLargest) {
  const auto k = camera();
  // id 3 near (large) on the left, id 7 far (small) on the right; then the other way round.
  const PlacedTag near3 = tagAt(3, 1.2, 10.0, -0.3, 0.0);
  const PlacedTag far7 = tagAt(7, 2.5, -10.0, 0.6, 0.1);
  const PlacedTag far3 = tagAt(3, 2.5, 10.0, -0.6, 0.1);
  const PlacedTag near7 = tagAt(7, 1.2, -10.0, 0.3, 0.0);
  const auto img_a = render({near3, far7}, k);
  const auto img_b = render({far3, near7}, k);
  for (int id : {3, 7}) {
    TagDetector d(fullFrameOnly(2.0), id);
    const Detection a = d.detect(img_a);
    const Detection b = d.detect(img_b);
    ASSERT_TRUE(a.found && b.found);
    EXPECT_EQ(a.id, id);
    EXPECT_EQ(b.id, id);
    EXPECT_EQ(a.tags_seen, 2);
    EXPECT_LT(maxCornerError(a.pixels, expectedCorners(id == 3 ? near3 : far7, k)), 0.5);
    EXPECT_LT(maxCornerError(b.pixels, expectedCorners(id == 3 ? far3 : near7, k)), 0.5);
  }
  TagDetector largest(fullFrameOnly(2.0), -1);
  const Detection a = largest.detect(img_a);
  const Detection b = largest.detect(img_b);
  ASSERT_TRUE(a.found && b.found);
  EXPECT_EQ(a.id, 3);
  EXPECT_EQ(b.id, 7);
  EXPECT_LT(maxCornerError(b.pixels, expectedCorners(near7, k)), 0.5);
  // An id that is not in the image is not found, even though other tags are.
  TagDetector absent(fullFrameOnly(2.0), 11);
  const Detection c = absent.detect(img_a);
  EXPECT_FALSE(c.found);
  EXPECT_EQ(c.id, -1);
  EXPECT_EQ(c.source, Source::kNone);
  EXPECT_EQ(c.tags_seen, 2);
}

// ---------------------------------------------------------------------------------------
// Region of interest

/// Corners moved by (du, dv) px.
Corners shifted(const Corners& c, double du, double dv) {
  Corners out = c;
  for (auto& p : out) p += Eigen::Vector2d(du, dv);
  return out;
}

TEST(TagDetectorRoi, CorrectPredictionIsFoundInTheRoiWithTheFullFrameCorners) {
  const auto k = camera();
  for (double decimate : {1.0, 2.0}) {
    SCOPED_TRACE("decimate " + std::to_string(decimate));
    DetectorSettings s;
    s.quad_decimate = s.roi_decimate = decimate;
    TagDetector roi(s, 3);
    TagDetector full(fullFrameOnly(decimate), 3);
    for (const PlacedTag& t : {tagAt(3, 1.5, 20.0, 0.1, -0.05), tagAt(3, 3.0, -30.0, -0.2, 0.1)}) {
      const auto img = render({t}, k);
      // The previous frame's corners: a few px off, as a moving tag would be.
      const Corners predicted = shifted(expectedCorners(t, k), 3.0, -2.0);
      const Detection r = roi.detect(img, predicted);
      const Detection f = full.detect(img);
      ASSERT_TRUE(r.found && f.found);
      EXPECT_EQ(r.source, Source::kRoi);
      EXPECT_TRUE(r.roi_tried);
      EXPECT_EQ(r.id, 3);
      EXPECT_LT(maxCornerError(r.pixels, f.pixels), 0.05);
      EXPECT_LT(maxCornerError(r.pixels, expectedCorners(t, k)), 0.5);
    }
  }
}

TEST(TagDetectorRoi, DefaultSettingsRoiCornersMatchTheProjection) {
  const auto k = camera();
  TagDetector d(DetectorSettings{}, -1);  // full frame decimate 2, ROI decimate automatic
  const PlacedTag t = tagAt(0, 2.0, 30.0, -0.2, 0.15);
  const auto img = render({t}, k);
  const Detection r = d.detect(img, expectedCorners(t, k));
  ASSERT_TRUE(r.found);
  EXPECT_EQ(r.source, Source::kRoi);
  EXPECT_LT(maxCornerError(r.pixels, expectedCorners(t, k)), 0.5);
}

TEST(TagDetectorRoi, WrongPredictionFallsBackToTheFullFrame) {
  const auto k = camera();
  TagDetector d(DetectorSettings{}, 3);
  const PlacedTag t = tagAt(3, 2.0, 10.0, -0.35, -0.2);  // upper left of the image
  const auto img = render({t}, k);
  const Corners predicted = shifted(expectedCorners(t, k), 300.0, 200.0);  // lower right
  const Detection det = d.detect(img, predicted);
  ASSERT_TRUE(det.found);
  EXPECT_TRUE(det.roi_tried);
  EXPECT_EQ(det.source, Source::kFullFrame);
  EXPECT_LT(maxCornerError(det.pixels, expectedCorners(t, k)), 0.5);
}

TEST(TagDetectorRoi, RoiHoldingAnotherTagFallsBackToFindTheWantedOne) {
  const auto k = camera();
  TagDetector d(DetectorSettings{}, 7);
  const PlacedTag t3 = tagAt(3, 1.5, 0.0, -0.3, 0.0);
  const PlacedTag t7 = tagAt(7, 1.5, 0.0, 0.3, 0.0);
  const auto img = render({t3, t7}, k);
  const Detection det = d.detect(img, expectedCorners(t3, k));  // predicted on the wrong tag
  ASSERT_TRUE(det.found);
  EXPECT_TRUE(det.roi_tried);
  EXPECT_EQ(det.source, Source::kFullFrame);
  EXPECT_EQ(det.id, 7);
  EXPECT_LT(maxCornerError(det.pixels, expectedCorners(t7, k)), 0.5);
}

TEST(TagDetectorRoi, NoTagIsNotFoundWithOrWithoutPrediction) {
  const auto k = camera();
  TagDetector d(DetectorSettings{}, -1);
  const auto img = render({}, k);
  const Corners predicted = expectedCorners(tagAt(0, 1.5, 0.0), k);
  for (const auto& p : {std::optional<Corners>{}, std::optional<Corners>{predicted}}) {
    const Detection det = d.detect(img, p);
    EXPECT_FALSE(det.found);
    EXPECT_EQ(det.id, -1);
    EXPECT_EQ(det.source, Source::kNone);
    EXPECT_EQ(det.tags_seen, 0);
    EXPECT_EQ(det.roi_tried, p.has_value());
    EXPECT_EQ(maxCornerError(det.pixels, features::zeroCorners()), 0.0);
  }
  EXPECT_FALSE(d.detect(vpImage<unsigned char>()).found);  // empty image
}

TEST(TagDetectorRoi, NonFiniteAbsurdOrOutsidePredictionsGoToTheFullFrame) {
  const auto k = camera();
  TagDetector d(DetectorSettings{}, -1);
  const PlacedTag t = tagAt(1, 1.8, -15.0, 0.1, 0.05);
  const auto img = render({t}, k);
  const Corners good = expectedCorners(t, k);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<Corners> bad;
  Corners c = good;
  c[2].x() = nan;
  bad.push_back(c);
  c = good;
  c[1].y() = inf;
  bad.push_back(c);
  c = good;
  c[3] = Eigen::Vector2d(1e300, -1e300);  // absurd box, overlaps the image
  bad.push_back(c);
  bad.push_back(shifted(good, -2000.0, 0.0));  // entirely left of the image
  bad.push_back(shifted(good, 0.0, 1000.0));   // entirely below it
  for (size_t i = 0; i < bad.size(); ++i) {
    SCOPED_TRACE("prediction " + std::to_string(i));
    const Detection det = d.detect(img, bad[i]);
    ASSERT_TRUE(det.found);
    EXPECT_FALSE(det.roi_tried);
    EXPECT_EQ(det.source, Source::kFullFrame);
    EXPECT_LT(maxCornerError(det.pixels, good), 0.5);
  }
  // A prediction whose ROI would cover the whole image is the full frame.
  const Detection whole =
      d.detect(img, Corners{Eigen::Vector2d(0, 0), Eigen::Vector2d(639, 0),
                            Eigen::Vector2d(639, 479), Eigen::Vector2d(0, 479)});
  ASSERT_TRUE(whole.found);
  EXPECT_FALSE(whole.roi_tried);
  EXPECT_EQ(whole.source, Source::kFullFrame);
}

TEST(TagDetectorRoi, RoiTouchingTheBorderOfAnOddSizedImageKeepsItsOffset) {
  // 333 x 251 image, tags hugging each corner: the ROI is shifted to stay inside the image.
  const auto k = camera(333, 251);
  DetectorSettings s;
  s.roi_margin = 0.5;
  TagDetector d(s, -1);
  const double z = 2.0;  // 92 px tag, ROI 192 px: smaller than the image, must be shifted
  const double xe = (0.5 * k.width - 3.0) * z / k.px - 0.5 * kTagSize - 0.03;  // edge 0.03 m in
  const double ye = (0.5 * k.height - 3.0) * z / k.py - 0.5 * kTagSize - 0.03;
  for (const auto& xy : {Eigen::Vector2d(-xe, -ye), Eigen::Vector2d(xe, -ye),
                         Eigen::Vector2d(xe, ye), Eigen::Vector2d(-xe, ye)}) {
    SCOPED_TRACE("tag at " + std::to_string(xy.x()) + ", " + std::to_string(xy.y()));
    const PlacedTag t = tagAt(4, z, 0.0, xy.x(), xy.y());
    const Corners expected = expectedCorners(t, k);
    ASSERT_TRUE(features::insideImage(expected, k));
    const Detection det = d.detect(render({t}, k), shifted(expected, 1.5, -1.0));
    ASSERT_TRUE(det.found);
    EXPECT_EQ(det.source, Source::kRoi);
    EXPECT_LT(maxCornerError(det.pixels, expected), 0.5);
  }
  // A prediction half outside the image still gives an ROI.
  const PlacedTag t = tagAt(4, z, 0.0, xe, ye);
  const Detection det = d.detect(render({t}, k), shifted(expectedCorners(t, k), 40.0, 30.0));
  ASSERT_TRUE(det.found);
  EXPECT_TRUE(det.roi_tried);
  EXPECT_EQ(det.source, Source::kRoi);
}

TEST(TagDetector, DetectUsIsTheWallClockOfTheCall) {
  const auto k = camera();
  TagDetector d(DetectorSettings{}, -1);
  const PlacedTag t = tagAt(0, 1.5, 10.0);
  const auto img = render({t}, k);
  const auto t0 = std::chrono::steady_clock::now();
  const Detection det = d.detect(img);
  const double outer_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(det.found);
  EXPECT_GT(det.detect_us, 0.0);
  EXPECT_LE(det.detect_us, outer_us);
  std::cout << "full frame, decimate 2: " << det.detect_us << " us (one call, no assertion)\n";
}

}  // namespace
}  // namespace tcmpc::detection
