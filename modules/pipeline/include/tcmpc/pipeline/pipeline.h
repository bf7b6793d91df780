// The one per-frame loop shared by `live`, `replay` and `simulate` (docs/design.md):
//   corners -> features -> (estimator) -> controller -> limiter -> command.
// Sources and sinks live outside; this class sees value types only.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/control/limiter.h"
#include "tcmpc/estimation/kalman_filter.h"
#include "tcmpc/features/features.h"

namespace tcmpc::pipeline {

/// What a source delivers for one camera frame.
struct Observation {
  double t{0.0};         // capture time, s (monotonic, from the run start)
  bool detected{false};  // the target's four corners were found
  features::Corners pixels{features::zeroCorners()};  // corners in tag order, px
  bool have_attitude{false};  // roll and pitch are known (simulator, PX4 ATTITUDE)
  double roll{0.0};           // rad
  double pitch{0.0};          // rad
  /// The command the recording says was sent at this frame (flown until the next one):
  /// our rawlogs carry it. (vx, vy, vz m/s, wz rad/s), yaw frame.
  std::optional<Eigen::Vector4d> u_flown;
  /// When this frame's command leaves, s on the clock of t (live: the steady clock when the
  /// frame is processed). With kf.latency per_frame the filter predicts the frame over its
  /// own age, command_t - t; unset (simulate, replay): over kf.latency_s.
  std::optional<double> command_t;
};

/// What the filter predicts the features' motion with (summary.json `kf_input`).
enum class KfInput {
  kCommands,  ///< the commands this pipeline sends: they are what flies (simulate, live)
  kFlown,     ///< the commands the recording flew (Observation::u_flown), not the replayed
              ///< controller's: a replay of one of our rawlogs
  kNone,      ///< no commands at all: the features' own rate (kf.model feature_rate); a
              ///< recording this controller did not fly, a hand-held camera
};

/// What went wrong at one frame (a value in the step record, never an exception). The
/// command of a faulty frame is hover (zero).
enum class Fault {
  kNone,
  kDegenerateCorners,     ///< the four corners make no polygon (or are non-finite)
  kNoInteraction,         ///< no interaction matrix: a_n <= 0 or the plane behind the camera
  kNonFiniteInteraction,  ///< the interaction matrix came out non-finite
  kSingularInteraction,   ///< the controller could not invert L_u (ibvs)
  kQpFailed,              ///< the controller's QP had no usable solution
  kNonFiniteCommand,      ///< the controller's output was non-finite (limiter)
  kInterrupted,           ///< the run was interrupted (SIGINT/SIGTERM) at this frame
};

/// The mission phase of a frame (mission.h decides it; without a mission every frame
/// after the first servoing one is kServo).
enum class Phase { kAcquire, kServo, kTraverse, kDone };

/// Everything decided at one frame (one row of steps.csv).
struct StepRecord {
  double t{0.0};  // s
  int frame{0};
  bool detected{false};   // a valid measurement of q was made this frame
  bool predicted{false};  // the command came from the estimator's prediction
  bool servoing{false};   // an error e was available and the controller ran
  bool hover{false};      // the command is hover (zero) because there was no error
  Eigen::Vector4d q{Eigen::Vector4d::Zero()};  // features used (m, m, m, rad)
  Eigen::Vector4d e{Eigen::Vector4d::Zero()};  // q - q*
  double e_norm{0.0};
  Eigen::Vector4d u_raw{Eigen::Vector4d::Zero()};  // controller output
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};      // sent after the limiter
  control::ControlOutput control{};
  bool limited{false};  // the limiter reduced the command
  Fault fault{Fault::kNone};
  Eigen::Vector4d z{Eigen::Vector4d::Zero()};  // the measured q (detected frames)
  Eigen::Matrix4d R{Eigen::Matrix4d::Zero()};  // its covariance given to the estimator
                                               // (zero without estimator or measurement)
  estimation::KfStatus kf_status{estimation::KfStatus::kNoMeasurement};
  double kf_trace{0.0};  // trace of the estimator covariance (0 without estimator)
  double nis{0.0};       // normalised innovation squared of this frame's measurement (0: none)
  // Its components over their predicted std, r_i / sqrt(S_ii) (NaN: no innovation).
  Eigen::Vector4d innovation{Eigen::Vector4d::Constant(std::numeric_limits<double>::quiet_NaN())};
  bool rejected{false};  // the estimator's gate rejected this frame's measurement
  bool lost{false};      // the estimator has declared the target lost: command is hover
  features::PlaneSource plane{features::PlaneSource::kNone};  // tag plane under the L_u the
                                                              // controller used (none: no L)
  Phase phase{Phase::kServo};
};

