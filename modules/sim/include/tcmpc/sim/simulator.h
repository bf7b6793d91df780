// Closed-loop simulator: quadrotor + camera on a mount + AprilTag scene + seeded noise
// (docs/design.md). `geometric` mode projects the tag corners directly; every random
// draw comes from the one generator seeded at construction.
#pragma once

#include <visp3/core/vpImage.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"
#include "tcmpc/features/features.h"
#include "tcmpc/features/target.h"
#include "tcmpc/render/renderer.h"
#include "tcmpc/sim/quadrotor.h"

namespace tcmpc::sim {

/// Config section `sim.loss`: how detections degrade (docs/design.md). All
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

/// Config section `sim.gate`: the gate of the `gate` scenario. The tag stands on a board
/// `tag_behind` m behind the gate plane, centred in the opening, so that the alignment
/// that centres the tag centres the opening and the traverse flies straight through.
struct GateSettings {
  double opening_width{1.0};   // m, > 0
  double opening_height{1.0};  // m, > 0
  double frame{0.08};          // width of the posts and bars (in the gate plane), m, > 0
  double depth{0.08};          // their thickness along the gate's normal, m, [0, 1]: 0 draws
                               // a flat gate (the front faces only)
  double tag_behind{0.6};      // distance of the tag board behind the gate plane, m, >= 0
  double clearance{0.15};      // the vehicle's half size: a crossing counts when the body
                               // centre passes at least this far inside the opening, m
  bool tag{true};              // draw the tag and its board (false: the gate alone)
  Eigen::Vector3d rgb{0.95, 0.45, 0.10};  // the gate's colour, [0, 1] each

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"opening_width", "m", Rule::gt(0)}, s.opening_width);
    v({"opening_height", "m", Rule::gt(0)}, s.opening_height);
    v({"frame", "m", Rule::gt(0)}, s.frame);
    v({"depth", "m", Rule::range(0, 1)}, s.depth);
    v({"tag_behind", "m", Rule::range(0, 100)}, s.tag_behind);
    v({"clearance", "m", Rule::ge(0)}, s.clearance);
    v({"tag", "", Rule::any()}, s.tag);
    v({"rgb", "", Rule::range(0, 1)}, s.rgb);
  }
};

/// Config section `sim.scene`: what stands around the gate (render mode), drawn from the
/// scene's own generator (seeded by `seed`, not sim.seed: the room stays the same across
/// the seeds of a sweep).
struct SceneSettings {
  bool walls{false};         // a room: textured walls behind and beside the gate
  double room_depth{5.0};    // back wall this far behind the gate plane, m, > 0
  double room_width{8.0};    // side walls this far apart, m, > 0
  double room_height{4.0};   // m, > 0
  int distractors{0};        // rectangles on the walls and the ground (windows, doors,
                             // posters: aspect ratios away from the opening's), [0, 200]
  bool textured_ground{false};  // a blotched texture over the checker ground
  int seed{7};               // >= 0

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"walls", "", Rule::any()}, s.walls);
    v({"room_depth", "m", Rule::gt(0)}, s.room_depth);
    v({"room_width", "m", Rule::gt(0)}, s.room_width);
    v({"room_height", "m", Rule::gt(0)}, s.room_height);
    v({"distractors", "", Rule::range(0, 200)}, s.distractors);
    v({"textured_ground", "", Rule::any()}, s.textured_ground);
    v({"seed", "", Rule::ge(0)}, s.seed);
  }
};

/// Config section `sim.render`: the rendered camera's imperfections (docs/design.md),
/// each drawn from the simulator's image generator (seeded from sim.seed, separate from
/// the loss generator so that the loss pattern of a seed is the same in both modes).
struct RenderSettings {
  double noise_std{2.0};          // sensor noise, grey levels (0-255), [0, 50]
  double exposure_jitter{0.03};   // frame-to-frame gain change, relative std, [0, 0.5]
  double exposure_s{0.008};       // exposure time: the span motion blur averages over, s
  double blur_threshold_px{1.5};  // image motion during the exposure above which the frame
                                  // is blurred (sub-frame renders averaged), px, > 0
  int max_blur_renders{6};        // most sub-frame renders per blurred frame, [1, 32]

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"noise_std", "", Rule::range(0, 50)}, s.noise_std);
    v({"exposure_jitter", "", Rule::range(0, 0.5)}, s.exposure_jitter);
    v({"exposure_s", "s", Rule::range(0, 0.1)}, s.exposure_s);
    v({"blur_threshold_px", "px", Rule::gt(0)}, s.blur_threshold_px);
    v({"max_blur_renders", "", Rule::range(1, 32)}, s.max_blur_renders);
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
  kRender,     ///< draw images (MRPT, offscreen) for the real detector
};

