#include "tcmpc/detection/gate_detector.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <random>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "roi.h"

namespace tcmpc::detection {
namespace {

// Canny on the image blurred with this sigma (px): the sensor noise (2 grey levels) gives
// gradients below the low threshold, a bar against the ground (about 20 levels) above it.
constexpr double kBlurSigma = 1.0;
constexpr double kCannyLow = 20.0, kCannyHigh = 45.0;  // L2 gradient of the 3x3 Sobel
// The edges across a side are located on the image blurred with this smaller sigma (px): a
// gate with depth seen at 4-5 m shows a bar's inner face 1-2 px wide inside the front
// face's edge, and blurred with kBlurSigma the front edge (the bar against its own inner
// face, 10-20 grey levels) is a shoulder of the inner face's edge against the background,
// not a maximum of its own, so the edge found moves by the inner face's width wherever the
// background changes (sky, light or dark ground) and the support test fails.
constexpr double kEdgeSigma = 0.5;
constexpr double kMinSidePx = 20.0;                    // shortest edge of an opening, px
constexpr std::array<double, 3> kApproxEps{{0.02, 0.04, 0.06}};  // approxPolyDP / perimeter
// Shape: the homography's plane axes orthogonal and of equal scale within this fraction;
// the opening's vertical axis within acos(0.87) = 30 deg of the image's.
constexpr double kShapeTolerance = 0.12;
constexpr double kMinUpright = 0.87;
// Frame: the bars' grey (median of the samples) may differ from side to side by this
// much, and a sample from the median by kBandMad (median absolute deviation), grey levels.
constexpr double kBarSpread = 18.0;
constexpr double kBandMad = 8.0;
constexpr double kMinBarPx = 2.5;  // bars thinner than this in the image: not judged, none
// The inside must differ from the bars by this many levels along this fraction of the
// perimeter.
constexpr double kMinContrast = 10.0;
constexpr double kMinContrastFraction = 0.5;
// Edge fit: gradient maxima weaker than this (levels per px) are no edge; a fit needs
// this fraction of its samples within kInlierPx of the line.
constexpr double kMinGradient = 4.0;
constexpr double kBarMatch = 15.0;  // grey levels: "the bar" just outside an edge
// An edge at least this share of the strongest one: a bar's inner face a few px wide, of
// nearly the bar's grey (8-17 levels off, the faces are shaded by their direction) against
// the sky (60 levels), leaves the front edge a sixth of the inner face's far edge or less,
// and that front edge is the opening's.
constexpr double kOuterShare = 0.1;
// Support of the final edges: the gradient's maximum within kOnEdgePx of the line on this
// fraction of the samples in each half of each side.
constexpr double kOnEdgePx = 0.75;
constexpr double kMinSupport = 0.5;
constexpr int kParts = 4;
// The median offset of each quarter from the line: an edge a few px off fails, a bar's
// inner face of about a pixel, seen along one quarter and not along the next (what is behind
// it changes), does not.
constexpr double kPartOffsetPx = 0.8;
constexpr double kMinInlierFraction = 0.4;
constexpr double kInlierPx = 1.0;
// Bar width: a gradient maximum within kWidthTolerance of the bar's width (at least
// kWidthTolerancePx) of where the far edge should be, on this fraction of each side.
constexpr double kWidthTolerance = 0.15;
constexpr double kWidthTolerancePx = 1.0;
constexpr double kMinWidthFraction = 0.25;
// Sides that must pass: a gate of some depth seen from above shows its bottom bar's top
// face as part of the bar, so that bar looks wider than it is.
constexpr int kMinWidthSides = 3;
constexpr double kSameQuadPx = 4.0;  // two candidates with all corners this close: one

using Quad = std::array<cv::Point2d, 4>;

double bilinear(const cv::Mat& f, double x, double y) {
  const int ix = static_cast<int>(std::floor(x)), iy = static_cast<int>(std::floor(y));
  if (ix < 0 || iy < 0 || ix + 1 >= f.cols || iy + 1 >= f.rows) return std::nan("");
  const double ax = x - ix, ay = y - iy;
  const float* r0 = f.ptr<float>(iy);
  const float* r1 = f.ptr<float>(iy + 1);
  return (1 - ay) * ((1 - ax) * r0[ix] + ax * r0[ix + 1]) +
         ay * ((1 - ax) * r1[ix] + ax * r1[ix + 1]);
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(m), v.end());
  return v[m];
}

double quadArea(const Quad& q) {
  double a = 0.0;
  for (int i = 0; i < 4; ++i) a += q[i].x * q[(i + 1) % 4].y - q[(i + 1) % 4].x * q[i].y;
  return 0.5 * std::abs(a);
}

/// The four vertices in the tag's order: sorted by angle about their centroid (image y
/// down, so ascending angle is clockwise on screen), from the top-left one.
Quad ordered(const std::vector<cv::Point>& p) {
  cv::Point2d c(0, 0);
  for (const auto& q : p) c += cv::Point2d(q.x, q.y) * 0.25;
  Quad out;
  for (int i = 0; i < 4; ++i) out[i] = cv::Point2d(p[i].x, p[i].y);
  std::sort(out.begin(), out.end(), [&](const cv::Point2d& a, const cv::Point2d& b) {
    return std::atan2(a.y - c.y, a.x - c.x) < std::atan2(b.y - c.y, b.x - c.x);
  });
  return out;
}

/// The line (direction, point) through most of `pts` (within kOutlinePx): RANSAC over
/// point pairs with a fixed seed (the same image gives the same lines), then least squares
/// on the inliers. False with fewer than half the points on one line.
constexpr double kOutlinePx = 1.5;
constexpr double kMinOutlineFraction = 0.35;
bool robustLine(const std::vector<cv::Point2f>& pts, cv::Vec4d* line) {
  if (pts.size() < 6) return false;
  std::mt19937 rng(12345u);
  std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
  size_t best = 0;
  cv::Point2f bp, bd;
  for (int it = 0; it < 60; ++it) {
    const cv::Point2f p = pts[pick(rng)], q = pts[pick(rng)];
    const cv::Point2f d = q - p;
    const double n = cv::norm(d);
    if (n < 3.0) continue;
    const cv::Point2f u(static_cast<float>(d.x / n), static_cast<float>(d.y / n));
    size_t count = 0;
    for (const auto& r : pts) count += std::abs((r.x - p.x) * u.y - (r.y - p.y) * u.x) <= kOutlinePx;
    if (count > best) {
      best = count;
      bp = p;
      bd = u;
    }
  }
  if (best < 8 || static_cast<double>(best) < kMinOutlineFraction * pts.size()) return false;
  std::vector<cv::Point2f> in;
  for (const auto& r : pts)
    if (std::abs((r.x - bp.x) * bd.y - (r.y - bp.y) * bd.x) <= kOutlinePx) in.push_back(r);
  cv::Vec4f l;
  cv::fitLine(in, l, cv::DIST_L2, 0, 0.01, 0.01);
  *line = cv::Vec4d(l[0], l[1], l[2], l[3]);
  return true;
}

/// The crossing of two lines (direction, point); false when (nearly) parallel.
bool crossing(const cv::Vec4d& l0, const cv::Vec4d& l1, cv::Point2d* p) {
  const double det = l0[0] * (-l1[1]) - l0[1] * (-l1[0]);
  if (std::abs(det) < 1e-6) return false;
  const double rx = l1[2] - l0[2], ry = l1[3] - l0[3];
  const double t = (rx * (-l1[1]) - ry * (-l1[0])) / det;
  *p = cv::Point2d(l0[2] + t * l0[0], l0[3] + t * l0[1]);
  return true;
}

double segmentDistance(const cv::Point2d& p, const cv::Point2d& a, const cv::Point2d& b) {
  const cv::Point2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.dot(ab), 0.0, 1.0);
  return cv::norm(p - (a + ab * t));
}

