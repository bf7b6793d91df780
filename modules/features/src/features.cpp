// Image-moment features q = (x_n, y_n, a_n, theta) and their interaction matrices
// (paper Sec. 2.1, docs/paper.md). See features.h for the definitions.
#include "tcmpc/features/features.h"

#include <visp3/core/vpMomentAreaNormalized.h>
#include <visp3/core/vpMomentCentered.h>
#include <visp3/core/vpMomentDatabase.h>
#include <visp3/core/vpMomentGravityCenter.h>
#include <visp3/core/vpMomentGravityCenterNormalized.h>
#include <visp3/core/vpMomentObject.h>
#include <visp3/core/vpPoint.h>
#include <visp3/visual_features/vpFeatureMomentAreaNormalized.h>
#include <visp3/visual_features/vpFeatureMomentGravityCenter.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "tcmpc/common/angles.h"

namespace tcmpc::features {
namespace {

// |m00| below this (normalised units, i.e. about 1e-5 px^2 at 615 px focal) is no polygon.
constexpr double kMinArea = 1e-12;

bool allFinite(const Corners& c) {
  for (const auto& p : c)
    if (!p.allFinite()) return false;
  return true;
}

/// Twice the signed (shoelace) area; > 0 for the tag order 0 TL, 1 TR, 2 BR, 3 BL on
/// screen (x right, y down), i.e. clockwise as the viewer sees it.
double signedArea(const Corners& c) {
  double s = 0.0;
  for (int i = 0; i < 4; ++i) {
    const auto& p = c[i];
    const auto& q = c[(i + 1) % 4];
    s += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * s;
}

/// The same four corners in tag order: a counter-clockwise list (AprilTag's winding) is
/// read as the tag order listed backwards, input i holding corner 3 - i.
Corners canonicalOrder(const Corners& c) {
  if (signedArea(c) >= 0.0) return c;
  return Corners{c[3], c[2], c[1], c[0]};
}

struct Theta {
  double theta{0.0};
  double alpha{0.0};  // forward mount: polar angle of the oriented vanishing point
};

/// Forward mount: signed atan(1/rho) of the vanishing point of edges 0-1 and 3-2.
/// v = (p0 x p1) x (p3 x p2) is the homogeneous vanishing point, i.e. the direction D of
/// the tag's x axis in the camera frame up to scale. Orienting v so that (v_x, v_y)
/// points along the edges (0->1) makes the scale positive, and then
///   theta = atan2(v_z, |(v_x, v_y)|) = asin(D_z / |D|),
/// the angle between the tag's horizontal axis and the image plane. |theta| equals
/// ViSP's atan(1/rho) (rho = |(v_x, v_y)| / |v_z|); the sign is that of v_z, which
/// passes smoothly through 0 when the edges become parallel (v_z = 0, theta = 0).
std::optional<Theta> forwardTheta(const Corners& c) {
  auto h = [](const Eigen::Vector2d& p) { return Eigen::Vector3d(p.x(), p.y(), 1.0); };
  const Eigen::Vector3d l1 = h(c[0]).cross(h(c[1]));
  const Eigen::Vector3d l2 = h(c[3]).cross(h(c[2]));
  Eigen::Vector3d v = l1.cross(l2);
  const Eigen::Vector2d d = (c[1] - c[0]) + (c[2] - c[3]);
  if (v.x() * d.x() + v.y() * d.y() < 0.0) v = -v;
  const double r = std::hypot(v.x(), v.y());
  if (!(r > 0.0)) return std::nullopt;
  return Theta{std::atan2(v.z(), r), std::atan2(v.y(), v.x())};
}

/// Downward mount: orientation of the tag's horizontal direction (edges 0->1 and 3->2
/// averaged) in the image, atan2(d_y, d_x), in (-pi, pi].
std::optional<Theta> downwardTheta(const Corners& c) {
  const Eigen::Vector2d d = (c[1] - c[0]) + (c[2] - c[3]);
  if (!(d.norm() > 0.0)) return std::nullopt;
  return Theta{common::wrapAngle(std::atan2(d.y(), d.x())), 0.0};
}

// Moments up to order 2 are all the dense centroid and area features use.
constexpr unsigned kMomentOrder = 2;

/// A dense-polygon moment object whose raw moments are set directly, so that ViSP's
/// feature interaction matrices can be evaluated at stored (or predicted) moments without
/// the corners.
class RawMomentObject : public vpMomentObject {
 public:
  RawMomentObject() : vpMomentObject(kMomentOrder) { setType(vpMomentObject::DENSE_POLYGON); }
  using vpMomentObject::set;
};

/// The ViSP moment primitives needed by the normalised centroid and area, linked in one
/// database, computed from `obj`.
struct MomentSet {
  vpMomentDatabase db;
  vpMomentGravityCenter g;
  vpMomentCentered mc;
  vpMomentAreaNormalized an;
  vpMomentGravityCenterNormalized gn;

  MomentSet(vpMomentObject& obj, double a_star, double z_star) : an(a_star, z_star) {
    g.linkTo(db);
    mc.linkTo(db);
    an.linkTo(db);
    gn.linkTo(db);
    // update() one by one rather than db.updateAll(): the latter is an OpenMP loop whose
    // thread start-up costs far more than these few moments.
    g.update(obj);
    mc.update(obj);
    an.update(obj);
    gn.update(obj);
    g.compute();
    mc.compute();
    an.compute();
    gn.compute();
  }
};

Measurement computeMeasurement(const Corners& ordered, double a_star, double z_star,
                               const Theta& th) {
  std::vector<vpPoint> pts(4);
  for (int i = 0; i < 4; ++i) {
    pts[i].set_x(ordered[i].x());
    pts[i].set_y(ordered[i].y());
  }
  vpMomentObject obj(kMomentOrder);
  obj.setType(vpMomentObject::DENSE_POLYGON);
  obj.fromVector(pts);
  MomentSet ms(obj, a_star, z_star);
  Measurement m;
  m.q << ms.gn.get()[0], ms.gn.get()[1], ms.an.get()[0], th.theta;
  const double m00 = obj.get(0, 0);
  m.area = std::abs(m00);
  m.shape.n20 = ms.mc.get(2, 0) / m00;
  m.shape.n02 = ms.mc.get(0, 2) / m00;
  m.shape.n11 = ms.mc.get(1, 1) / m00;
  m.vp_alpha = th.alpha;
  return m;
}

std::optional<Theta> thetaFor(const Corners& ordered, MountKind kind) {
  return kind == MountKind::kForward ? forwardTheta(ordered) : downwardTheta(ordered);
}

Eigen::Matrix<double, 1, 6> toRow(const vpMatrix& L) {
  Eigen::Matrix<double, 1, 6> r;
  for (int j = 0; j < 6; ++j) r(j) = L[0][j];
  return r;
}

/// Theta row, downward mount: theta = angle of the edge direction d = (cos t, sin t) at
/// the centroid (x, y). With the point velocity field (x', y') of a point on the plane
/// 1/Z = A x + B y + C (quadratic in x, y), d' = J(x, y) d and theta' = d_x d_y' - d_y d_x'.
/// Exact when the image of the tag is a parallelogram (plane parallel to the image),
/// first order in the tag's angular size otherwise.
Eigen::Matrix<double, 1, 6> downwardThetaRow(double theta, double x, double y, const Plane& p) {
  const double c = std::cos(theta), s = std::sin(theta);
  const double k = p.A * c + p.B * s;
  Eigen::Matrix<double, 1, 6> r;
  r << s * k, -c * k, k * (y * c - x * s), y * s * c - x * s * s, -y * c * c + x * s * c, -1.0;
  return r;
}

/// Theta row, forward mount: theta = asin(D_z/|D|) for the tag's x direction D, and a
/// direction only rotates, D' = D x w, so theta' = -sin(alpha) w_x + cos(alpha) w_y
/// (ViSP's vpFeatureVanishingPoint atan(1/rho) row, alpha of the oriented point).
Eigen::Matrix<double, 1, 6> forwardThetaRow(double alpha) {
  Eigen::Matrix<double, 1, 6> r;
  r << 0.0, 0.0, 0.0, -std::sin(alpha), std::cos(alpha), 0.0;
  return r;
}

}  // namespace

PlaneEstimate estimateTagPlane(const Corners& normalized, double tag_size_m,
                               const PlaneLimits& limits) {
  PlaneEstimate out;
  auto fail = [&out](PlaneCheck why) {
    out.plane = Plane{};
    out.check = why;
    return out;
  };
  if (!allFinite(normalized) || !std::isfinite(tag_size_m) || !(tag_size_m > 0.0))
    return fail(PlaneCheck::kNonFinite);
  const Corners c = canonicalOrder(normalized);
  const double area = signedArea(c);
  if (!(std::sqrt(std::abs(area)) >= limits.min_side) || !(area > 0.0))
    return fail(PlaneCheck::kTooSmall);
  // Convex and far from degenerate: every triangle of three corners (the one without
  // corner i) keeps the quadrilateral's orientation and a fair share of its area.
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = c[(i + 1) % 4];
    const Eigen::Vector2d& b = c[(i + 2) % 4];
    const Eigen::Vector2d& d = c[(i + 3) % 4];
    const double tri = 0.5 * ((b - a).x() * (d - a).y() - (b - a).y() * (d - a).x());
    if (!(tri >= limits.min_triangle_ratio * area)) return fail(PlaneCheck::kDegenerate);
  }
  // DLT with h33 = 1 from the corners of the unit square (+-1) to the image, exact for
  // four points: [X Y 1 0 0 0 -xX -xY] h = x, [0 0 0 X Y 1 -yX -yY] h = y.
  const double unit[4][2] = {{-1.0, -1.0}, {1.0, -1.0}, {1.0, 1.0}, {-1.0, 1.0}};
  Eigen::Matrix<double, 8, 8> M = Eigen::Matrix<double, 8, 8>::Zero();
  Eigen::Matrix<double, 8, 1> rhs;
  for (int i = 0; i < 4; ++i) {
    const double X = unit[i][0], Y = unit[i][1], x = c[i].x(), y = c[i].y();
    M.row(2 * i) << X, Y, 1.0, 0.0, 0.0, 0.0, -x * X, -x * Y;
    M.row(2 * i + 1) << 0.0, 0.0, 0.0, X, Y, 1.0, -y * X, -y * Y;
    rhs(2 * i) = x;
    rhs(2 * i + 1) = y;
  }
  const Eigen::FullPivLU<Eigen::Matrix<double, 8, 8>> lu(M);
  if (!lu.isInvertible()) return fail(PlaneCheck::kDegenerate);
  const Eigen::Matrix<double, 8, 1> h = lu.solve(rhs);
  Eigen::Matrix3d H;
  H << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), 1.0;
  // Metric tag coordinates: X_unit = X_m / (s / 2).
  const double k = 2.0 / tag_size_m;
  const Eigen::Vector3d h1 = H.col(0) * k, h2 = H.col(1) * k, h3 = H.col(2);
  if (!h1.allFinite() || !h2.allFinite() || !h3.allFinite()) return fail(PlaneCheck::kNonFinite);
  const double n1 = h1.norm(), n2 = h2.norm();
  if (!(n1 > 0.0) || !(n2 > 0.0)) return fail(PlaneCheck::kDegenerate);
  const double defect =
      std::max(std::abs(h1.dot(h2)) / (n1 * n2), std::abs(n1 - n2) / std::max(n1, n2));
  if (!(defect <= limits.max_square_defect)) return fail(PlaneCheck::kNotASquare);
  const Eigen::Vector3d n = h1.cross(h2).normalized();
  const double lambda = std::copysign(std::sqrt(n1 * n2), h3.z());
  const Eigen::Vector3d t = h3 / lambda;
  const double dist = n.dot(t);
  if (!(t.z() > 0.0) || !(std::abs(dist) > 0.0)) return fail(PlaneCheck::kBehindCamera);
  const Eigen::Vector3d abc = n / dist;
  if (!abc.allFinite()) return fail(PlaneCheck::kNonFinite);
  for (const auto& p : c)
    if (!(abc.x() * p.x() + abc.y() * p.y() + abc.z() > 0.0))
      return fail(PlaneCheck::kBehindCamera);
  out.plane = Plane{abc.x(), abc.y(), abc.z()};
  out.source = PlaneSource::kTag;
  out.check = PlaneCheck::kOk;
  return out;
}