/// Numbers per gate in sim.course: north, east, height, yaw_deg, size.
constexpr size_t kCourseFields = 5;

/// Config section `sim`.
struct SimSettings {
  Scenario scenario{Scenario::kGate};
  CameraMode camera_mode{CameraMode::kRender};
  double dt{0.005};        // physics step, s, [1e-5, 0.05]
  double duration{20.0};   // simulated time, s, > 0
  int seed{1};             // generator seed, >= 0
  double tag_height{1.5};  // gate: tag centre height above ground, m
  /// Start position of the body relative to the tag centre, tag-facing axes:
  /// (distance in front of the tag, lateral right, vertical down), m. For `landing`:
  /// (forward, right, height above the tag).
  Eigen::Vector3d start_offset{2.5, 0.5, 0.3};
  double start_yaw_deg{-20.0};  // yaw relative to facing the tag, deg (negative: left)
  /// Corner pixel noise standard deviation, px, [0, 100]. The geometric camera's filter
  /// is told it as kf.pixel_noise_std, so it keeps that key's ceiling (100 px).
  double pixel_noise{0.3};
  double min_tag_px{10.0};      // geometric mode: shortest tag edge a detector finds, px
  int latency_frames{0};        // camera latency in whole frames, [0, 30]
  /// A course of gates (gate scenario; empty: the one gate of sim.gate, in front of the
  /// tag at tag_height), flown in the order listed: five numbers per gate,
  /// [north, east, height, yaw_deg, size, ...]: the opening's centre (m north and east of
  /// the origin, m above the ground), the direction flown through it (deg from north,
  /// clockwise seen from above) and the side of its square opening (m). Every gate has
  /// sim.gate's bars and, when sim.gate.tag, a tag tag_behind m behind its plane;
  /// start_offset and start_yaw_deg are taken from the first gate.
  std::vector<double> course{};
  /// The light level at each gate of sim.course, in its order (empty: 1 everywhere): the
  /// rendered image's grey scaled by the level where the vehicle is along the course,
  /// linear between two gates' centres, the first gate's before it, the last's after it.
  /// Each in [0.2, 2]; one per gate.
  std::vector<double> light{};
  QuadSettings quad{};
  LossSettings loss{};
  GateSettings gate{};
  SceneSettings scene{};
  RenderSettings render{};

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
    v({"pixel_noise", "px", Rule::range(0, 100)}, s.pixel_noise);
    v({"min_tag_px", "px", Rule::ge(0)}, s.min_tag_px);
    v({"latency_frames", "", Rule::range(0, 30)}, s.latency_frames);
    v({"course", "", Rule::any()}, s.course);
    v.require(s.course.size() % kCourseFields == 0, "course",
              "must hold five numbers per gate: north, east, height, yaw_deg, size");
    bool course_sizes = true;
    for (size_t i = 0; i + kCourseFields <= s.course.size(); i += kCourseFields)
      course_sizes &= s.course[i + 2] > 0.0 && s.course[i + 4] > 0.0 &&
                      std::abs(s.course[i + 3]) <= 180.0;
    v.require(course_sizes, "course",
              "each gate needs height > 0, size > 0 and yaw_deg in [-180, 180]");
    v({"light", "", Rule::any()}, s.light);
    v.require(s.light.empty() || s.light.size() * kCourseFields == s.course.size(), "light",
              "must be empty or hold one level per gate of sim.course");
    bool light_levels = true;
    for (double l : s.light) light_levels &= l >= 0.2 && l <= 2.0;
    v.require(light_levels, "light", "each level must be in [0.2, 2]");
    v.section("quad", s.quad);
    v.section("loss", s.loss);
    v.section("gate", s.gate);
    v.section("scene", s.scene);
    v.section("render", s.render);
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
  double yaw_rate{0.0};                             // rad/s
  bool tag_in_fov{false};
  bool corners_valid{false};  // the tag is in front of the camera (corners defined)
  features::Corners corners{
      features::zeroCorners()};  // noise-free corners, normalised, real (tilted) camera
};