/// The quadrilateral's sides refit to the outline's points nearest each (robustly: a bite
/// taken out of a corner by something of the bars' grey seen through the opening does not
/// move the line), its corners the crossings.
bool outlineQuad(const std::vector<cv::Point>& outline, Quad* q) {
  std::array<std::vector<cv::Point2f>, 4> side;
  double shortest = 1e9;
  for (int i = 0; i < 4; ++i) shortest = std::min(shortest, cv::norm((*q)[(i + 1) % 4] - (*q)[i]));
  for (const cv::Point& c : outline) {
    const cv::Point2d p(c.x, c.y);
    int best = -1;
    double best_d = 0.15 * shortest;
    for (int i = 0; i < 4; ++i) {
      const double d = segmentDistance(p, (*q)[i], (*q)[(i + 1) % 4]);
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    if (best >= 0) side[best].emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  std::array<cv::Vec4d, 4> lines;
  for (int i = 0; i < 4; ++i)
    if (!robustLine(side[i], &lines[i])) return false;
  Quad out;
  for (int i = 0; i < 4; ++i)
    if (!crossing(lines[(i + 3) % 4], lines[i], &out[i])) return false;
  *q = out;
  return true;
}

struct Candidate {
  Quad q;
  double area{0.0};
};

/// The plane of the opening (m, x right, y down, centre 0) to pixels.
struct PlaneMap {
  cv::Matx33d H;  // plane -> normalised image
  double px, py, u0, v0;
  cv::Point2d operator()(double X, double Y) const {
    const cv::Vec3d n = H * cv::Vec3d(X, Y, 1.0);
    return {px * n[0] / n[2] + u0, py * n[1] / n[2] + v0};
  }
};

}  // namespace

struct GateDetector::Impl {
  DetectorSettings settings;
  GateShape shape;
  features::CameraIntrinsics k;
  cv::Mat blurred8, blurred, edges;  // reused buffers
  cv::Mat grey32, sharp;             // the image as floats, and lightly blurred (kEdgeSigma)
  bool have_floats{false};           // blurred and sharp are of the image searched now

  void makeFloats(const cv::Mat& grey);

  std::vector<Candidate> search(const cv::Mat& grey, int du, int dv);
  bool refine(Quad* q) const;
  struct EdgeSearch {
    double reach{0.0};     // px either side of the edge searched
    double bar_grey{0.0};  // the bars' grey
    double probe{0.0};     // px outside an edge where the bar must be
  };
  bool fitEdge(const cv::Point2d& a, const cv::Point2d& b, const EdgeSearch& e,
               cv::Vec4d* line) const;
  std::optional<double> edgeAcross(const cv::Point2d& p, const cv::Point2d& n,
                                   const EdgeSearch& e, double step) const;
  double barGrey(const Quad& q, double bar_px) const;
  bool edgeSupport(const Quad& q) const;
  std::optional<PlaneMap> shapeTest(const Quad& q, int du, int dv) const;
  bool frameTest(const PlaneMap& m) const;
  bool widthTest(const PlaneMap& m) const;
};

GateDetector::GateDetector(const DetectorSettings& s, const GateShape& shape,
                           const features::CameraIntrinsics& intrinsics)
    : impl_(std::make_unique<Impl>()) {
  const auto errors = common::validate(s, "detection");
  if (!errors.empty()) throw std::invalid_argument(errors.front());
  if (!(shape.width > 0.0) || !(shape.height > 0.0) || !(shape.frame > 0.0))
    throw std::invalid_argument("gate detector: the opening and the bar width must be > 0");
  impl_->settings = s;
  impl_->shape = shape;
  impl_->k = intrinsics;
}

GateDetector::~GateDetector() = default;
GateDetector::GateDetector(GateDetector&&) noexcept = default;
GateDetector& GateDetector::operator=(GateDetector&&) noexcept = default;

/// Where the bar's edge crosses the line p + s n (n outward, s in [-reach, reach]), px:
/// the outermost local maximum of the gradient across it that has the bar's grey just
/// outside and is strong enough (kMinGradient, and kOuterShare of the strongest), to a
/// fraction of a pixel. The outermost: a gate with depth seen off axis shows the inner face
/// of a bar inside its front face's edge, and the front face's edge is the opening's.
std::optional<double> GateDetector::Impl::edgeAcross(const cv::Point2d& p, const cv::Point2d& n,
                                                     const EdgeSearch& e, double step) const {
  const auto grad = [&](double s) {
    const cv::Point2d c = p + n * s;
    return std::abs(bilinear(sharp, c.x + 0.5 * n.x, c.y + 0.5 * n.y) -
                    bilinear(sharp, c.x - 0.5 * n.x, c.y - 0.5 * n.y));
  };
  const auto barOutside = [&](double s) {
    const cv::Point2d o = p + n * (s + e.probe);
    return std::abs(bilinear(blurred, o.x, o.y) - e.bar_grey) <= kBarMatch;
  };
  const int steps = static_cast<int>(std::floor(e.reach / step + 1e-9));
  std::vector<double> g(static_cast<size_t>(2 * steps + 3));
  for (int k = -steps - 1; k <= steps + 1; ++k) g[static_cast<size_t>(k + steps + 1)] = grad(k * step);
  double strongest = 0.0;
  for (int k = -steps; k <= steps; ++k) {
    const double v = g[static_cast<size_t>(k + steps + 1)];
    if (std::isfinite(v) && barOutside(k * step)) strongest = std::max(strongest, v);
  }
  const double floor = std::max(kMinGradient, kOuterShare * strongest);
  for (int k = steps; k >= -steps; --k) {
    const size_t i = static_cast<size_t>(k + steps + 1);
    const double v = g[i];
    if (!std::isfinite(v) || v < floor || !(v >= g[i - 1]) || !(v >= g[i + 1]) ||
        !barOutside(k * step))
      continue;
    const double den = g[i - 1] - 2.0 * v + g[i + 1];
    double s = k * step;
    if (std::isfinite(den) && den < 0.0)
      s += step * std::clamp(0.5 * (g[i - 1] - g[i + 1]) / den, -0.5, 0.5);
    return s;
  }
  return std::nullopt;
}

/// Sub-pixel maxima of the gradient across the edge a -> b, `reach` px either side, fitted
/// as a line (point, direction). False when too few maxima lie on one line.
bool GateDetector::Impl::fitEdge(const cv::Point2d& a, const cv::Point2d& b,
                                 const EdgeSearch& e, cv::Vec4d* line) const {
  const cv::Point2d d = (b - a) / cv::norm(b - a);
  const cv::Point2d n(d.y, -d.x);  // outward for the clockwise (on screen) order
  const double len = cv::norm(b - a);
  const int samples = std::clamp(static_cast<int>(len / 3.0), 8, 60);
  std::vector<cv::Point2f> pts;
  for (int i = 0; i < samples; ++i) {
    const cv::Point2d p = a + (b - a) * (0.12 + 0.76 * i / (samples - 1));
    const std::optional<double> s = edgeAcross(p, n, e, 0.5);
    if (!s) continue;
    const cv::Point2d q = p + n * *s;
    pts.emplace_back(static_cast<float>(q.x), static_cast<float>(q.y));
  }
  if (pts.size() < static_cast<size_t>(kMinInlierFraction * samples)) return false;
  // The line through most maxima (others: an edge of something seen through the opening,
  // where the bar's own edge has no contrast), refit on those within kInlierPx.
  cv::Vec4d l;
  if (!robustLine(pts, &l)) return false;
  std::vector<cv::Point2f> in;
  for (const auto& p : pts) {
    const double r = (p.x - l[2]) * l[1] - (p.y - l[3]) * l[0];
    if (std::abs(r) <= kInlierPx) in.push_back(p);
  }
  if (in.size() < static_cast<size_t>(kMinInlierFraction * samples) || in.size() < 2) return false;
  cv::Vec4f lf;
  cv::fitLine(in, lf, cv::DIST_L2, 0, 0.01, 0.01);
  *line = cv::Vec4d(lf[0], lf[1], lf[2], lf[3]);
  return true;
}

/// The median grey half a bar's width outside the quadrilateral's edges.
double GateDetector::Impl::barGrey(const Quad& q, double bar_px) const {
  std::vector<double> v;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d a = q[i], b = q[(i + 1) % 4];
    const cv::Point2d d = (b - a) / cv::norm(b - a);
    const cv::Point2d n(d.y, -d.x);
    for (int j = 0; j < 12; ++j) {
      const cv::Point2d p = a + (b - a) * (0.1 + 0.8 * j / 11.0) + n * (0.5 * bar_px);
      const double g = bilinear(blurred, p.x, p.y);
      if (std::isfinite(g)) v.push_back(g);
    }
  }
  return median(v);
}

