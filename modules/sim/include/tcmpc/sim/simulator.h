// Closed-loop simulator: quadrotor + camera on a mount + AprilTag scene + seeded noise
// (DESIGN section 8). `geometric` mode projects the tag corners directly; every random
// draw comes from the one generator seeded at construction.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"
#include "tcmpc/features/features.h"
#include "tcmpc/features/target.h"
#include "tcmpc/sim/quadrotor.h"

namespace tcmpc::sim {

/// Config section `sim.loss`: how detections degrade (issue 4, DESIGN section 8). All
/// draws come from the simulator's one seeded generator, one fixed set per frame.
struct LossSettings {
  /// Long-run fraction of frames lost in bursts: a two-state Gilbert-Elliott chain
  /// (good -> bad with probability p, bad -> good with r = Ts / mean_burst), [0, 0.95].
  double dropout_rate{0.0};
  double mean_burst{0.2};  // mean burst length, s, > 0
  double max_burst{0.5};   // bursts are cut at this length, s, > 0
  /// Occlusion windows [t0, t1, t0', t1', ...] in s: no detection while t0 <= t < t1.
  std::vector<double> occlusions{};
  double outlier_rate{0.0};  // probability per detected frame that one corner is displaced
  double outlier_px{40.0};   // displacement of an outlier corner, px, > 0

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"dropout_rate", "", Rule::range(0, 0.95)}, s.dropout_rate);
    v({"mean_burst", "s", Rule::gt(0)}, s.mean_burst);
    v({"max_burst", "s", Rule::gt(0)}, s.max_burst);
    v({"occlusions", "s", Rule::ge(0)}, s.occlusions);
    v({"outlier_rate", "", Rule::range(0, 1)}, s.outlier_rate);
    v({"outlier_px", "px", Rule::gt(0)}, s.outlier_px);
    v.require(s.occlusions.size() % 2 == 0, "occlusions", "must hold pairs [t0, t1]");
    bool ordered = true;
    for (size_t i = 0; i + 1 < s.occlusions.size(); i += 2)
      ordered &= s.occlusions[i] < s.occlusions[i + 1];
    v.require(ordered, "occlusions", "each window needs t0 < t1");
  }
};

/// The scene (config `sim.scenario`).
enum class Scenario {
  kGate,     ///< tag on a vertical gate, forward camera
  kLanding,  ///< tag on the ground, downward camera
};
/// How the camera is simulated (config `sim.camera_mode`).
enum class CameraMode {
  kGeometric,  ///< project the tag corners directly (fast Monte Carlo)
  kRender,     ///< draw images and run the real detector (not in this build)
};

/// Config section `sim`.
struct SimSettings {
  Scenario scenario{Scenario::kGate};
  CameraMode camera_mode{CameraMode::kGeometric};
  double dt{0.005};        // physics step, s, [1e-5, 0.05]
  double duration{20.0};   // simulated time, s, > 0
  int seed{1};             // generator seed, >= 0
  double tag_height{1.5};  // gate: tag centre height above ground, m
  /// Start position of the body relative to the tag centre, tag-facing axes:
  /// (distance in front of the tag, lateral right, vertical down), m. For `landing`:
  /// (forward, right, height above the tag).
  Eigen::Vector3d start_offset{2.5, 0.5, 0.3};
  double start_yaw_deg{-20.0};  // yaw relative to facing the tag, deg (negative: left)
  double pixel_noise{0.3};      // corner pixel noise standard deviation, px, >= 0
  double min_tag_px{10.0};      // shortest tag edge a detector can find, px, >= 0
  QuadSettings quad{};
  LossSettings loss{};

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"scenario", "", Rule::any()}, s.scenario);
    v({"camera_mode", "", Rule::any()}, s.camera_mode);
    v({"dt", "s", Rule::range(1e-5, 0.05)}, s.dt);
    v({"duration", "s", Rule::range(1e-3, 86400)}, s.duration);
    v({"seed", "", Rule::ge(0)}, s.seed);
    v({"tag_height", "m", Rule::ge(0)}, s.tag_height);
    v({"start_offset", "m", Rule::any()}, s.start_offset);
    v({"start_yaw_deg", "deg", Rule::range(-180, 180)}, s.start_yaw_deg);
    v({"pixel_noise", "px", Rule::ge(0)}, s.pixel_noise);
    v({"min_tag_px", "px", Rule::ge(0)}, s.min_tag_px);
    v.section("quad", s.quad);
    v.section("loss", s.loss);
  }

  /// Physics steps per held command of `period` s: dt fitted to the period, at least one.
  /// The step actually integrated is period / physicsSteps(period), which can exceed dt by
  /// up to half (period = 1.49 dt gives one step of 1.49 dt); loadConfig's stability rule
  /// uses that step.
  int physicsSteps(double period) const {
    return std::max(1, static_cast<int>(std::lround(period / dt)));
  }
};

