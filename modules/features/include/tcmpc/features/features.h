// Image-moment visual features of a planar target (paper Sec. 2.1, docs/paper.md).
//
// q = (x_n, y_n, a_n, theta):
//   a_n = Z* sqrt(a*/a)            normalised area (a = m00 of the dense corner polygon), m
//   x_n = a_n x_g, y_n = a_n y_g   normalised centroid, m
//   theta                          forward camera: signed atan(1/rho) of the vanishing point
//                                  of the tag's horizontal edges (yaw misalignment, rad);
//                                  downward camera: in-plane orientation of the tag, rad.
//
// theta, forward mount. v = (p0 x p1) x (p3 x p2) (homogeneous vanishing point of edges
// 0-1 and 3-2 = direction D of the tag's x axis in the camera, up to scale), its sign
// chosen so that (v_x, v_y) points along the edges 0->1:
//   theta = atan2(v_z, |(v_x, v_y)|) = asin(D_z / |D|),  alpha = atan2(v_y, v_x).
// |theta| is ViSP's vpFeatureVanishingPoint atan(1/rho); unlike it theta is signed and
// smooth through 0 (parallel edges, v_z = 0). For a level camera in front of a vertical
// tag theta is the body's yaw relative to facing the tag squarely, positive when yawed
// right (FRD), and d theta/dt = +w_z(body). Row: [0, 0, 0, -sin alpha, cos alpha, 0]
// (a vanishing point is translation invariant; D' = D x w).
// theta, downward mount: atan2(d_y, d_x) with d = (p1 - p0) + (p2 - p3), in (-pi, pi].
// Row (c, s = cos, sin theta; x, y = x_g, y_g; k = A c + B s):
//   [s k, -c k, k (y c - x s), y s c - x s^2, -y c^2 + x s c, -1],
// exact when the tag's image is a parallelogram (plane parallel to the image), first
// order in the tag's angular size otherwise; d theta/dt = -w_z(body) as in the paper.
// x_n, y_n, a_n rows: ViSP's dense vpFeatureMomentAreaNormalized and, through the chain
// rule x_n = a_n x_g, vpFeatureMomentGravityCenter (ViSP 3.5's
// vpFeatureMomentGravityCenterNormalized has a wrong dense d x_n/d v_x entry, -A x_n
// instead of -A x_n / 2; see features.cpp).
//
// Pure maths: no I/O, no clock, no globals. Uses ViSP core/visual_features only.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/geometry.h"
#include "tcmpc/common/params.h"