/// The final edges where the image has them: in each half of each side, enough samples
/// show the strongest gradient across the edge (the bar just outside) on the line. A line
/// fitted to a mix of the bar's edge and a nearby one (where the bar has no contrast with
/// what is behind it) leaves the edge along part of the side, and fails here.
bool GateDetector::Impl::edgeSupport(const Quad& q) const {
  double shortest = 1e9;
  for (int i = 0; i < 4; ++i) shortest = std::min(shortest, cv::norm(q[(i + 1) % 4] - q[i]));
  const double bar_px = shortest * shape.frame / std::max(shape.width, shape.height);
  EdgeSearch e;
  e.reach = 2.0;
  e.bar_grey = barGrey(q, bar_px);
  e.probe = std::clamp(0.4 * bar_px, 1.0, 2.5);
  constexpr int kHalf = 16;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d a = q[i], b = q[(i + 1) % 4];
    const cv::Point2d d = (b - a) / cv::norm(b - a);
    const cv::Point2d n(d.y, -d.x);
    std::array<int, 2> on{{0, 0}};
    std::array<std::vector<double>, kParts> offset;  // of the edge from the line, px
    for (int j = 0; j < 2 * kHalf; ++j) {
      const cv::Point2d p = a + (b - a) * (0.08 + 0.84 * j / (2 * kHalf - 1));
      const std::optional<double> s = edgeAcross(p, n, e, 0.25);
      on[j / kHalf] += s && std::abs(*s) <= kOnEdgePx;
      if (s) offset[j * kParts / (2 * kHalf)].push_back(*s);
    }
    if (on[0] < kMinSupport * kHalf || on[1] < kMinSupport * kHalf) return false;
    // Every quarter on the line: a line through the bar's edge along part of the side and
    // another edge (parallel, a few px off) along the rest leaves a quarter off it.
    for (const auto& o : offset)
      if (o.size() < 3 || std::abs(median(o)) > kPartOffsetPx) return false;
  }
  return true;
}