Eigen::Vector2d distortNormalized(const Eigen::Vector2d& x, const CameraIntrinsics& k) {
  const double r2 = x.squaredNorm();
  if (k.distortion == LensModel::kPlumbBob) {
    const double radial = 1.0 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3));
    const double xy = x.x() * x.y();
    return {x.x() * radial + 2.0 * k.p1 * xy + k.p2 * (r2 + 2.0 * x.x() * x.x()),
            x.y() * radial + k.p1 * (r2 + 2.0 * x.y() * x.y()) + 2.0 * k.p2 * xy};
  }
  if (k.distortion == LensModel::kEquidistant) {
    const double r = std::sqrt(r2);
    if (r < 1e-300) return x;
    const double th = std::atan(r), t2 = th * th;
    const double thd = th * (1.0 + t2 * (k.k1 + t2 * (k.k2 + t2 * (k.k3 + t2 * k.k4))));
    return x * (thd / r);
  }
  return x;
}

Eigen::Vector2d undistortNormalized(const Eigen::Vector2d& xd, const CameraIntrinsics& k) {
  if (k.distortion == LensModel::kNone) return xd;
  // Newton on distort(x) = xd from x = xd, the Jacobian by central differences (it sets
  // the speed, not the accuracy: the residual is exact).
  Eigen::Vector2d x = xd;
  constexpr double h = 1e-7;
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector2d r = distortNormalized(x, k) - xd;
    if (r.cwiseAbs().maxCoeff() < 1e-15) break;
    Eigen::Matrix2d J;
    for (int c = 0; c < 2; ++c) {
      Eigen::Vector2d e = Eigen::Vector2d::Zero();
      e(c) = h;
      J.col(c) = (distortNormalized(x + e, k) - distortNormalized(x - e, k)) / (2.0 * h);
    }
    x -= J.partialPivLu().solve(r);
  }
  return x;
}