namespace tcmpc::features {

/// Four tag corners, (x, y) per corner, in pixels or normalised coordinates depending on
/// context. Tag order: 0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left, as seen
/// from the front with the tag upright (tag frame: x right, y down, z into the tag, corner
/// i at (-s/2,-s/2), (s/2,-s/2), (s/2,s/2), (-s/2,s/2)). Edges 0-1 and 3-2 are the
/// "horizontal" edges.
using Corners = std::array<Eigen::Vector2d, 4>;

/// Four corners at (0, 0). Eigen does not initialise its matrices, so `Corners c{}` holds
/// garbage: every default member uses this instead.
inline Corners zeroCorners() {
  return {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(),
          Eigen::Vector2d::Zero()};
}

/// Lens distortion of the detected corners (config `camera.distortion`), the alternative
/// to ViSP's kdu for calibrations from elsewhere: plumb_bob is OpenCV's and ROS's
/// radial-tangential model (k1, k2, p1, p2, k3; EuRoC's "radial-tangential"); equidistant
/// the Kannala-Brandt fisheye model of OpenCV's fisheye module (k1..k4; ROS "equidistant",
/// Kalibr "equidistant", MRPT "kannala_brandt").
enum class LensModel { kNone, kPlumbBob, kEquidistant };

/// Pinhole intrinsics (ViSP vpCameraParameters): u = u0 + px x, v = v0 + py y, and, when
/// kdu != 0, ViSP's radial distortion of the "perspective projection with distortion"
/// model, pixel to normalised: x = (u - u0) (1 + kdu r^2) / px with
/// r^2 = ((u - u0) / px)^2 + ((v - v0) / py)^2 (vpPixelMeterConversion). The corners are
/// corrected, not the image. (The rendered simulator camera draws no distortion: keep kdu
/// 0 there.)
struct CameraIntrinsics {
  double px{615.0};  // px, [10, 1e5]
  double py{615.0};  // px, [10, 1e5]
  double u0{320.0};  // px
  double v0{240.0};  // px
  int width{640};    // px, > 0
  int height{480};   // px, > 0
  double kdu{0.0};   // radial distortion, distorted to undistorted, [-10, 10] (0: none)
  /// Distortion model of the corners when not none (kdu is then not used): undistorted
  /// normalised x maps to distorted xd by the model's formula (OpenCV's), and the detected
  /// corners are undistorted by inverting it (Newton, to 1e-14).
  LensModel distortion{LensModel::kNone};
  double k1{0.0}, k2{0.0}, k3{0.0}, k4{0.0};  // radial coefficients (plumb_bob: k1 k2 k3)
  double p1{0.0}, p2{0.0};                    // tangential coefficients (plumb_bob)

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"px", "px", Rule::range(10, 100000)}, s.px);  // a focal length of 10 px is no camera
    v({"py", "px", Rule::range(10, 100000)}, s.py);
    v({"u0", "px", Rule::any()}, s.u0);
    v({"v0", "px", Rule::any()}, s.v0);
    v({"width", "px", Rule::range(1, 100000)}, s.width);
    v({"height", "px", Rule::range(1, 100000)}, s.height);
    v({"kdu", "", Rule::range(-10, 10)}, s.kdu);
    v({"distortion", "", Rule::any()}, s.distortion);
    v({"k1", "", Rule::range(-100, 100)}, s.k1);
    v({"k2", "", Rule::range(-100, 100)}, s.k2);
    v({"k3", "", Rule::range(-100, 100)}, s.k3);
    v({"k4", "", Rule::range(-100, 100)}, s.k4);
    v({"p1", "", Rule::range(-1, 1)}, s.p1);
    v({"p2", "", Rule::range(-1, 1)}, s.p2);
  }
};

/// Pixels to normalised coordinates, the distortion (kdu, or the lens model) corrected.
Corners toNormalized(const Corners& pixels, const CameraIntrinsics& k);
/// The lens model's distortion of an undistorted normalised point (identity for none).
Eigen::Vector2d distortNormalized(const Eigen::Vector2d& x, const CameraIntrinsics& k);
/// Its inverse: the undistorted point whose distortion is xd (Newton from xd).
Eigen::Vector2d undistortNormalized(const Eigen::Vector2d& xd, const CameraIntrinsics& k);
/// Normalised coordinates to pixels, the distortion applied (the inverse of toNormalized,
/// by fixed-point iteration when kdu != 0: to 1e-12 px for the distortion of real lenses).
Corners toPixels(const Corners& normalized, const CameraIntrinsics& k);
/// True when every corner lies inside the image (0 <= u < width, 0 <= v < height).
bool insideImage(const Corners& pixels, const CameraIntrinsics& k);