/// Each edge refit as a line (twice: the outline of the hole lies a pixel or two off the
/// edge), the corners the crossings of neighbouring lines.
bool GateDetector::Impl::refine(Quad* q) const {
  for (int pass = 0; pass < 2; ++pass) {
    std::array<cv::Vec4d, 4> lines;
    double shortest = 1e9;
    for (int i = 0; i < 4; ++i) shortest = std::min(shortest, cv::norm((*q)[(i + 1) % 4] - (*q)[i]));
    // Never reach the bar's far edge: it lies a bar's width away.
    const double bar_px = shortest * shape.frame / std::max(shape.width, shape.height);
    EdgeSearch e;
    e.reach = pass == 0 ? std::clamp(0.6 * bar_px, 1.5, 5.0) : 1.5;
    e.probe = std::clamp(0.4 * bar_px, 1.0, 2.5);
    e.bar_grey = barGrey(*q, bar_px);
    if (!std::isfinite(e.bar_grey)) return false;
    for (int i = 0; i < 4; ++i)
      if (!fitEdge((*q)[i], (*q)[(i + 1) % 4], e, &lines[i])) return false;
    Quad out;
    for (int i = 0; i < 4; ++i) {
      if (!crossing(lines[(i + 3) % 4], lines[i], &out[i])) return false;
      // The fit wandered off (to another edge).
      if (cv::norm(out[i] - (*q)[i]) > std::max(4.0, 0.08 * shortest)) return false;
    }
    *q = out;
  }
  return true;
}