Corners toNormalized(const Corners& pixels, const CameraIntrinsics& k) {
  Corners out;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d d((pixels[i].x() - k.u0) / k.px, (pixels[i].y() - k.v0) / k.py);
    if (k.distortion != LensModel::kNone)
      out[i] = undistortNormalized(d, k);
    else
      out[i] = k.kdu == 0.0 ? d : Eigen::Vector2d(d * (1.0 + k.kdu * d.squaredNorm()));
  }
  return out;
}

Corners toPixels(const Corners& normalized, const CameraIntrinsics& k) {
  Corners out;
  for (int i = 0; i < 4; ++i) {
    // Distorted d with d (1 + kdu |d|^2) = x: d = x / (1 + kdu |d|^2), iterated from d = x.
    const Eigen::Vector2d& x = normalized[i];
    Eigen::Vector2d d = x;
    if (k.distortion != LensModel::kNone) {
      d = distortNormalized(x, k);
    } else if (k.kdu != 0.0)
      for (int it = 0; it < 50; ++it) {
        const Eigen::Vector2d next = x / (1.0 + k.kdu * d.squaredNorm());
        const bool done = (next - d).cwiseAbs().maxCoeff() < 1e-16;
        d = next;
        if (done) break;
      }
    out[i] = {k.u0 + k.px * d.x(), k.v0 + k.py * d.y()};
  }
  return out;
}