/// Camera mount on the body (config `camera.mount`).
enum class MountKind { kForward, kDownward };
/// Interaction-matrix model (config `features.model`): ViSP's moment features, or the
/// paper's printed eq. 10 in our sign convention.
enum class ModelKind { kVisp, kPaper };
/// Which tag plane L_s is built on (config `features.plane`): the plane estimated from the
/// four corners of the square tag of known side, or always the plane parallel to the image
/// at depth a_n (the first build's runtime model).
enum class PlaneKind { kEstimated, kParallel };
/// The plane an interaction matrix was built on (steps.csv column `plane`): none (no L this
/// frame), the tag's estimated plane, or the parallel-plane fallback Z = a_n.
enum class PlaneSource { kNone, kTag, kParallel };
/// Outcome of the tag-plane estimate (estimateTagPlane); anything but kOk means the
/// parallel-plane fallback. See estimateTagPlane for the criteria.
enum class PlaneCheck {
  kOk,
  kDisabled,      ///< features.plane = parallel
  kNonFinite,     ///< non-finite corners, homography or plane
  kTooSmall,      ///< the tag's image is smaller than the minimum side (small or far tag)
  kDegenerate,    ///< non-convex or near-degenerate quadrilateral, singular homography
  kNotASquare,    ///< the homography is not that of a square seen by a pinhole camera
  kBehindCamera,  ///< a corner of the reconstructed tag is at or behind the camera
};

}  // namespace tcmpc::features

namespace tcmpc::common {
template <>
struct EnumTable<features::LensModel> {
  static constexpr std::array<EnumEntry<features::LensModel>, 3> entries{
      {{features::LensModel::kNone, "none"},
       {features::LensModel::kPlumbBob, "plumb_bob"},
       {features::LensModel::kEquidistant, "equidistant"}}};
};
template <>
struct EnumTable<features::MountKind> {
  static constexpr std::array<EnumEntry<features::MountKind>, 2> entries{
      {{features::MountKind::kForward, "forward"}, {features::MountKind::kDownward, "downward"}}};
};
template <>
struct EnumTable<features::ModelKind> {
  static constexpr std::array<EnumEntry<features::ModelKind>, 2> entries{
      {{features::ModelKind::kVisp, "visp"}, {features::ModelKind::kPaper, "paper"}}};
};
template <>
struct EnumTable<features::PlaneKind> {
  static constexpr std::array<EnumEntry<features::PlaneKind>, 2> entries{
      {{features::PlaneKind::kEstimated, "estimated"},
       {features::PlaneKind::kParallel, "parallel"}}};
};
template <>
struct EnumTable<features::PlaneSource> {
  // The texts of the plane column of steps.csv (empty: no interaction matrix this frame).
  static constexpr std::array<EnumEntry<features::PlaneSource>, 3> entries{
      {{features::PlaneSource::kNone, ""},
       {features::PlaneSource::kTag, "tag"},
       {features::PlaneSource::kParallel, "parallel"}}};
};
template <>
struct EnumTable<features::PlaneCheck> {
  using C = features::PlaneCheck;
  static constexpr std::array<EnumEntry<C>, 7> entries{{{C::kOk, "ok"},
                                                        {C::kDisabled, "disabled"},
                                                        {C::kNonFinite, "non-finite"},
                                                        {C::kTooSmall, "too small"},
                                                        {C::kDegenerate, "degenerate"},
                                                        {C::kNotASquare, "not a square"},
                                                        {C::kBehindCamera, "behind camera"}}};
};
}  // namespace tcmpc::common