/// Through the pinhole, a rectangle of the opening's aspect ratio, upright: the plane map.
std::optional<PlaneMap> GateDetector::Impl::shapeTest(const Quad& q, int du, int dv) const {
  const double hw = 0.5 * shape.width, hh = 0.5 * shape.height;
  const std::array<cv::Point2f, 4> plane{
      {{static_cast<float>(-hw), static_cast<float>(-hh)},
       {static_cast<float>(hw), static_cast<float>(-hh)},
       {static_cast<float>(hw), static_cast<float>(hh)},
       {static_cast<float>(-hw), static_cast<float>(hh)}}};
  std::array<cv::Point2f, 4> image;
  for (int i = 0; i < 4; ++i)
    image[i] = cv::Point2f(static_cast<float>((q[i].x + du - k.u0) / k.px),
                           static_cast<float>((q[i].y + dv - k.v0) / k.py));
  const cv::Mat Hm = cv::getPerspectiveTransform(plane.data(), image.data());
  cv::Matx33d H(Hm);
  if (H(2, 2) < 0) H = -H;  // the opening's centre in front of the camera
  const cv::Vec3d h1(H(0, 0), H(1, 0), H(2, 0)), h2(H(0, 1), H(1, 1), H(2, 1));
  const double n1 = cv::norm(h1), n2 = cv::norm(h2);
  if (!(n1 > 0.0) || !(n2 > 0.0)) return std::nullopt;
  const double ratio = n1 / n2, cosine = std::abs(h1.dot(h2)) / (n1 * n2);
  if (std::abs(ratio - 1.0) > kShapeTolerance || cosine > kShapeTolerance) return std::nullopt;
  if (h2[1] / n2 < kMinUpright) return std::nullopt;  // the plane's y (down) is the image's
  PlaneMap m{H, k.px, k.py, k.u0 - du, k.v0 - dv};
  return m;
}