/// One camera frame as the pipeline sees it.
struct SimFrame {
  double t{0.0};           // capture time, s (older than now by the camera latency)
  bool detected{false};    // geometric mode: all four corners in front of the camera and in
                           // the image, every edge >= min_tag_px, and the frame not lost
  bool lost{false};        // a dropout burst or an occlusion hides the tag (both modes; in
                           // render mode the front end discards the detection)
  bool outlier{false};     // one corner is displaced (simulated false corner)
  int outlier_corner{-1};  // which one, and by how much (px), for the render front end
  Eigen::Vector2d outlier_shift{Eigen::Vector2d::Zero()};
  features::Corners pixels{features::zeroCorners()};    // geometric mode: corners, px
  std::shared_ptr<const vpImage<unsigned char>> image;  // render mode: the camera image
  int blur_renders{0};  // render mode: sub-frame renders averaged (0: sharp)
  double roll{0.0};     // attitude at capture (IMU), rad
  double pitch{0.0};
  Truth truth{};  // the vehicle now (at the command time)
  /// Noise-free corners of this image (normalised, real camera) at its capture time: the
  /// truth its measurement is compared with (equal to truth.corners without latency).
  bool capture_corners_valid{false};
  features::Corners capture_corners{features::zeroCorners()};
};

/// One gate of the scene in the world: the frame of its opening (columns: the direction
/// flown through, right, down; NED) and the opening's centre and size.
struct GatePose {
  Eigen::Matrix3d w_R{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d centre{Eigen::Vector3d::Zero()};  // m, NED
  double yaw{0.0};                                  // rad
  double width{1.0}, height{1.0};                   // opening, m
  Eigen::Vector3d forward() const { return w_R.col(0); }
};

/// Where the vehicle passed the gate plane (gate scenario).
struct GateCrossing {
  double t{0.0};         // s
  double lateral{0.0};   // body centre east of the opening centre at the crossing, m
  double vertical{0.0};  // body centre below the opening centre, m
  bool inside{false};    // inside the opening by at least the clearance
};

class Simulator {
 public:
  /// @throws std::invalid_argument for unsupported settings (e.g. a scenario on the wrong
  /// mount, render mode without a tag pattern) with a message naming the key;
  /// std::runtime_error when the renderer cannot open its EGL context.
  /// @param frame_period camera frame period = control period, s (> 0): the clock of the
  /// loss chain.
  /// @param pattern render mode: the tag's printed bitmap (cells, border, pixels; its
  /// size and pose are the simulator's)
  /// @param more_patterns render mode, a course: the bitmaps of the tags on the second,
  /// third, ... gate (missing ones: `pattern` again)
  /// @param context render mode: the offscreen context to draw into (of the intrinsics'
  /// size); null: the renderer opens its own
  Simulator(const SimSettings& sim, const features::TargetSettings& target,
            const features::CameraIntrinsics& intrinsics, const features::CameraMount& mount,
            double frame_period, const render::Tag* pattern = nullptr,
            const std::vector<render::Tag>& more_patterns = {},
            std::shared_ptr<render::OffscreenContext> context = nullptr);
  ~Simulator();
  Simulator(Simulator&&) noexcept;

  /// Camera frame at the current time.
  SimFrame capture();
  /// Holds the body command u (vx, vy, vz, wz) for `duration` seconds of physics.
  void apply(const Eigen::Vector4d& u, double duration);

  /// Desired features for this scene (from the target's desired geometry).
  features::Desired desired() const;

  /// The vehicle now (the simulated autopilot reports it), and the simulated time, s.
  const QuadState& state() const { return quad_.state(); }
  Eigen::Vector3d bodyVelocity() const { return quad_.bodyVelocity(); }
  double time() const { return t_; }

  /// The first time the body centre passed the (first) gate's plane, if it has.
  const std::optional<GateCrossing>& gateCrossing() const { return crossings_.front(); }
  /// The same for every gate of the course, in its order (one entry without a course).
  const std::vector<std::optional<GateCrossing>>& gateCrossings() const { return crossings_; }
  /// The gates of the scene (sim.course, or the one gate), world NED.
  const std::vector<GatePose>& gates() const { return gates_; }
  /// The gate whose target the camera servos on (its tag or its opening): 0 at the start;
  /// the mission moves it on. Crossings are watched for it and the gates before it.
  size_t activeGate() const { return active_; }
  /// @throws std::out_of_range for an index past the course.
  void setActiveGate(size_t i);
  /// The gates of a configuration: sim.course's, or the one of sim.gate.
  static std::vector<GatePose> gatePoses(const SimSettings& sim);

