#include "tcmpc/sim/simulator.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "tcmpc/common/angles.h"
#include "tcmpc/common/geometry.h"

namespace tcmpc::sim {
namespace {
using common::kDegToRad;
constexpr double kMinDepth = 0.05;  // m: corners closer than this are not imaged

QuadState initialState(const SimSettings& s) {
  QuadState x;
  if (s.scenario == Scenario::kGate) {
    x.p = {-s.start_offset.x(), s.start_offset.y(), -s.tag_height + s.start_offset.z()};
  } else {
    x.p = {s.start_offset.x(), s.start_offset.y(), -s.start_offset.z()};
  }
  x.yaw = s.start_yaw_deg * kDegToRad;
  return x;
}
}  // namespace

Simulator::Simulator(const SimSettings& sim, const features::TargetSettings& target,
                     const features::CameraIntrinsics& intrinsics,
                     const features::CameraMount& mount, double frame_period)
    : sim_(sim),
      target_(target),
      intrinsics_(intrinsics),
      mount_(mount),
      quad_(sim.quad, initialState(sim)),
      rng_(static_cast<std::uint64_t>(sim.seed)),
      frame_period_(frame_period) {
  if (!(frame_period > 0.0)) throw std::invalid_argument("control.ts must be > 0");
  if (sim.camera_mode != CameraMode::kGeometric) {
    throw std::invalid_argument(std::string("sim.camera_mode = '") +
                                common::enumName(sim.camera_mode) +
                                "': only 'geometric' is available in this build");
  }
  if (sim.scenario == Scenario::kGate) {
    if (mount.kind != features::MountKind::kForward)
      throw std::invalid_argument("sim.scenario = 'gate' needs camera.mount = forward");
    // Tag on a vertical gate facing the approaching drone (-x): tag x = east, y = down,
    // z = north (into the tag).
    w_R_tag_ << 0, 0, 1, 1, 0, 0, 0, 1, 0;
    w_t_tag_ = {0.0, 0.0, -sim.tag_height};
  } else {
    if (mount.kind != features::MountKind::kDownward)
      throw std::invalid_argument("sim.scenario = 'landing' needs camera.mount = downward");
    // Tag on the ground: tag x = east, y = south, z = down (into the ground).
    w_R_tag_ << 0, -1, 0, 1, 0, 0, 0, 0, 1;
    w_t_tag_ = Eigen::Vector3d::Zero();
  }
}

features::Desired Simulator::desired() const { return features::desiredFor(target_, mount_.kind); }

bool Simulator::projectCorners(const QuadState& s, features::Corners* normalized) const {
  const Eigen::Matrix3d w_R_b = common::rotationFromRpy(s.roll, s.pitch, s.yaw);
  const Eigen::Matrix3d w_R_c = w_R_b * mount_.b_R_c;
  const Eigen::Vector3d w_p_c = s.p + w_R_b * mount_.b_t_c;
  const Eigen::Matrix3d c_R_tag = w_R_c.transpose() * w_R_tag_;
  const Eigen::Vector3d c_t_tag = w_R_c.transpose() * (w_t_tag_ - w_p_c);
  const double h = 0.5 * target_.tag_size;
  const double corner_xy[4][2] = {{-h, -h}, {h, -h}, {h, h}, {-h, h}};
  for (const auto& xy : corner_xy) {
    const Eigen::Vector3d c = c_t_tag + c_R_tag * Eigen::Vector3d(xy[0], xy[1], 0.0);
    if (c.z() < kMinDepth) return false;
  }
  *normalized = features::projectTag(c_R_tag, c_t_tag, target_.tag_size);
  return true;
}

SimFrame Simulator::capture() {
  SimFrame f;
  const QuadState& s = quad_.state();
  f.t = t_;
  f.roll = s.roll;
  f.pitch = s.pitch;
  f.truth.p = s.p;
  f.truth.yaw = s.yaw;
  f.truth.roll = s.roll;
  f.truth.pitch = s.pitch;
  f.truth.v_body = quad_.bodyVelocity();
  features::Corners normalized = features::zeroCorners();
  // Draw the noise whether or not the tag is visible, so that the random stream (and so
  // every later frame) does not depend on visibility.
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::Matrix<double, 2, 4> n;
  for (int i = 0; i < 8; ++i) n(i % 2, i / 2) = sim_.pixel_noise * noise(rng_);
  // Loss draws, also made every frame: chain transition, outlier, its corner and direction.
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double u_chain = unit(rng_), u_outlier = unit(rng_), u_corner = unit(rng_),
               u_dir = unit(rng_);
  const LossSettings& loss = sim_.loss;
  if (loss.dropout_rate > 0.0) {
    const double r = std::min(1.0, frame_period_ / loss.mean_burst);
    const double p = std::min(1.0, r * loss.dropout_rate / (1.0 - loss.dropout_rate));
    if (burst_) {
      burst_len_ += frame_period_;
      if (u_chain < r || burst_len_ >= loss.max_burst - 1e-9) burst_ = false;
    } else if (u_chain < p) {
      burst_ = true;
      burst_len_ = 0.0;
    }
  }
  bool occluded = false;
  for (size_t i = 0; i + 1 < loss.occlusions.size(); i += 2)
    occluded |= t_ >= loss.occlusions[i] && t_ < loss.occlusions[i + 1];

  if (projectCorners(s, &normalized)) {
    f.truth.corners_valid = true;
    f.truth.corners = normalized;
    const features::Corners clean = features::toPixels(normalized, intrinsics_);
    f.truth.tag_in_fov = features::insideImage(clean, intrinsics_);
    for (int i = 0; i < 4; ++i) f.pixels[i] = clean[i] + n.col(i);
    if (u_outlier < loss.outlier_rate) {
      const int corner = std::min(3, static_cast<int>(u_corner * 4.0));
      const double a = 2.0 * common::kPi * u_dir;
      f.pixels[corner] += loss.outlier_px * Eigen::Vector2d(std::cos(a), std::sin(a));
      f.outlier = true;
    }
    double shortest_edge = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 4; ++i)
      shortest_edge = std::min(shortest_edge, (clean[(i + 1) % 4] - clean[i]).norm());
    f.detected = features::insideImage(f.pixels, intrinsics_) && shortest_edge >= sim_.min_tag_px &&
                 !burst_ && !occluded;
  }
  return f;
}

void Simulator::apply(const Eigen::Vector4d& u, double duration) {
  const int steps = sim_.physicsSteps(duration);
  const double dt = duration / steps;
  for (int i = 0; i < steps; ++i) quad_.step(u, dt);
  t_ += duration;
}

}  // namespace tcmpc::sim
