// Closed-loop simulator: quadrotor + camera on a mount + AprilTag scene + seeded noise
// (DESIGN section 8). `geometric` mode projects the tag corners directly; every random
// draw comes from the one generator seeded at construction.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <random>
#include <string>

#include "tcmpc/common/params.h"
#include "tcmpc/features/features.h"
#include "tcmpc/features/target.h"
#include "tcmpc/sim/quadrotor.h"

namespace tcmpc::sim {

/// Config section `sim`.
struct SimSettings {
  std::string scenario{"gate"};         // gate: tag on a vertical gate, forward camera;
                                        // landing: tag on the ground, downward camera
  std::string camera_mode{"geometric"};  // geometric | render
  double dt{0.005};                      // physics step, s, (0, 0.05]
  double duration{20.0};                 // simulated time, s, > 0
  int seed{1};                           // generator seed, >= 0
  double tag_height{1.5};                // gate: tag centre height above ground, m
  /// Start position of the body relative to the tag centre, tag-facing axes:
  /// (distance in front of the tag, lateral right, vertical down), m. For `landing`:
  /// (forward, right, height above the tag).
  Eigen::Vector3d start_offset{2.5, 0.5, 0.3};
  double start_yaw_deg{-20.0};  // yaw relative to facing the tag, deg (negative: left)
  double pixel_noise{0.3};      // corner pixel noise standard deviation, px, >= 0
  QuadSettings quad{};

  template <class V>
  void visit(V& v) {
    using common::Rule;
    v({"scenario", "", Rule::oneOf({"gate", "landing"})}, scenario);
    v({"camera_mode", "", Rule::oneOf({"geometric", "render"})}, camera_mode);
    v({"dt", "s", Rule::gt(0)}, dt);
    v({"duration", "s", Rule::gt(0)}, duration);
    v({"seed", "", Rule::ge(0)}, seed);
    v({"tag_height", "m", Rule::ge(0)}, tag_height);
    v({"start_offset", "m", Rule::any()}, start_offset);
    v({"start_yaw_deg", "deg", Rule::range(-180, 180)}, start_yaw_deg);
    v({"pixel_noise", "px", Rule::ge(0)}, pixel_noise);
    v.section("quad", quad);
    v.require(dt <= 0.05, "dt", "must be <= 0.05 s (physics step)");
  }
};

/// Ground truth logged with every frame.
struct Truth {
  Eigen::Vector3d p{Eigen::Vector3d::Zero()};  // body position, world NED, m
  double yaw{0.0};                              // rad
  double roll{0.0};
  double pitch{0.0};
  Eigen::Vector3d v_body{Eigen::Vector3d::Zero()};  // m/s
  bool tag_in_fov{false};
};

/// One camera frame as the pipeline sees it.
struct SimFrame {
  double t{0.0};              // capture time, s
  bool detected{false};       // all four corners in front of the camera and in the image
  features::Corners pixels{};  // corners, px (with noise)
  double roll{0.0};           // attitude at capture (IMU), rad
  double pitch{0.0};
  Truth truth{};
};

class Simulator {
 public:
  /// @throws std::invalid_argument for unsupported settings (e.g. camera_mode render
  /// without the renderer) with a message naming the key.
  Simulator(const SimSettings& sim, const features::TargetSettings& target,
            const features::CameraIntrinsics& intrinsics, const features::CameraMount& mount);

  /// Camera frame at the current time.
  SimFrame capture();
  /// Holds the body command u (vx, vy, vz, wz) for `duration` seconds of physics.
  void apply(const Eigen::Vector4d& u, double duration);

  double time() const { return t_; }
  const Quadrotor& quad() const { return quad_; }
  /// Desired features for this scene (from the target's desired geometry).
  features::Desired desired() const;
  /// Pose of the tag (tag frame -> world) in this scenario.
  const Eigen::Matrix3d& worldRotationOfTag() const { return w_R_tag_; }
  const Eigen::Vector3d& worldPositionOfTag() const { return w_t_tag_; }
  /// Corners and visibility for an arbitrary body state (used by tests and the renderer).
  bool projectCorners(const QuadState& s, features::Corners* normalized) const;

 private:
  SimSettings sim_;
  features::TargetSettings target_;
  features::CameraIntrinsics intrinsics_;
  features::CameraMount mount_;
  Eigen::Matrix3d w_R_tag_{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d w_t_tag_{Eigen::Vector3d::Zero()};
  Quadrotor quad_;
  std::mt19937_64 rng_;
  double t_{0.0};
};

}  // namespace tcmpc::sim