bool insideImage(const Corners& pixels, const CameraIntrinsics& k) {
  for (const auto& p : pixels) {
    if (!(p.x() >= 0.0 && p.x() < k.width && p.y() >= 0.0 && p.y() < k.height)) return false;
  }
  return true;
}

CameraMount makeMount(MountKind kind, const Eigen::Vector3d& offset_m) {
  CameraMount m;
  m.kind = kind;
  m.b_t_c = offset_m;
  if (kind == MountKind::kForward) {
    // columns: camera x = body y, camera y = body z, camera z = body x
    m.b_R_c << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  } else {
    // columns: camera x = body y, camera y = -body x, camera z = body z
    m.b_R_c << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  }
  return m;
}

common::Matrix6d cameraFromBodyTwist(const CameraMount& mount) {
  const Eigen::Matrix3d c_R_b = mount.b_R_c.transpose();
  return common::twistTransform(c_R_b, -c_R_b * mount.b_t_c);
}

common::Matrix6d levelCameraFromBodyTwist(const CameraMount& mount, double roll, double pitch) {
  CameraMount level = mount;
  level.b_t_c = common::rotationFromRpy(roll, pitch, 0.0) * mount.b_t_c;
  return cameraFromBodyTwist(level);
}

Corners projectTag(const Eigen::Matrix3d& c_R_tag, const Eigen::Vector3d& c_t_tag,
                   double tag_size_m) {
  const double h = 0.5 * tag_size_m;
  const Eigen::Vector3d local[4] = {{-h, -h, 0.0}, {h, -h, 0.0}, {h, h, 0.0}, {-h, h, 0.0}};
  Corners out;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d P = c_R_tag * local[i] + c_t_tag;
    if (!(P.z() > 0.0))
      throw std::invalid_argument("projectTag: corner " + std::to_string(i) +
                                  " is at or behind the camera (Z <= 0)");
    out[i] = P.head<2>() / P.z();
  }
  return out;
}