namespace tcmpc::features {

/// Rigid camera mount on the body (FRD). Forward: camera z = body x, x = body y,
/// y = body z. Downward: camera z = body z, x = body y, y = -body x (image top = forward).
struct CameraMount {
  MountKind kind{MountKind::kForward};
  Eigen::Matrix3d b_R_c{Eigen::Matrix3d::Identity()};  // camera axes in body frame
  Eigen::Vector3d b_t_c{Eigen::Vector3d::Zero()};      // camera origin in body frame, m
};

/// Builds the mount from its kind and offset (camera origin in the body frame, m).
CameraMount makeMount(MountKind kind, const Eigen::Vector3d& offset_m);

/// cVe (6x6): maps the body twist (v; w) to the camera twist (ViSP convention):
/// twistTransform(c_R_b, c_t_b) with c_R_b = b_R_c', c_t_b = -c_R_b b_t_c.
common::Matrix6d cameraFromBodyTwist(const CameraMount& mount);

/// cVe of the levelled virtual camera (FeatureSettings::virtual_camera): the body inputs
/// act in the level body frame (same yaw, roll = pitch = 0), whose origin is the body's,
/// and the virtual camera sits at the real camera's centre, L_R_b b_t_c from it with
/// L_R_b = Ry(pitch) Rx(roll), with the mount's axes. roll, pitch in rad. Zero tilt gives
/// cameraFromBodyTwist(mount).
common::Matrix6d levelCameraFromBodyTwist(const CameraMount& mount, double roll, double pitch);

/// Plane of the target in camera coordinates: 1/Z = A x + B y + C (x, y normalised).
struct Plane {
  double A{0.0};  // 1/m
  double B{0.0};  // 1/m
  double C{1.0};  // 1/m, > 0 in front of the camera
};

/// A tag plane with where it came from (FeatureModel::plane).
struct PlaneEstimate {
  Plane plane{};
  PlaneSource source{PlaneSource::kNone};
  PlaneCheck check{PlaneCheck::kOk};  // why the estimate was not used when source = kParallel
};

/// Thresholds of the tag-plane estimate (estimateTagPlane).
struct PlaneLimits {
  /// Minimum apparent side sqrt(|m00|) of the corner polygon, normalised units (= px /
  /// focal length). The tilt is read from perspective distortion, which shrinks with the
  /// tag's angular size while pixel noise does not: a small (or far) tag gives no usable
  /// plane.
  double min_side{0.0};
  /// Each of the four triangles of three corners must cover at least this fraction of the
  /// quadrilateral (a square seen head-on: 0.5; three collinear corners: 0).
  double min_triangle_ratio{0.1};
  /// The homography's first two columns must be those of a rotation times a scale:
  /// |cos angle(h1, h2)| and | |h1| - |h2| | / max(|h1|, |h2|) at most this.
  double max_square_defect{0.2};
};

/// The plane 1/Z = A x + B y + C of a square tag of side `tag_size_m` from its four
/// corners, normalised and in tag order (either winding), in the frame of the camera those
/// coordinates belong to (the levelled virtual camera when the corners were levelled).
/// Method: the exact 4-point homography H ~ [r1 r2 t] from the tag plane (metric, centre
/// at the origin) to the image (DLT with h33 = 1, on corners scaled to +-1), then
/// n = h1 x h2 / |h1 x h2|, t = h3 / lambda with lambda = sqrt(|h1| |h2|) signed so that
/// t_z > 0, and (A, B, C) = n / (n . t) (the plane n . P = n . t, P = Z (x, y, 1)).
/// Independent of which corner is labelled first (a symmetry of the square maps h1, h2
/// into their span and keeps h3). Returns check = kOk and the plane, or the first failed
/// criterion, in this order: non-finite corners; apparent side sqrt(|m00|) < min_side
/// (kTooSmall); a triangle of three corners below min_triangle_ratio of the polygon, or a
/// non-convex polygon, or a singular 8x8 system (kDegenerate); a square defect above
/// max_square_defect (kNotASquare: the corners are inconsistent with a square, e.g. noise
/// on a small tag); t_z <= 0 or 1/Z <= 0 at a corner (kBehindCamera); non-finite result.
/// Never throws; the plane is the default {0, 0, 1} unless check = kOk.
PlaneEstimate estimateTagPlane(const Corners& normalized, double tag_size_m,
                               const PlaneLimits& limits);

/// Second-order shape of the corner polygon, kept with a measurement so that the
/// interaction matrix can be evaluated again at a predicted q while coasting.
struct Shape {
  double n20{0.0};  // mu20 / a, normalised centred moment, dimensionless
  double n02{0.0};
  double n11{0.0};
};

/// One feature measurement from four corners.
struct Measurement {
  Eigen::Vector4d q{Eigen::Vector4d::Zero()};  // [x_n, y_n, a_n, theta] (m, m, m, rad)
  Shape shape{};
  double area{0.0};  // a = |m00| of the normalised polygon, dimensionless
  /// Forward mount only: polar angle alpha of the oriented vanishing point of the
  /// horizontal edges (atan2(v_y, v_x), see measure()), rad. It fixes the theta row of
  /// L_s; 0 for a level camera in front of a vertical tag. Unused for the downward mount.
  double vp_alpha{0.0};
};

/// Why an interaction matrix could not be formed (a value, not an exception: a
/// prediction can drift there inside the loop).
enum class InteractionStatus {
  kOk,
  kNoDepth,    ///< a_n <= 0 or non-finite q, or the plane is behind the camera
  kNonFinite,  ///< the matrix came out non-finite (degenerate moments)
};

/// L_u with its status; L_u is zero unless status is kOk.
struct Interaction {
  InteractionStatus status{InteractionStatus::kOk};
  Eigen::Matrix4d L_u{Eigen::Matrix4d::Zero()};
  bool ok() const { return status == InteractionStatus::kOk; }
};

/// Desired features q*, from the desired camera-to-tag geometry.
struct Desired {
  Eigen::Vector4d q_star{Eigen::Vector4d::Zero()};
  double z_star{1.0};              // desired depth of the tag centre, m
  double a_star{0.0};              // desired polygon area (normalised), dimensionless
  double tag_size{0.0};            // side of the tag, m (for the plane estimate)
  Corners corners{zeroCorners()};  // desired corners, normalised
};

/// Settings of the feature stage (config section `features`).
struct FeatureSettings {
  ModelKind model{ModelKind::kVisp};       // visp: L_s from ViSP features, paper: printed eq. 10
  bool virtual_camera{true};               // de-rotate corners by roll and pitch before computing q
  PlaneKind plane{PlaneKind::kEstimated};  // tag plane of L_s: estimated from the corners,
                                           // or parallel to the image at Z = a_n
  double plane_min_side_px{30.0};          // px, >= 0: smaller tag images use the parallel plane

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"model", "", Rule::any()}, s.model);
    v({"virtual_camera", "", Rule::any()}, s.virtual_camera);
    v({"plane", "", Rule::any()}, s.plane);
    v({"plane_min_side_px", "px", Rule::ge(0)}, s.plane_min_side_px);
  }
};