/// The bars: a band `frame` wide around the opening, one grey all round, the inside apart
/// from it along most of the perimeter.
bool GateDetector::Impl::frameTest(const PlaneMap& m) const {
  const double hw = 0.5 * shape.width, hh = 0.5 * shape.height, f = shape.frame;
  const std::array<cv::Point2d, 4> corner{{{-hw, -hh}, {hw, -hh}, {hw, hh}, {-hw, hh}}};
  constexpr int kPerSide = 16;
  std::vector<double> all, side_medians;
  std::vector<std::pair<double, double>> pairs;  // (bar, inside) at the same place
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d a = corner[i], b = corner[(i + 1) % 4];
    const cv::Point2d d = (b - a) / cv::norm(b - a);
    const cv::Point2d n(d.y, -d.x);  // outward
    // The bar's width in the image here, px: samples need a pixel or more to either side.
    const double bar_px = cv::norm(m(a.x + 0.5 * (b.x - a.x), a.y + 0.5 * (b.y - a.y)) -
                                   m(a.x + 0.5 * (b.x - a.x) + f * n.x,
                                     a.y + 0.5 * (b.y - a.y) + f * n.y));
    if (bar_px < kMinBarPx) return false;
    std::vector<double> side;
    for (int j = 0; j < kPerSide; ++j) {
      const double t = 0.08 + 0.84 * j / (kPerSide - 1);
      const cv::Point2d p = a + (b - a) * t;
      for (double depth : {0.35, 0.65}) {
        const cv::Point2d bar = m(p.x + depth * f * n.x, p.y + depth * f * n.y);
        const double v = bilinear(blurred, bar.x, bar.y);
        if (!std::isfinite(v)) return false;  // the bars run out of the image searched
        side.push_back(v);
        all.push_back(v);
      }
      const cv::Point2d in = m(p.x - 0.6 * f * n.x, p.y - 0.6 * f * n.y);
      const double vi = bilinear(blurred, in.x, in.y);
      if (!std::isfinite(vi)) return false;
      pairs.emplace_back(side.back(), vi);
    }
    side_medians.push_back(median(side));
  }
  const double bars = median(all);
  for (double s : side_medians)
    if (std::abs(s - bars) > kBarSpread) return false;
  std::vector<double> dev;
  for (double v : all) dev.push_back(std::abs(v - bars));
  if (median(dev) > kBandMad) return false;
  int apart = 0;
  for (const auto& p : pairs) apart += std::abs(p.second - bars) >= kMinContrast;
  return apart >= kMinContrastFraction * static_cast<double>(pairs.size());
}