Plane planeOfTag(const Eigen::Matrix3d& c_R_tag, const Eigen::Vector3d& c_t_tag) {
  // n . P = d on the plane; with P = Z (x, y, 1): 1/Z = (n_x x + n_y y + n_z) / d.
  const Eigen::Vector3d n = c_R_tag.col(2);
  const double d = n.dot(c_t_tag);
  if (d == 0.0) throw std::invalid_argument("planeOfTag: the tag plane contains the camera");
  return Plane{n.x() / d, n.y() / d, n.z() / d};
}

Corners levelCorners(const Corners& normalized, double roll, double pitch,
                     const CameraMount& mount) {
  // Level body L (same yaw) to real body b: L_R_b = Ry(pitch) Rx(roll). Both cameras use
  // the same mount, so v_R_c = b_R_c' L_R_b b_R_c, a pure rotation about the camera centre.
  const Eigen::Matrix3d L_R_b = common::rotationFromRpy(roll, pitch, 0.0);
  const Eigen::Matrix3d v_R_c = mount.b_R_c.transpose() * L_R_b * mount.b_R_c;
  Corners out;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d r = v_R_c * Eigen::Vector3d(normalized[i].x(), normalized[i].y(), 1.0);
    if (r.z() > 0.0) {
      out[i] = r.head<2>() / r.z();
    } else {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      out[i] = {nan, nan};  // behind the virtual camera: measure() rejects it
    }
  }
  return out;
}

std::optional<CornerInteraction> cornerInteraction(const Corners& level, const Plane& plane,
                                                   const CameraMount& mount, double roll,
                                                   double pitch) {
  // At zero tilt the levelled map is cameraFromBodyTwist(mount).
  const Eigen::Matrix<double, 6, 4> cJ =
      levelCameraFromBodyTwist(mount, roll, pitch) * common::multirotorJacobian();
  // The rotation vector of the tilt in the camera frame, per unit roll and per unit pitch.
  Eigen::Matrix<double, 3, 2> delta;
  delta.col(0) = mount.b_R_c.transpose() * Eigen::Vector3d::UnitX();
  delta.col(1) = mount.b_R_c.transpose() * Eigen::Vector3d::UnitY();
  CornerInteraction out;
  for (int i = 0; i < 4; ++i) {
    const double x = level[i].x(), y = level[i].y();
    const double inv_z = plane.A * x + plane.B * y + plane.C;
    if (!std::isfinite(x) || !std::isfinite(y) || !(inv_z > 0.0) || !std::isfinite(inv_z))
      return std::nullopt;
    Eigen::Matrix<double, 2, 6> Lp;
    Lp << -inv_z, 0.0, x * inv_z, x * y, -(1.0 + x * x), y,  //
        0.0, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x;
    out.p.segment<2>(2 * i) = level[i];
    out.L_u.middleRows<2>(2 * i).noalias() = Lp * cJ;
    out.tilt.middleRows<2>(2 * i).noalias() = Lp.rightCols<3>() * delta;
  }
  return out;
}