/// Projects a square tag of side `tag_size_m` whose centre sits at c_t_tag with
/// orientation c_R_tag (tag frame as documented for Corners) into normalised coordinates.
/// @throws std::invalid_argument if a corner is at or behind the camera (Z <= 0).
Corners projectTag(const Eigen::Matrix3d& c_R_tag, const Eigen::Vector3d& c_t_tag,
                   double tag_size_m);

/// The tag plane in camera coordinates for that pose (1/Z = A x + B y + C).
Plane planeOfTag(const Eigen::Matrix3d& c_R_tag, const Eigen::Vector3d& c_t_tag);

/// Re-projects normalised corners seen by the real (tilted) camera into the level
/// virtual camera: the camera the body would carry with zero roll and pitch and the same
/// yaw. roll, pitch in rad (FRD body w.r.t. the level frame, Z-Y-X Euler). Pure rotation
/// homography about the camera centre, x_v ~ b_R_c' Ry(pitch) Rx(roll) b_R_c [x; 1]; a
/// corner that falls behind the virtual camera becomes NaN (measure() rejects it).
Corners levelCorners(const Corners& normalized, double roll, double pitch,
                     const CameraMount& mount);

/// The tag's corners as point features, for the MPC's corner visibility rows
/// (control.mpc.state_set = corners, docs/control.md). Eight rows: corner i's x then y.
struct CornerInteraction {
  Eigen::Matrix<double, 8, 1> p{Eigen::Matrix<double, 8, 1>::Zero()};  // normalised, (x0, y0, ..)
  /// d p / dt = L_u u for the body inputs u = (vx, vy, vz, wz): each corner's point
  /// interaction matrix at its own depth on the plane, through the camera's twist map.
  Eigen::Matrix<double, 8, 4> L_u{Eigen::Matrix<double, 8, 4>::Zero()};
  /// d (corners seen by the real camera) / d (roll, pitch) at zero tilt, rad: where a tilt
  /// of the body moves each level-camera corner in the real, tilted image (first order).
  Eigen::Matrix<double, 8, 2> tilt{Eigen::Matrix<double, 8, 2>::Zero()};
};