/// Ground truth logged with every frame.
struct Truth {
  Eigen::Vector3d p{Eigen::Vector3d::Zero()};  // body position, world NED, m
  double yaw{0.0};                             // rad
  double roll{0.0};
  double pitch{0.0};
  Eigen::Vector3d v_body{Eigen::Vector3d::Zero()};  // m/s
  bool tag_in_fov{false};
  bool corners_valid{false};  // the tag is in front of the camera (corners defined)
  features::Corners corners{
      features::zeroCorners()};  // noise-free corners, normalised, real (tilted) camera
};

/// One camera frame as the pipeline sees it.
struct SimFrame {
  double t{0.0};         // capture time, s
  bool detected{false};  // all four corners in front of the camera and in the image,
                         // every edge >= min_tag_px, and the frame not lost
                         // (dropout, occlusion)
  bool outlier{false};   // one corner was displaced (simulated false corner)
  features::Corners pixels{features::zeroCorners()};  // corners, px (with noise)
  double roll{0.0};                                   // attitude at capture (IMU), rad
  double pitch{0.0};
  Truth truth{};
};

class Simulator {
 public:
  /// @throws std::invalid_argument for unsupported settings (e.g. camera_mode render
  /// without the renderer) with a message naming the key.
  /// @param frame_period camera frame period = control period, s (> 0): the clock of the
  /// loss chain.
  Simulator(const SimSettings& sim, const features::TargetSettings& target,
            const features::CameraIntrinsics& intrinsics, const features::CameraMount& mount,
            double frame_period);

  /// Camera frame at the current time.
  SimFrame capture();
  /// Holds the body command u (vx, vy, vz, wz) for `duration` seconds of physics.
  void apply(const Eigen::Vector4d& u, double duration);

  /// Desired features for this scene (from the target's desired geometry).
  features::Desired desired() const;

 private:
  /// Normalised corners seen from body state s; false if a corner is not in front.
  bool projectCorners(const QuadState& s, features::Corners* normalized) const;

  SimSettings sim_;
  features::TargetSettings target_;
  features::CameraIntrinsics intrinsics_;
  features::CameraMount mount_;
  Eigen::Matrix3d w_R_tag_{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d w_t_tag_{Eigen::Vector3d::Zero()};
  Quadrotor quad_;
  std::mt19937_64 rng_;
  double t_{0.0};
  double frame_period_;
  bool burst_{false};      // Gilbert-Elliott state: in a dropout burst
  double burst_len_{0.0};  // s spent in the current burst
};

}  // namespace tcmpc::sim

namespace tcmpc::common {
template <>
struct EnumTable<sim::Scenario> {
  static constexpr std::array<EnumEntry<sim::Scenario>, 2> entries{
      {{sim::Scenario::kGate, "gate"}, {sim::Scenario::kLanding, "landing"}}};
};
template <>
struct EnumTable<sim::CameraMode> {
  static constexpr std::array<EnumEntry<sim::CameraMode>, 2> entries{
      {{sim::CameraMode::kGeometric, "geometric"}, {sim::CameraMode::kRender, "render"}}};
};
}  // namespace tcmpc::common