  /// The scene the render mode draws (gate or landing pad, tag, ground, sim.scene's room
  /// and distractors), world NED.
  static render::Scene sceneFor(const SimSettings& sim, const features::TargetSettings& target,
                                const render::Tag& pattern,
                                const std::vector<render::Tag>& more_patterns = {});
  /// The gates' posts and bars (gate scenario), world NED.
  static std::vector<render::Box> gateBoxes(const SimSettings& sim);
  /// sim.scene's walls (textured planes) and distractors (boxes) into `scene`.
  static void addRoom(const SimSettings& sim, render::Scene* scene);
  /// The inner corners of the (first) opening's front face in the target's order
  /// (top-left, top-right, bottom-right, bottom-left seen from the approach), world NED, m.
  static std::array<Eigen::Vector3d, 4> openingCorners(const SimSettings& sim);
  /// The light level at `p` (world NED, m) along the gates' centres (sim.light; 1 when
  /// empty): the level of the nearest point of the path from gate to gate, linear along
  /// each leg.
  static double lightLevel(const std::vector<GatePose>& gates, const std::vector<double>& light,
                           const Eigen::Vector3d& p);
  /// The same for gate g (depth: sim.gate.depth).
  static std::array<Eigen::Vector3d, 4> openingCorners(const GatePose& g, double depth);
  /// The tag's pose on gate g: tag_behind m behind its plane, facing the approach.
  static void tagPoseOn(const GatePose& g, double tag_behind, Eigen::Matrix3d* w_R_tag,
                        Eigen::Vector3d* w_t_tag);

 private:
  /// Normalised corners seen from body state s; false if a corner is not in front.
  bool projectCorners(const QuadState& s, features::Corners* normalized) const;
  /// Camera pose of body state s, world NED.
  void cameraPose(const QuadState& s, Eigen::Matrix3d* w_R_c, Eigen::Vector3d* w_p_c) const;
  /// Renders the image of the current state (blur, exposure, noise) into f.
  void renderInto(SimFrame* f);
  /// Advances the burst-loss chain by one frame (u_chain: this frame's uniform draw) and
  /// says whether the tag is hidden now (a burst or an occlusion window).
  bool lostThisFrame(double u_chain);
  /// The frame the camera delivers now: `f` itself, or the one sim.latency_frames ago.
  SimFrame delivered(SimFrame f);
  /// Records gate `gate`'s crossing when the body centre passed its plane between
  /// `before` and `after` (one physics step of dt from time t).
  void watchCrossing(size_t gate, const Eigen::Vector3d& before, const Eigen::Vector3d& after,
                     double t, double dt);
  /// The state tau seconds earlier along the velocity and yaw rate (exposure sub-frames).
  static QuadState movedBack(const QuadState& s, double tau);

  SimSettings sim_;
  features::TargetSettings target_;
  features::CameraIntrinsics intrinsics_;
  features::CameraMount mount_;
  Eigen::Matrix3d w_R_tag_{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d w_t_tag_{Eigen::Vector3d::Zero()};  // the target's centre (tag or opening)
  std::array<Eigen::Vector3d, 4> target_corners_{};   // world NED, in the target's order
  Quadrotor quad_;
  std::mt19937_64 rng_;
  double t_{0.0};
  double frame_period_;
  bool burst_{false};             // Gilbert-Elliott state: in a dropout burst
  double burst_len_{0.0};         // s spent in the current burst
  std::deque<SimFrame> delayed_;  // frames captured but not yet delivered (latency)
  std::vector<GatePose> gates_;
  size_t active_{0};
  std::vector<std::optional<GateCrossing>> crossings_;  // one per gate
  // render mode
  std::unique_ptr<render::Renderer> renderer_;
  std::mt19937_64 image_rng_;
  std::vector<float> noise_table_;  // unit-normal samples; each frame reads a random window
  vpImage<unsigned char> scratch_;
  std::vector<float> accumulator_;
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