/// Corner i of `level` (normalised, in the camera the plane is given in) as a point
/// feature: L_p(x, y, Z) = [-1/Z, 0, x/Z, xy, -(1 + x^2), y; 0, -1/Z, y/Z, 1 + y^2, -xy, -x]
/// with 1/Z = A x + B y + C, times cVe (levelCameraFromBodyTwist for the virtual camera's
/// tilt roll, pitch; cameraFromBodyTwist at zero tilt) and the multirotor's 6 x 4 input
/// map. The tilt rows: the real camera is the level one turned by the rotation vector
/// delta = c_R_b (roll, pitch, 0) (levelCorners to first order), which moves a point by
/// the rotational columns of L_p times delta. std::nullopt if a corner is non-finite or
/// at or behind the camera on the plane (1/Z <= 0).
std::optional<CornerInteraction> cornerInteraction(const Corners& level, const Plane& plane,
                                                   const CameraMount& mount, double roll = 0.0,
                                                   double pitch = 0.0);

/// Computes q and the interaction matrices. Constructed once per run.
class FeatureModel {
 public:
  /// @param desired from makeDesired(). @throws std::invalid_argument on bad settings.
  FeatureModel(const FeatureSettings& settings, const CameraMount& mount, const Desired& desired);

  /// Desired q* for a desired tag pose in the camera (centre at c_t_tag, depth Z* = z):
  /// a* = area of the projected desired corners, q* = measure() of them (a_n* = Z*).
  /// @throws std::invalid_argument if the tag is behind the camera or degenerate.
  static Desired makeDesired(const Eigen::Matrix3d& c_R_tag, const Eigen::Vector3d& c_t_tag,
                             double tag_size_m, MountKind mount);

  /// q from four normalised corners (either winding). std::nullopt if the polygon is
  /// degenerate (area ~ 0) or any value is non-finite. Tag order winds clockwise on
  /// screen (m00 > 0); a counter-clockwise list (AprilTag's winding) is taken as the tag
  /// order listed backwards (input i = corner 3 - i) and reversed, so both give the same q.
  std::optional<Measurement> measure(const Corners& normalized) const;

  /// q alone, from the polygon's area and centroid in closed form (shoelace) and theta:
  /// the same values as measure()->q to rounding, without ViSP's moment objects (about 20
  /// times faster, no heap); pixelJacobian() differentiates it. std::nullopt when measure()
  /// would be.
  std::optional<Eigen::Vector4d> quickQ(const Corners& normalized) const;

  /// e = q - q*, with theta wrapped to (-pi, pi].
  Eigen::Vector4d error(const Eigen::Vector4d& q) const;

  /// J = d q / d (corner pixels), 4x8 (column 2i is corner i's u, 2i + 1 its v; corners
  /// in the order given), through the chain the pipeline measures with: toNormalized(k),
  /// then levelCorners(roll, pitch) when `level`, then measure(). Central differences of
  /// 1e-3 px (the chain is rational in the pixels: truncation ~1e-6 relative); the theta
  /// difference is wrapped. The measurement covariance of q for independent corner noise
  /// of sigma px per axis is R = sigma^2 J J' (docs/filter.md).
  /// std::nullopt if measure() fails at any perturbed point (a degenerate quad).
  std::optional<Eigen::Matrix<double, 4, 8>> pixelJacobian(const Corners& pixels,
                                                           const CameraIntrinsics& k, bool level,
                                                           double roll, double pitch) const;