struct PipelineSettings {
  features::FeatureSettings features{};
  features::CameraIntrinsics intrinsics{};
  features::CameraMount mount{};
  features::Desired desired{};
  control::ControlSettings control{};
  control::LimiterSettings limiter{};
  bool use_kf{true};  // false: the paper's baselines (raw q, hover on a missing measurement)
  /// The filter predicts over the time between the observations' stamps (live: frames
  /// arrive when they arrive, and a dropped one is two periods), within [0.1, 10] control.ts;
  /// false: exactly control.ts per frame (simulate, replay).
  bool frame_times{false};
  /// kNone replaces kf.model with feature_rate; kFlown predicts with Observation::u_flown.
  KfInput kf_input{KfInput::kCommands};
  estimation::KfSettings kf{};
};

class Pipeline {
 public:
  /// @throws std::invalid_argument for settings that break their rules.
  explicit Pipeline(const PipelineSettings& settings);

  /// One frame: returns the command to send (record.u) and what led to it. Never throws
  /// for data values: every failure is a Fault in the record, with a hover command.
  StepRecord step(const Observation& obs);

  /// Makes `r` a hover with fault `why` and forgets the controller's warm start, as any
  /// hover does. step() uses it for each of its faults; a front end uses it on a record
  /// step() just returned (e.g. kInterrupted when the run is stopped).
  void forceHover(StepRecord& r, Fault why);

  /// The command that actually left at this frame, when a front end replaced record.u
  /// after step() (the mission's traverse and done phases): the estimator's next
  /// prediction moves the features with what the vehicle was told to fly, not with what
  /// the controller asked for (measured: predicting with the controller's command during
  /// the traverse pushed the NIS past 400 and rejected every frame of it).
  void commandSent(const Eigen::Vector4d& u);

  /// Forgets everything learnt from the frames so far (the filter's estimate, the held
  /// plane and shape, the controller's warm start), as a new pipeline of the same settings:
  /// the target changed (a course's next gate), and the old one's features would be wrong.
  void restart();

  const features::FeatureModel& featureModel() const { return model_; }
  /// L_u the controller was given at the last frame that produced a command (zero before).
  const Eigen::Matrix4d& lastInteraction() const { return L_prev_; }
  /// The tag plane of the last measurement (source kNone before the first one): L_u is
  /// built on it at that frame and, on the estimator's path, at the frames that follow
  /// until the next measurement.
  const features::PlaneEstimate& heldPlane() const { return plane_; }
  const control::Controller& controller() const { return *controller_; }
  const estimation::KalmanFilter& filter() const { return kf_; }

