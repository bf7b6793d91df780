// The gate detector on a drawn gate: it shares only the ROI (roi.cpp) and the tag families
// with the tag detector, so this program links OpenCV's core and imgproc, not ViSP's
// detection or OpenCV's codecs (detection_test detects tags).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <random>

#include "tcmpc/detection/gate_detector.h"
#include "test_helpers.h"

namespace tcmpc::detection {
namespace {

using testing::camera;

using features::CameraIntrinsics;
using features::Corners;

double maxCornerError(const Corners& a, const Corners& b) {
  double e = 0.0;
  for (int i = 0; i < 4; ++i) e = std::max(e, (a[i] - b[i]).norm());
  return e;
}

// A gate with depth seen from in front of its centre shows each bar's inner face inside the
// opening, a few px wide and shaded near the bar's own grey (as a turned gate's faces are
// in the rendered course: front 101, inner faces 93, 118, 135, against a sky of 155). The
// opening is the front face's inner edge: all four corners on it within half a pixel, not
// on the inner faces' far edges 4 px inside (a detector that takes an inner face for the
// bar reports the opening 8 px small, or nothing when the bars' width then fails).
TEST(GateDetector, TheOpeningIsTheFrontEdgeNotTheInnerFacesOfNearlyTheBarsGrey) {
  const CameraIntrinsics k = camera();
  vpImage<unsigned char> img(480, 640, 155);
  const auto fill = [&](int u0, int u1, int v0, int v1, unsigned char grey) {
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) img[v][u] = grey;
  };
  // Opening edges at 199.5 and 440.5 (u), 119.5 and 360.5 (v): a square of 241 px about
  // (320, 240); bars 19 px (0.08 of the 1 m opening).
  fill(181, 459, 101, 119, 101);  // top bar
  fill(181, 459, 361, 379, 101);  // bottom bar
  fill(181, 199, 101, 379, 101);  // left post
  fill(441, 459, 101, 379, 101);  // right post
  fill(200, 203, 120, 360, 118);  // left post's inner face
  fill(437, 440, 120, 360, 93);   // right post's
  fill(200, 440, 120, 123, 93);   // the top bar's underside
  fill(200, 440, 357, 360, 135);  // the bottom bar's top face
  std::mt19937 rng(7u);
  std::normal_distribution<double> noise(0.0, 2.0);
  for (unsigned v = 0; v < img.getHeight(); ++v)
    for (unsigned u = 0; u < img.getWidth(); ++u)
      img[v][u] = static_cast<unsigned char>(std::clamp(img[v][u] + noise(rng), 0.0, 255.0));
  GateDetector gate(DetectorSettings{}, GateShape{1.0, 1.0, 0.08}, k);
  const Detection d = gate.detect(img);
  ASSERT_TRUE(d.found);
  const Corners truth{{Eigen::Vector2d(199.5, 119.5), Eigen::Vector2d(440.5, 119.5),
                       Eigen::Vector2d(440.5, 360.5), Eigen::Vector2d(199.5, 360.5)}};
  EXPECT_LE(maxCornerError(d.pixels, truth), 0.5);
}

}  // namespace
}  // namespace tcmpc::detection