FeatureModel::FeatureModel(const FeatureSettings& settings, const CameraMount& mount,
                           const Desired& desired)
    : settings_(settings), model_(settings.model), mount_(mount), desired_(desired) {
  if (!(desired.z_star > 0.0) || !std::isfinite(desired.z_star))
    throw std::invalid_argument("desired z_star = " + std::to_string(desired.z_star) +
                                ": must be > 0 (use FeatureModel::makeDesired)");
  if (!(desired.a_star > 0.0) || !std::isfinite(desired.a_star))
    throw std::invalid_argument("desired a_star = " + std::to_string(desired.a_star) +
                                ": must be > 0 (use FeatureModel::makeDesired)");
  cVe_ = cameraFromBodyTwist(mount_);
}

Desired FeatureModel::makeDesired(const Eigen::Matrix3d& c_R_tag, const Eigen::Vector3d& c_t_tag,
                                  double tag_size_m, MountKind mount) {
  if (!(tag_size_m > 0.0))
    throw std::invalid_argument("tag size = " + std::to_string(tag_size_m) + ": must be > 0");
  Desired d;
  d.corners = projectTag(c_R_tag, c_t_tag, tag_size_m);
  d.z_star = c_t_tag.z();
  d.tag_size = tag_size_m;
  const Corners ordered = canonicalOrder(d.corners);
  d.a_star = std::abs(signedArea(ordered));
  const auto th = thetaFor(ordered, mount);
  if (!th || !(d.a_star > kMinArea))
    throw std::invalid_argument("desired tag pose gives a degenerate image");
  d.q_star = computeMeasurement(ordered, d.a_star, d.z_star, *th).q;
  return d;
}

std::optional<Measurement> FeatureModel::measure(const Corners& normalized) const {
  if (!allFinite(normalized)) return std::nullopt;
  const Corners ordered = canonicalOrder(normalized);
  if (!(std::abs(signedArea(ordered)) > kMinArea)) return std::nullopt;
  const auto th = thetaFor(ordered, mount_.kind);
  if (!th) return std::nullopt;
  Measurement m = computeMeasurement(ordered, desired_.a_star, desired_.z_star, *th);
  if (!m.q.allFinite() || !(m.q(2) > 0.0)) return std::nullopt;
  return m;
}

std::optional<Eigen::Vector4d> FeatureModel::quickQ(const Corners& normalized) const {
  if (!allFinite(normalized)) return std::nullopt;
  const Corners o = canonicalOrder(normalized);
  const double A = signedArea(o);
  if (!(std::abs(A) > kMinArea)) return std::nullopt;
  const auto th = thetaFor(o, mount_.kind);
  if (!th) return std::nullopt;
  // Centroid of the polygon: (1 / 6A) sum (p_i + p_i+1) cross(p_i, p_i+1).
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < 4; ++i) {
    const Eigen::Vector2d& p = o[i];
    const Eigen::Vector2d& n = o[(i + 1) % 4];
    c += (p + n) * (p.x() * n.y() - n.x() * p.y());
  }
  c /= 6.0 * A;
  // ViSP's normalised moments: a_n = Z* sqrt(a* / a), (x_n, y_n) = a_n (x_g, y_g).
  const double an = desired_.z_star * std::sqrt(desired_.a_star / std::abs(A));
  Eigen::Vector4d q(an * c.x(), an * c.y(), an, th->theta);
  if (!q.allFinite() || !(q(2) > 0.0)) return std::nullopt;
  return q;
}