  /// L_s (4x6): d q / dt = L_s (v_c; w_c) for the camera twist, from the ViSP moment
  /// feature interaction matrices evaluated at the measured moments and the given plane.
  /// Uses only m.q, m.shape and m.vp_alpha (the area follows from a_n), so it can be
  /// evaluated at a predicted q while coasting. @throws std::invalid_argument if a_n <= 0.
  Eigen::Matrix<double, 4, 6> featureInteraction(const Measurement& m, const Plane& plane) const;

  /// L_u (4x4) for the body inputs u = (vx, vy, vz, wz): L_s cVe eJe with the plane
  /// estimated from a_n (A = B = 0, C = 1 / a_n) when model = visp; the paper's printed
  /// matrix, in our sign convention, mapped through the mount when model = paper:
  ///   L_u = S paperInteraction(q, Z) * diag(c_R_b, 1),  S: translation columns negated,
  ///   theta entry -1 (downward mount, as printed) or +1 (forward mount: our theta grows
  ///   with the body yaw rate),
  /// i.e. the printed translation columns act on the camera-frame velocity c_R_b v_body
  /// (camera lever arm ignored, as in the paper) and the printed w_z is the body yaw rate
  /// (the rotation about the camera axis parallel to body z: the optical axis for the
  /// downward mount, camera y for the forward mount). Z = 1 / (A x_g + B y_g + C) = a_n.
  /// Convention (tested): over a level tag seen by a level downward camera the general
  /// matrix equals the printed one with its translation columns multiplied by -Z (ViSP
  /// -1 where the paper prints +1/Z); the w_z column is identical. So the printed matrix
  /// has the opposite sign for translations: IBVS on it as printed drives translations
  /// away (measured: |e| 1.76 rmse, never converges); hence S. Up to that sign, the paper
  /// model differs from the general one by the factor Z on the translation columns.
  /// Never throws: a_n <= 0 or a plane behind the camera gives kNoDepth, a non-finite
  /// result kNonFinite.
  Interaction inputInteraction(const Measurement& m) const;

  /// The same with an explicit plane (a pose estimate, see plane(); tests). With
  /// features.virtual_camera (model = visp) the camera's lever arm is the levelled one of
  /// the attitude the corners were levelled with (roll, pitch in rad; see
  /// levelCameraFromBodyTwist), so that L_u is exact for the virtual camera at any tilt.
  Interaction inputInteraction(const Measurement& m, const Plane& plane, double roll = 0.0,
                               double pitch = 0.0) const;

  /// The plane the runtime L_s is built on, for the corners `normalized` (the ones m was
  /// measured from, in the same camera frame): estimateTagPlane with the desired tag size,
  /// min_side = features.plane_min_side_px / focal_px and the default PlaneLimits
  /// otherwise, source kTag; when that fails (or features.plane = parallel) the
  /// parallel plane {0, 0, 1 / a_n}, source kParallel, with the reason in check.
  /// @param focal_px the camera's focal length in px (e.g. sqrt(px py)), > 0. Never throws.
  PlaneEstimate plane(const Corners& normalized, const Measurement& m, double focal_px) const;

  const Desired& desired() const { return desired_; }
  const CameraMount& mount() const { return mount_; }

 private:
  /// The printed matrix in our sign convention through the mount (model = paper).
  Eigen::Matrix4d paperInputInteraction(const Eigen::Vector4d& q, double depth_m) const;

  FeatureSettings settings_;
  ModelKind model_{ModelKind::kVisp};
  CameraMount mount_;
  Desired desired_;
  common::Matrix6d cVe_{common::Matrix6d::Identity()};
};

/// The paper's printed interaction matrix (eq. 10) in its own convention, for camera
/// inputs (vx, vy, vz, wz): [[1/Z,0,0,y_n],[0,1/Z,0,-x_n],[0,0,1/Z,0],[0,0,0,-1]].
Eigen::Matrix4d paperInteraction(const Eigen::Vector4d& q, double depth_m);

}  // namespace tcmpc::features