/// The bars' far edges where a bar's width puts them: along three sides or more, a
/// gradient maximum on the far edge in enough places. A region of the bars' grey
/// touching them from inside makes a bar look wider and the opening smaller: it fails here.
bool GateDetector::Impl::widthTest(const PlaneMap& m) const {
  const double hw = 0.5 * shape.width, hh = 0.5 * shape.height, f = shape.frame;
  const std::array<cv::Point2d, 4> corner{{{-hw, -hh}, {hw, -hh}, {hw, hh}, {-hw, hh}}};
  constexpr int kPerSide = 16;
  int sides_on = 0;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d a = corner[i], b = corner[(i + 1) % 4];
    const cv::Point2d d = (b - a) / cv::norm(b - a);
    const cv::Point2d n(d.y, -d.x);
    std::array<int, 2> on_edge{{0, 0}};  // in each half of the side
    for (int j = 0; j < kPerSide; ++j) {
      const cv::Point2d p = a + (b - a) * (0.08 + 0.84 * j / (kPerSide - 1));
      const cv::Point2d in = m(p.x, p.y), out = m(p.x + f * n.x, p.y + f * n.y);
      const double bar_px = cv::norm(out - in);
      const cv::Point2d dir = (out - in) / bar_px;
      // An edge where the far edge should be: a local maximum of the gradient, strong
      // enough, within the tolerance (a stronger edge nearby, such as a window's frame
      // next to a post, does not hide it).
      const double tol = std::max(kWidthTolerancePx, kWidthTolerance * bar_px);
      const auto grad = [&](double s) {
        const cv::Point2d q = out + dir * s;
        return std::abs(bilinear(blurred, q.x + 0.5 * dir.x, q.y + 0.5 * dir.y) -
                        bilinear(blurred, q.x - 0.5 * dir.x, q.y - 0.5 * dir.y));
      };
      double best = 0.0, best_s = 0.0;
      for (double s = -tol; s <= tol + 1e-9; s += 0.25) {
        const double g = grad(s);
        if (std::isfinite(g) && g > best) {
          best = g;
          best_s = s;
        }
      }
      on_edge[2 * j / kPerSide] +=
          best >= 1.5 * kMinGradient && best >= grad(best_s - 0.5) && best >= grad(best_s + 0.5);
    }
    sides_on += on_edge[0] + on_edge[1] >= kMinWidthFraction * kPerSide;
  }
  return sides_on >= kMinWidthSides;
}

/// The float images the edge fits and tests sample (blurred, sharp), made only for an image
/// with a candidate that gets that far: in a frame without the gate (the traverse past it,
/// a room without one) most searches end at the outlines, and these were a fifth of them.
void GateDetector::Impl::makeFloats(const cv::Mat& grey) {
  if (have_floats) return;
  blurred8.convertTo(blurred, CV_32F);
  grey.convertTo(grey32, CV_32F);
  cv::GaussianBlur(grey32, sharp, cv::Size(0, 0), kEdgeSigma);
  have_floats = true;
}