Eigen::Vector4d FeatureModel::error(const Eigen::Vector4d& q) const {
  Eigen::Vector4d e = q - desired_.q_star;
  e(3) = common::wrapAngle(e(3));
  return e;
}

std::optional<Eigen::Matrix<double, 4, 8>> FeatureModel::pixelJacobian(const Corners& pixels,
                                                                       const CameraIntrinsics& k,
                                                                       bool level, double roll,
                                                                       double pitch) const {
  constexpr double kStepPx = 1e-3;
  const auto q_at = [&](const Corners& px) -> std::optional<Eigen::Vector4d> {
    Corners c = toNormalized(px, k);
    if (level) c = levelCorners(c, roll, pitch, mount_);
    return quickQ(c);
  };
  Eigen::Matrix<double, 4, 8> J;
  for (int col = 0; col < 8; ++col) {
    Corners plus = pixels, minus = pixels;
    plus[static_cast<size_t>(col / 2)](col % 2) += kStepPx;
    minus[static_cast<size_t>(col / 2)](col % 2) -= kStepPx;
    const auto qp = q_at(plus), qm = q_at(minus);
    if (!qp || !qm) return std::nullopt;
    Eigen::Vector4d d = *qp - *qm;
    d(3) = common::wrapAngle(d(3));
    J.col(col) = d / (2.0 * kStepPx);
  }
  if (!J.allFinite()) return std::nullopt;
  return J;
}

Eigen::Matrix<double, 4, 6> FeatureModel::featureInteraction(const Measurement& m,
                                                             const Plane& plane) const {
  const double an = m.q(2);
  if (!(an > 0.0) || !m.q.allFinite())
    throw std::invalid_argument("featureInteraction: a_n must be finite and > 0");
  const double xg = m.q(0) / an, yg = m.q(1) / an;
  // The dense polygon with the measured centred moments, centred at (xg, yg), and the
  // area that gives a_n = Z* sqrt(a*/a) exactly (= the measured area for a measurement).
  const double a = desired_.a_star * (desired_.z_star / an) * (desired_.z_star / an);
  RawMomentObject obj;
  obj.set(0, 0, a);
  obj.set(1, 0, a * xg);
  obj.set(0, 1, a * yg);
  obj.set(2, 0, a * (m.shape.n20 + xg * xg));
  obj.set(0, 2, a * (m.shape.n02 + yg * yg));
  obj.set(1, 1, a * (m.shape.n11 + xg * yg));
  MomentSet ms(obj, desired_.a_star, desired_.z_star);

  // x_n = a_n x_g: L_xn = x_g L_an + a_n L_xg (and likewise y_n), from ViSP's exact dense
  // features vpFeatureMomentGravityCenter and vpFeatureMomentAreaNormalized. This is what
  // ViSP itself does when built with VISP_MOMENTS_COMBINE_MATRICES; the default build's
  // vpFeatureMomentGravityCenterNormalized (Debian's 3.5.0) has -A x_n in the dense
  // d x_n / d v_x entry where the chain rule (and ViSP's own documentation) give
  // -A x_n / 2, an error the finite-difference test sees at 27 % for a tilted tag.
  vpFeatureMomentGravityCenter fg(ms.db, plane.A, plane.B, plane.C);
  vpFeatureMomentAreaNormalized fan(ms.db, plane.A, plane.B, plane.C);
  fg.update(plane.A, plane.B, plane.C);
  fan.update(plane.A, plane.B, plane.C);
  const Eigen::Matrix<double, 1, 6> L_an = toRow(fan.interaction());
  const Eigen::Matrix<double, 1, 6> L_xg =
      toRow(fg.interaction(vpFeatureMomentGravityCenter::selectXg()));
  const Eigen::Matrix<double, 1, 6> L_yg =
      toRow(fg.interaction(vpFeatureMomentGravityCenter::selectYg()));
  const double an_v = ms.an.get()[0];

  Eigen::Matrix<double, 4, 6> L;
  L.row(0) = xg * L_an + an_v * L_xg;
  L.row(1) = yg * L_an + an_v * L_yg;
  L.row(2) = L_an;
  L.row(3) = mount_.kind == MountKind::kForward ? forwardThetaRow(m.vp_alpha)
                                                : downwardThetaRow(m.q(3), xg, yg, plane);
  return L;
}