 private:
  PipelineSettings settings_;
  features::FeatureModel model_;
  std::unique_ptr<control::Controller> controller_;
  estimation::KalmanFilter kf_;
  int frame_{0};
  double t_prev_{0.0};  // stamp of the previous observation (frame_times)
  bool have_t_prev_{false};
  // Per-frame latency (kf.latency per_frame and a frame with command_t): the filter keys
  // the commands by their send times; t_send_ is this frame's, on the filter's clock.
  bool per_frame_{false};
  bool have_sent_{false};  // a command has left since the filter's clock started
  double t_send_{0.0};
  // The filter's clock at the last frame with a measurement (kf.detector_error_std).
  double t_last_measurement_{-std::numeric_limits<double>::infinity()};
  Eigen::Vector4d u_prev_{Eigen::Vector4d::Zero()};  // command sent at the last frame
  Eigen::Matrix4d L_prev_{Eigen::Matrix4d::Zero()};  // interaction used at the last frame
  features::Shape shape_{};                          // shape of the last measurement
  bool have_shape_{false};
  features::PlaneEstimate plane_{};  // tag plane of the last measurement
  // The last measured corners (level camera when levelled) and their q: the corner rows of
  // control.mpc.state_set = corners place this shape at the features the controller gets.
  features::Corners corners_{features::zeroCorners()};
  Eigen::Vector4d corners_q_{Eigen::Vector4d::Zero()};
  features::Corners measured_corners_{features::zeroCorners()};  // this frame's, if measured
  double focal_px_{1.0};             // sqrt(px py), for the plane's minimum size in px
  double roll_{0.0}, pitch_{0.0};    // attitude the corners were last levelled with, rad

  StepRecord decide(const Observation& obs);
  StepRecord& command(StepRecord& r, const Eigen::Vector4d& q, const Eigen::Matrix4d& L,
                      const features::Plane& plane);
  // state_set = corners: the last measured corners moved to the features q (shifted with
  // the centroid, scaled with a_n) as point features on `plane`.
  void addCorners(const Eigen::Vector4d& q, const features::Plane& plane,
                  control::ControlInput* in) const;
  // Keeps this frame's measured corners and m's q as the shape addCorners places (the
  // filter fused m, or there is no filter).
  void holdCorners(const features::Measurement& m);
  /// This frame's measurement of q from its corners (levelled when the attitude is known),
  /// and the tag plane and shape it gives; a degenerate polygon is r's fault.
  std::optional<features::Measurement> measure(const Observation& obs, StepRecord& r);
  /// The filter's prediction interval to this frame, s (control.ts, or the stamps').
  double frameDt(const Observation& obs);
  /// The filter's time update to this frame: predict() over kf.latency_s, or per frame
  /// with the last command at its send time and this frame's age.
  void predictToFrame(const Observation& obs);
  /// R of this frame's measurement into r.R; *m is dropped when R cannot be formed.
  /// With kf.detector_error_std, also widens the filter by the detector's slow error's
  /// change since the last measurement.
  void measurementNoise(const Observation& obs, std::optional<features::Measurement>* m,
                        StepRecord& r);
  StepRecord& commandOrHover(StepRecord& r, const features::Measurement& m,
                             const features::PlaneEstimate& plane);
  void hover(StepRecord& r);
};

}  // namespace tcmpc::pipeline

namespace tcmpc::common {
template <>
struct EnumTable<pipeline::KfInput> {
  using K = pipeline::KfInput;
  static constexpr std::array<EnumEntry<K>, 3> entries{
      {{K::kCommands, "commands"}, {K::kFlown, "flown"}, {K::kNone, "none"}}};
};
template <>
struct EnumTable<pipeline::Fault> {
  using F = pipeline::Fault;
  // The texts of the fault column of steps.csv.
  static constexpr std::array<EnumEntry<F>, 8> entries{
      {{F::kNone, ""},
       {F::kDegenerateCorners, "degenerate corner polygon"},
       {F::kNoInteraction, "no interaction matrix (a_n <= 0 or tag plane behind the camera)"},
       {F::kNonFiniteInteraction, "non-finite interaction matrix"},
       {F::kSingularInteraction, "singular interaction matrix"},
       {F::kQpFailed, "QP failed"},
       {F::kNonFiniteCommand, "non-finite controller output replaced by hover"},
       {F::kInterrupted, "interrupted: hover"}}};
};
}  // namespace tcmpc::common