std::vector<Candidate> GateDetector::Impl::search(const cv::Mat& grey, int du, int dv) {
  cv::GaussianBlur(grey, blurred8, cv::Size(5, 5), kBlurSigma);
  have_floats = false;
  cv::Canny(blurred8, edges, kCannyLow, kCannyHigh, 3, true);
  cv::dilate(edges, edges, cv::Mat());
  cv::bitwise_not(edges, edges);  // the edge-free regions
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;
  cv::findContours(edges, contours, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
  std::vector<Candidate> found;
  for (size_t i = 0; i < contours.size(); ++i) {
    if (hierarchy[i][3] < 0) continue;  // not a hole
    const double perimeter = cv::arcLength(contours[i], true);
    if (perimeter < 4.0 * kMinSidePx) continue;
    // The hull: a region of the bars' grey touching them from inside (seen through the
    // opening) bites into the hole; the line fits below see past the bite.
    std::vector<cv::Point> hull, poly;
    cv::convexHull(contours[i], hull);
    for (const double eps : kApproxEps) {
      cv::approxPolyDP(hull, poly, eps * perimeter, true);
      if (poly.size() <= 4) break;
    }
    if (poly.size() != 4 || !cv::isContourConvex(poly)) continue;
    Quad q = ordered(poly);
    bool short_side = false;
    for (int j = 0; j < 4; ++j) short_side |= cv::norm(q[(j + 1) % 4] - q[j]) < kMinSidePx;
    if (short_side) continue;
    if (!outlineQuad(contours[i], &q)) continue;
    makeFloats(grey);
    if (!refine(&q)) continue;
    const std::optional<PlaneMap> m = shapeTest(q, du, dv);
    if (!m || !frameTest(*m) || !edgeSupport(q) || !widthTest(*m)) continue;
    bool duplicate = false;
    for (const Candidate& c : found) {
      double far = 0.0;
      for (int j = 0; j < 4; ++j) far = std::max(far, cv::norm(c.q[j] - q[j]));
      duplicate |= far < kSameQuadPx;
    }
    if (!duplicate) found.push_back({q, quadArea(q)});
  }
  return found;
}

namespace {

bool inside(const Quad& q, const cv::Point2d& p) {
  std::vector<cv::Point2f> poly;
  for (const auto& c : q) poly.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
  return cv::pointPolygonTest(poly, cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y)),
                              false) >= 0;
}

/// The largest candidate; unsure (nothing) when another lies outside it.
std::optional<Quad> choose(std::vector<Candidate> c, bool* unsure) {
  if (c.empty()) return std::nullopt;
  std::sort(c.begin(), c.end(), [](const auto& a, const auto& b) { return a.area > b.area; });
  for (size_t i = 1; i < c.size(); ++i) {
    cv::Point2d centre(0, 0);
    for (const auto& p : c[i].q) centre += p * 0.25;
    if (!inside(c[0].q, centre)) {
      *unsure = true;
      return std::nullopt;
    }
  }
  return c[0].q;
}

}  // namespace

Detection GateDetector::detect(const vpImage<unsigned char>& image,
                               const std::optional<features::Corners>& predicted) {
  const auto t0 = std::chrono::steady_clock::now();
  Detection out;
  const int W = static_cast<int>(image.getWidth()), H = static_cast<int>(image.getHeight());
  const auto finish = [&]() {
    out.detect_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    return out;
  };
  if (W < 8 || H < 8) return finish();
  const cv::Mat full(H, W, CV_8U, const_cast<unsigned char*>(image.bitmap));
  const auto attempt = [&](const cv::Rect& r, Source source) {
    const std::vector<Candidate> c = impl_->search(full(r), r.x, r.y);
    out.tags_seen = static_cast<int>(c.size());
    bool unsure = false;
    const std::optional<Quad> q = choose(c, &unsure);
    out.unsure = unsure;
    if (!q) return false;
    out.found = true;
    out.id = 0;
    out.source = source;
    for (int i = 0; i < 4; ++i) out.pixels[i] = Eigen::Vector2d((*q)[i].x + r.x, (*q)[i].y + r.y);
    return true;
  };
  if (const auto roi = internal::roiFor(impl_->settings, predicted, W, H)) {
    out.roi_tried = true;
    if (attempt(cv::Rect(roi->u0, roi->v0, roi->width, roi->height), Source::kRoi))
      return finish();
  }
  attempt(cv::Rect(0, 0, W, H), Source::kFullFrame);
  return finish();
}

}  // namespace tcmpc::detection