PlaneEstimate FeatureModel::plane(const Corners& normalized, const Measurement& m,
                                  double focal_px) const {
  PlaneEstimate est;
  est.check = PlaneCheck::kDisabled;
  if (settings_.plane == PlaneKind::kEstimated) {
    PlaneLimits limits;
    limits.min_side = settings_.plane_min_side_px / focal_px;
    if (!(focal_px > 0.0)) limits.min_side = std::numeric_limits<double>::infinity();
    est = estimateTagPlane(normalized, desired_.tag_size, limits);
    if (est.check == PlaneCheck::kOk) return est;
  }
  // Fallback: the plane parallel to the image at the depth a_n.
  est.plane = Plane{0.0, 0.0, 1.0 / m.q(2)};
  est.source = PlaneSource::kParallel;
  return est;
}

Interaction FeatureModel::inputInteraction(const Measurement& m) const {
  // The parallel plane at depth a_n; a_n <= 0 or a non-finite q is reported as kNoDepth
  // by the overload before the plane is used.
  return inputInteraction(m, Plane{0.0, 0.0, 1.0 / m.q(2)});
}

Interaction FeatureModel::inputInteraction(const Measurement& m, const Plane& plane, double roll,
                                           double pitch) const {
  const double an = m.q(2);
  if (!(an > 0.0) || !m.q.allFinite()) return {InteractionStatus::kNoDepth, {}};
  Interaction out;
  if (model_ == ModelKind::kVisp) {
    // The virtual camera's lever arm rotates with the tilt; the real camera's is the body's.
    const bool level = settings_.virtual_camera && (roll != 0.0 || pitch != 0.0);
    const common::Matrix6d cVe = level ? levelCameraFromBodyTwist(mount_, roll, pitch) : cVe_;
    out.L_u = featureInteraction(m, plane) * cVe * common::multirotorJacobian();
  } else {
    const double inv_z = plane.A * m.q(0) / an + plane.B * m.q(1) / an + plane.C;
    if (!(inv_z > 0.0)) return {InteractionStatus::kNoDepth, {}};  // plane behind the camera
    out.L_u = paperInputInteraction(m.q, 1.0 / inv_z);
  }
  if (!out.L_u.allFinite()) return {InteractionStatus::kNonFinite, {}};
  return out;
}

Eigen::Matrix4d FeatureModel::paperInputInteraction(const Eigen::Vector4d& q,
                                                    double depth_m) const {
  // Paper: printed L for camera (v, w_z), with v = c_R_b v_body and the 4th input the
  // body yaw rate (rotation about the camera axis parallel to body z); no lever arm.
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  M.topLeftCorner<3, 3>() = mount_.b_R_c.transpose();
  M(3, 3) = 1.0;
  // The printed signs are the authors' convention (translation +1/Z where the camera-
  // velocity convention has -1/Z; theta -w_z, which holds for the downward mount only).
  // Mapped to ours so that every controller drives the right way on the paper's model.
  Eigen::Matrix4d L = paperInteraction(q, depth_m);
  L.leftCols<3>() *= -1.0;
  L(3, 3) = mount_.kind == MountKind::kForward ? 1.0 : -1.0;
  return L * M;
}

Eigen::Matrix4d paperInteraction(const Eigen::Vector4d& q, double depth_m) {
  if (!(depth_m > 0.0)) throw std::invalid_argument("paperInteraction: depth must be > 0");
  const double iz = 1.0 / depth_m;
  Eigen::Matrix4d L;
  L << iz, 0, 0, q(1), 0, iz, 0, -q(0), 0, 0, iz, 0, 0, 0, 0, -1;
  return L;
}

}  // namespace tcmpc::features
