// Linear Kalman filter on the image-moment features q = (x_n, y_n, a_n, theta)
// (paper Sec. 2.3, docs/filter.md). Pure maths: time enters as `ts` arguments, there is
// no clock, no I/O and no heap allocation after construction (fixed-size Eigen types).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"

namespace tcmpc::estimation {

/// Prediction model of the filter (config `kf.model`).
enum class KfModel {
  kInput,       ///< q moves with the commands through the vehicle model (flown commands)
  kRandomWalk,  ///< q(k) = q(k-1) (the paper's A = I)
  kFeatureRate, ///< no commands: q moves at its own rate, estimated from the accepted
                ///< estimates (constant velocity in feature space, docs/filter.md)
};

/// How old an image is when its command leaves (config `kf.latency`).
enum class KfLatency {
  kFixed,     ///< always latency_s
  kPerFrame,  ///< the frame's own age where its capture and send times are known (live);
              ///< latency_s for a frame without them (simulate, replay)
};

/// Where the measurement covariance R comes from (config `kf.measurement_noise`).
enum class MeasurementNoise {
  kPixels,  ///< R = sigma_px^2 J J', J = d q / d corner pixels at this frame (docs/filter.md)
  kFixed,   ///< R = diag(measurement_noise_std^2), the same at every frame
};

/// How the filter models the velocity-tracking error (config `kf.tracking_error`).
enum class TrackingError {
  kWhite,        ///< white, frame to frame: Q = ts^2 L_u diag(velocity_noise_std^2) L_u'
  kGaussMarkov,  ///< a state: first-order Gauss-Markov per input (docs/filter.md)
};

/// Settings of the feature Kalman filter, config section `kf`. Units of q are
/// (m, m, m, rad) as elsewhere (x_n, y_n, a_n are normalised moments scaled by Z*).
///
/// The filter predicts with a model of the vehicle, not with the command alone: the
/// vehicle's velocity follows the command through a first-order lag per input,
///   v(t) = u + (v0 - u) exp(-t / tau_i),   tau = velocity_lag_s,
/// and q moves by L_u times the integral of v (tau_i = 0: the command is flown at once,
/// q += ts L_u u). What that model misses is the velocity-tracking error v_true - v_model;
/// its std per input, velocity_noise_std, is the process noise:
///   Q(ts) = ts^2 L_u diag(velocity_noise_std^2) L_u' + ts diag(process_noise_std^2),
/// the second term a small random walk of the features for the rest (lever arm, depth
/// error of L_u, target motion). Both are physical, measured from a flight log with
/// scripts/kf_calibrate.py (commanded against true velocity); the defaults are that fit
/// for the simulator's PX4-like velocity loop.
struct KfSettings {
  /// input: q moves with the modelled velocity; random_walk: q(k) = q(k-1) (paper, A = I).
  KfModel model{KfModel::kInput};
  /// feature_rate model: the time over which the features' rate and the spread of its
  /// changes are averaged, s, [0.01, 10].
  double rate_time_s{0.3};
  /// feature_rate model: std of the rate's frame-to-frame change before the data say
  /// otherwise, (m, m, m, rad)/s, [1e-9, 1e3]; replaced as the rate is measured.
  Eigen::Vector4d rate_std{0.05, 0.05, 0.05, 0.1};
  /// Closed-loop velocity time constants of the vehicle (vx, vy, vz, wz), s, [0, 10].
  Eigen::Vector4d velocity_lag_s{0.57, 0.54, 0.38, 0.15};
  /// Std of the white velocity-tracking error, (m/s, m/s, m/s, rad/s), [0, 1e3]: with
  /// tracking_error white all of it (the fit of the lag model); with gauss_markov what is
  /// white besides the state b (the default: 0, nothing; the white model's fit is 0.077,
  /// 0.061, 0.015, 0.001, docs/filter.md).
  Eigen::Vector4d velocity_noise_std{0.0, 0.0, 0.0, 0.0};
  /// gauss_markov (model input only): the velocity-tracking error b is part of the
  /// state, b' = -b / T + white noise, and q moves by L_u int (v_model + b) dt. The error
  /// grows with what the lag model has still to follow (the vehicle accelerating), so b's
  /// level is sigma_i^2 = tracking_error_std_i^2 + (tracking_error_gain_i (u_i - v_i))^2,
  /// v the model's velocity; velocity_noise_std is then what is white besides it.
  /// gauss_markov is the default (with the detector's slow error, the adaptive noise and
  /// the gate below it meets the innovation targets on both cameras, docs/filter.md);
  /// white: the error is white noise of std velocity_noise_std.
  TrackingError tracking_error{TrackingError::kGaussMarkov};
  /// Correlation time T of the tracking error per input (vx, vy, vz, wz), s, [1e-3, 100].
  Eigen::Vector4d tracking_error_time_s{1.0, 1.0, 1.0, 0.5};
  /// Its std per input at rest (the command followed), (m/s, m/s, m/s, rad/s), [0, 1e3].
  /// Default calibrated on the innovations of rendered flights (docs/filter.md).
  Eigen::Vector4d tracking_error_std{0.002, 0.002, 0.001, 0.0002};
  /// Its growth with the command not yet followed, |u_i - v_i|, per input, [0, 100].
  Eigen::Vector4d tracking_error_gain{0.6, 0.5, 0.6, 0.05};
  /// Model input: std of the predicted motion's relative error, [0, 10]: the prediction
  /// L_u int v dt is off in proportion to itself (L_u's depth, the lever arm, the image's
  /// exposure instant), so each component's process noise gains (motion_noise_fraction
  /// dx_i)^2. 0: none; default 0.15 (calibrated on the innovations, docs/filter.md).
  double motion_noise_fraction{0.15};
  /// Innovation-based adaptive noise (docs/filter.md), s, [0, 100]; 0: off (default 0.3).
  /// Each component's S_ii is scaled by a factor lambda_i that the accepted updates'
  /// normalised innovations steer so that their mean square is 1 (a stochastic
  /// approximation): log lambda_i += g (min(nu_i^2, 9) - 1) per accepted update,
  /// g = 1 - exp(-frame period / adaptive_noise_time_s). lambda_i > 1 adds
  /// (lambda_i - 1) S_ii to P_ii (process noise the model lacked: a manoeuvre),
  /// lambda_i < 1 scales R's component by it (the detector's error smaller than modelled:
  /// the hover). A rejected measurement does not steer it, so an outlier cannot widen the
  /// gate.
  double adaptive_noise_time_s{0.3};
  /// The most the adaptation widens S, as a factor of the model's, [1, 1e3].
  double adaptive_noise_max{5.0};
  /// The most it narrows S, as a factor of the model's, [1e-3, 1].
  double adaptive_noise_min{0.01};
  /// Random-walk density of the features, std accumulated over 1 s,
  /// (m, m, m, rad)/sqrt(s), [1e-9, 1e3] (see fields()).
  /// Calibrated on the innovations with the tracking error as a state (docs/filter.md;
  /// the white model's was 0.003, 0.003, 0.003, 0.01).
  Eigen::Vector4d process_noise_std{0.0001, 0.0001, 0.0001, 0.003};
  /// pixels (default): R from the corner noise at each frame; fixed: measurement_noise_std.
  MeasurementNoise measurement_noise{MeasurementNoise::kPixels};
  /// Corner noise std per pixel axis the pixels model assumes, px, [1e-3, 100].
  /// Default: the white part of the rendered camera's detector error, calibrated on the
  /// innovations of rendered flights beside its slow part detector_error_std
  /// (docs/filter.md; the median measurement NEES against the truth gives 0.072 px for
  /// both together, mostly the image's exposure instant); a real camera's is larger, so
  /// calibrate it. The simulator's geometric mode replaces it with sim.pixel_noise.
  double pixel_noise_std{0.025};
  /// Per-feature factor of the pixels model's R, (x_n, y_n, a_n, theta), [1e-3, 100]:
  /// R = sigma_px^2 D J J' D, D = diag(pixel_noise_scale). Ones are independent corner
  /// errors (the geometric camera, which replaces it with ones). The rendered detector's
  /// corner errors are not independent (its edges move together with the blur, which
  /// shifts the area more than the centroid and the angle): its factors are calibrated on
  /// the innovations of rendered flights (docs/filter.md, scripts/kf_calibrate.py).
  Eigen::Vector4d pixel_noise_scale{0.5, 0.9, 1.1, 1.0};
  /// The detector's slow corner error, px, [0, 100]: a first-order Gauss-Markov process
  /// per corner of this std and correlation time detector_error_time_s, on top of the
  /// white pixel_noise_std. The filter estimates the measured features q + d, so d's
  /// change since the last measurement, var (1 - exp(-2 gap / T)) through the same
  /// D J J' D, is process noise of the update (docs/filter.md). 0: the corner error is
  /// white (the geometric camera, which sets it to 0). Default: the rendered detector's,
  /// calibrated on its innovations (docs/filter.md).
  double detector_error_std{0.045};
  /// Its correlation time, s, [1e-3, 100].
  double detector_error_time_s{0.3};
  /// Measurement noise std of the fixed model, R = diag(r_i^2), (m, m, m, rad), [1e-9, 1e3].
  Eigen::Vector4d measurement_noise_std{0.01, 0.01, 0.02, 0.03};
  /// Fixed model only: std of the estimate right after (re-)initialisation,
  /// P0 = diag(p_i^2), (m, m, m, rad), [1e-9, 1e3]. The pixels model starts from the R of
  /// the initialising measurement (the posterior of one measurement under a flat prior).
  Eigen::Vector4d initial_std{0.01, 0.01, 0.02, 0.03};
  /// Age of the image when its command is sent (capture to command), s, [0, 0.5]: the
  /// filter's state is the features at capture time, and the controller is given them
  /// predicted forward over latency_s with the commands sent since (docs/design.md).
  double latency_s{0.0};
  /// per_frame: a frame whose age is known (live: its capture stamp and the time its
  /// command leaves) is predicted over that age, with the commands keyed by the times they
  /// left, and latency_s is not used for it; fixed: latency_s for every frame
  /// (docs/filter.md). Frames without a known age are the same under both.
  KfLatency latency{KfLatency::kPerFrame};
  /// Gate on NIS = r' S^-1 r: a measurement with NIS > nis_gate is rejected. > 0.
  /// 13.28 is chi-square(4)'s 99 %; the rendered detector's clean errors are heavier
  /// tailed (with the adaptive noise, the clean detections a gate of 40 rejected had NIS
  /// 40-122; the planted 40 px outliers' smallest was 3383), so the default 80 admits
  /// most of the tails and keeps the outliers out (docs/filter.md).
  double nis_gate{80.0};
  /// Coasting time (no accepted measurement) after which lost() is true, s, >= 0.
  /// 0 = lost on the first frame without an accepted measurement.
  double max_coast_s{0.5};
  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    // The filter squares these (P, Q, R are variances) and sums them over the run: a std
    // of 1e300 overflows P to inf (kf_trace inf, every measurement rejected), one of 1e-300
    // underflows R and P0 to 0 (S singular). The features are metres and radians of order
    // 1: 1e-9 .. 1e3 keeps every square far inside double range and admits any real filter.
    const Rule std_rule = Rule::range(1e-9, 1e3);
    v({"model", "", Rule::any()}, s.model);
    v({"rate_time_s", "s", Rule::range(0.01, 10)}, s.rate_time_s);
    v({"rate_std", "m/s, m/s, m/s, rad/s", std_rule}, s.rate_std);
    v({"velocity_lag_s", "s, s, s, s", Rule::range(0, 10)}, s.velocity_lag_s);
    v({"velocity_noise_std", "m/s, m/s, m/s, rad/s", Rule::range(0, 1e3)}, s.velocity_noise_std);
    v({"tracking_error", "", Rule::any()}, s.tracking_error);
    v({"tracking_error_time_s", "s, s, s, s", Rule::range(1e-3, 100)}, s.tracking_error_time_s);
    v({"tracking_error_std", "m/s, m/s, m/s, rad/s", Rule::range(0, 1e3)}, s.tracking_error_std);
    v({"tracking_error_gain", "", Rule::range(0, 100)}, s.tracking_error_gain);
    v({"motion_noise_fraction", "", Rule::range(0, 10)}, s.motion_noise_fraction);
    v({"adaptive_noise_time_s", "s", Rule::range(0, 100)}, s.adaptive_noise_time_s);
    v({"adaptive_noise_max", "", Rule::range(1, 1e3)}, s.adaptive_noise_max);
    v({"adaptive_noise_min", "", Rule::range(1e-3, 1)}, s.adaptive_noise_min);
    v({"process_noise_std", "m/sqrt(s), m/sqrt(s), m/sqrt(s), rad/sqrt(s)", std_rule},
      s.process_noise_std);
    v({"measurement_noise", "", Rule::any()}, s.measurement_noise);
    v({"pixel_noise_std", "px", Rule::range(1e-3, 100)}, s.pixel_noise_std);
    v({"pixel_noise_scale", "", Rule::range(1e-3, 100)}, s.pixel_noise_scale);
    v({"detector_error_std", "px", Rule::range(0, 100)}, s.detector_error_std);
    v({"detector_error_time_s", "s", Rule::range(1e-3, 100)}, s.detector_error_time_s);
    v({"measurement_noise_std", "m, m, m, rad", std_rule}, s.measurement_noise_std);
    v({"initial_std", "m, m, m, rad", std_rule}, s.initial_std);
    v({"latency_s", "s", Rule::range(0, 0.5)}, s.latency_s);
    v({"latency", "", Rule::any()}, s.latency);
    v({"nis_gate", "", Rule::gt(0)}, s.nis_gate);
    v({"max_coast_s", "s", Rule::ge(0)}, s.max_coast_s);
  }
};

/// What `update()` did with this frame's measurement.
enum class KfStatus {
  kNoMeasurement,  ///< no detection this frame: the estimate is the prediction (coasting)
  kAccepted,       ///< NIS <= nis_gate: measurement fused (Joseph-form update)
  kRejected,       ///< NIS > nis_gate (or a non-finite measurement): not fused; held as
                   ///< the candidate (see below)
  kPending,        ///< uninitialised or lost: held as the candidate, waiting for a second
                   ///< measurement that agrees with it
  kInitialized,    ///< uninitialised or lost, and z agrees with the candidate: x = z, P = P0
  kReinitialized,  ///< gated out, but z agrees with the previous gated-out measurement: the
                   ///< prediction has drifted (or the target moved): x = z, P = P0
};

/// "no_measurement", "accepted", "rejected", "pending", "initialized", "reinitialized".
const char* toString(KfStatus s);

/// The step's measurement went into the state: fused (accepted) or (re)started it.
inline bool fusedMeasurement(KfStatus s) {
  return s == KfStatus::kAccepted || s == KfStatus::kInitialized ||
         s == KfStatus::kReinitialized;
}

/// Result of one `update()` (or `step()`).
struct KfResult {
  KfStatus status{KfStatus::kNoMeasurement};
  /// Normalised innovation squared r' S^-1 r against the prediction; NaN when no
  /// innovation was formed (no measurement, not yet initialised, non-finite z).
  double nis{std::numeric_limits<double>::quiet_NaN()};
  /// The innovation's components each over their predicted std, r_i / sqrt(S_ii)
  /// (whitened per component: variance 1 and no correlation from frame to frame when the
  /// models are right); NaN when NIS is.
  Eigen::Vector4d innovation{Eigen::Vector4d::Constant(std::numeric_limits<double>::quiet_NaN())};
  double trace_p{0.0};                                // trace of P after the step
  Eigen::Vector4d estimate{Eigen::Vector4d::Zero()};  // x after the step, (m, m, m, rad)
  bool coasting{false};                               // see KalmanFilter::coasting()
  bool lost{true};                                    // see KalmanFilter::lost()
};

/// The variance a Gauss-Markov error of stationary standard deviation `std_dev` and time
/// constant `time_s` gains over `gap` seconds, what it decorrelates in that time:
/// std_dev^2 (1 - exp(-2 gap / time_s)); 0 over no gap, all of std_dev^2 after a long one.
double gaussMarkovDrift(double std_dev, double time_s, double gap);

/// Kalman filter with A = I, C = I on q (paper Sec. 2.3, docs/filter.md):
///   predict:  x(k|k-1) = x(k-1|k-1) + L_u int v dt   (model "input", v the vehicle model
///             of KfSettings; 0 for "random_walk"),  P(k|k-1) = P(k-1|k-1) + Q(ts)
///   update:   r = z - x (theta component wrapped to (-pi, pi]),  S = P + R,
///             NIS = r' S^-1 r,  K = P S^-1,  x += K r,
///             P = (I - K) P (I - K)' + K R K'   (Joseph form, then symmetrised).
/// Intermittent measurements: call `predict()` every frame and `update()` with the
/// detection or std::nullopt. Before the first measurement the filter is uninitialised
/// (lost() is true).
///
/// Latency: the state is q at the capture time of the images, latency_s behind the
/// commands. predict() moves it over the frame period with the commands that were active
/// then (kept in a short history, allocated at construction), and commandEstimate() is
/// it predicted over the latency with the commands sent since: what the controller uses.
/// With kf.latency per_frame and each frame's age known, commandSent(), predictCapture()
/// and commandEstimateAt() do the same with each command keyed by the time it left and
/// each frame predicted over its own age (use one set or the other in a filter's life).
///
/// No single measurement ever (re)starts the filter, so that one outlier (a false corner)
/// can neither initialise it nor throw it off: a measurement that cannot be fused (the
/// filter is uninitialised or lost, or the measurement fails the gate) is held as the
/// *candidate*, predicted forward like the state (covariance R + accumulated Q). The next
/// measurement that fails the gate, or arrives while uninitialised or lost, but agrees
/// with the candidate (chi-square on their difference below nis_gate) restarts the filter
/// on it. An isolated outlier is rejected; a persistent jump (the prediction drifted while
/// coasting, the target moved) is adopted one frame later. When the features move at a
/// rate the commands do not explain (replaying a recording made in flight, where the
/// vehicle's motion is not our commands'; the target moving), no two measurements agree:
/// then a third that lies on the line through the last two (constant rate, within their
/// noise) restarts the filter.
class KalmanFilter {
 public:
  /// The oldest frame age the per-frame history covers, s (the range of latency_s): the
  /// commands of an older frame's interval that fell out of it move nothing.
  static constexpr double kMaxFrameAge = 0.5;

  /// @param frame_period_s the shortest time between predict() calls the caller will make,
  /// s, > 0: the command history is sized to cover latency_s at that rate (the pipeline
  /// passes control.ts), or with kf.latency per_frame kMaxFrameAge plus ten frame periods.
  /// Calls closer together than that shorten the covered latency.
  /// @throws std::invalid_argument naming every field of `settings` that breaks its rule
  /// (messages prefixed "kf."), or a frame_period_s that is not > 0.
  explicit KalmanFilter(const KfSettings& settings, double frame_period_s = 1e-3);

  /// Time update over `ts` seconds: u_prev = (vx, vy, vz, wz) (m/s, rad/s) is the command
  /// sent at the start of that interval and L_u_prev the interaction matrix it was
  /// computed with (de/dt = L_u v). The vehicle model and the coasting clock advance by ts
  /// even while the filter is uninitialised. ts <= 0 or non-finite: nothing happens.
  /// Non-finite u_prev or L_u_prev: recorded as a zero command that moves nothing.
  /// @return true if the input model moved the state (over the interval latency_s behind,
  /// so with latency it is the older commands that count).
  bool predict(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev, double ts);

  /// Measurement update with this frame's features z = q (m, m, m, rad), or std::nullopt
  /// when there was no detection, with the fixed R of the settings. Gate, reacquisition
  /// and loss policy: see KfStatus.
  KfResult update(const std::optional<Eigen::Vector4d>& z);
  /// The same with this measurement's covariance R (symmetric positive definite, e.g.
  /// sigma_px^2 J J'); a non-finite R rejects the measurement.
  KfResult update(const std::optional<Eigen::Vector4d>& z, const Eigen::Matrix4d& R);

  /// Per-frame latency (docs/filter.md), the counterpart of predict() when each frame's
  /// age is known. The clock is the filter's own, time(): the capture time of the state.
  /// commandSent(): the command u, computed with L_u, left at t_sent (on that clock: the
  /// capture time of its frame plus that frame's age); it is flown from t_sent until the
  /// next one's t_sent. A t_sent before the last one's is taken as the last one's (the
  /// commands left in order), a non-finite one as time(). Non-finite u or L_u: recorded as
  /// a zero command.
  void commandSent(const Eigen::Vector4d& u, const Eigen::Matrix4d& L_u, double t_sent);
  /// Time update to the next frame's capture, ts after the last: the state moves with the
  /// commands that were flown in between, by their send times (a command that left after
  /// this capture does not move it). ts <= 0 or non-finite: nothing happens.
  /// @return true if the state moved.
  bool predictCapture(double ts);
  /// The state predicted to t (>= time(): the send time of the next command) with the
  /// commands sent before t; estimate() for t <= time().
  Eigen::Vector4d commandEstimateAt(double t) const;
  /// The vehicle model's velocity at t, from the commands sent before t.
  Eigen::Vector4d modelVelocityAt(double t) const;
  /// Capture time of the state on the filter's clock (the sum of the ts predicted), s.
  double time() const { return t_now_; }

  /// predict(u_prev, L_u_prev, ts) then update(z).
  KfResult step(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev, double ts,
                const std::optional<Eigen::Vector4d>& z);

  /// Forgets the state: uninitialised, lost() true. The vehicle model and the command
  /// history are kept (the vehicle did not stop).
  void reset();

  /// Widens the prediction by Q (symmetric, positive semi-definite): noise that moves
  /// what is measured but not the vehicle's features, the detector's slow error since the
  /// last measurement (KfSettings::detector_error_std). Before update(); the held
  /// candidates widen too. A non-finite Q is ignored.
  void addMeasurementDrift(const Eigen::Matrix4d& Q);

  /// Q(ts) of KfSettings for the interaction matrix L_u.
  Eigen::Matrix4d processNoise(const Eigen::Matrix4d& L_u, double ts) const;
  /// R = diag(measurement_noise_std^2), the fixed model's measurement covariance.
  const Eigen::Matrix4d& measurementNoise() const { return R_; }

  /// The state: q at the capture time of the last image (m, m, m, rad).
  const Eigen::Vector4d& estimate() const { return x_; }
  /// The state predicted over latency_s with the commands sent since the capture: q at
  /// the time the next command leaves (equal to estimate() when latency_s = 0).
  Eigen::Vector4d commandEstimate() const;
  /// The vehicle model's velocity now (m/s, m/s, m/s, rad/s).
  const Eigen::Vector4d& modelVelocity() const { return v_model_; }
  /// gauss_markov: the estimated velocity-tracking error, true minus modelled velocity
  /// (m/s, m/s, m/s, rad/s); zero otherwise.
  const Eigen::Vector4d& trackingError() const { return b_; }
  /// feature_rate model: the features' estimated rate dq/dt, (m, m, m, rad)/s.
  const Eigen::Vector4d& featureRate() const { return rate_; }
  const Eigen::Matrix4d& covariance() const { return P_; }
  /// adaptive_noise_time_s: the factor lambda_i each S_ii is widened by (ones when off).
  Eigen::Vector4d noiseScale() const { return log_scale_.array().exp(); }
  bool initialized() const { return initialized_; }
  /// Initialised and no measurement accepted since the last predict() with ts > 0.
  bool coasting() const { return initialized_ && since_accept_s_ > 0.0; }
  /// Not initialised, or coasting for at least max_coast_s (1 ns tolerance for summed frame
  /// periods). Measurements are then held until two agree (see the class comment).
  bool lost() const;
  /// Time since the last accepted (or initialising) measurement, s.
  double timeSinceMeasurement() const { return since_accept_s_; }
  const KfSettings& settings() const { return settings_; }

 private:
  /// One command of the history: u sent at t0 for dt seconds, with L_u, while the vehicle
  /// model's velocity was v0 at t0. commandSent()'s newest segment is open (dt infinite).
  struct Segment {
    double t0{0.0};
    double dt{0.0};
    Eigen::Vector4d u{Eigen::Vector4d::Zero()};
    Eigen::Vector4d v0{Eigen::Vector4d::Zero()};
    Eigen::Matrix4d L{Eigen::Matrix4d::Zero()};
  };
  /// L_u int_a^b v dt over the history (times on the clock of t_now_); the part of
  /// [a, b] before the oldest kept segment moves nothing.
  Eigen::Vector4d motion(double a, double b) const;
  Eigen::Vector4d segmentIntegral(const Segment& s, double a, double b) const;
  /// The newest kept segment that started at or before t (nullptr: none).
  const Segment* segmentAt(double t) const;
  /// Moves the state and the held candidates by dx with process noise Q over ts.
  /// (gauss_markov: L the interaction and lead = u - v_model of the interval.)
  bool applyMotion(const Eigen::Vector4d& dx, const Eigen::Matrix4d& Q, double ts,
                   const Eigen::Matrix4d& L, const Eigen::Vector4d& lead);
  /// gauss_markov: L_u int_0^dt b(t) dt for the tracking error decaying from b_ (zero
  /// otherwise), and its Jacobian G = d(motion) / d b.
  Eigen::Matrix4d trackingGain(const Eigen::Matrix4d& L, double dt) const;
  /// gauss_markov: moves b and the joint covariance over ts (q by G b with G of L).
  void predictTrackingError(const Eigen::Matrix4d& G, double ts, const Eigen::Vector4d& lead);
  /// gauss_markov: the measurement update of b and its covariances with gain on S^-1 r.
  void updateTrackingError(const Eigen::Matrix4d& S_inv_P, const Eigen::Vector4d& S_inv_r,
                           const Eigen::Matrix4d& K, const Eigen::Matrix4d& R);
  /// adaptive_noise_time_s: scales P_ so that S_ii = lambda_i (P_ii + R_ii), before the
  /// gate; returns the R to use (R itself when off).
  Eigen::Matrix4d adaptNoise(const Eigen::Matrix4d& R);
  /// adaptive_noise_time_s: an accepted update's normalised innovation steers lambda
  /// (a rejected one never does).
  void learnInnovation(const Eigen::Vector4d& nu);
  void initialize(const Eigen::Vector4d& z, const Eigen::Matrix4d& P0);
  bool agreesWithCandidate(const Eigen::Vector4d& z, const Eigen::Matrix4d& R) const;
  KfResult result(KfStatus status, double nis) const;
  /// feature_rate model: the rate and its spread from this accepted estimate and the last.
  void learnRate(bool restarted);

  KfSettings settings_;
  bool input_model_{true};
  bool rate_model_{false};
  Eigen::Vector4d rate_{Eigen::Vector4d::Zero()};      // dq/dt, feature_rate model
  Eigen::Vector4d rate_var_{Eigen::Vector4d::Zero()};  // variance of its changes
  Eigen::Vector4d x_anchor_{Eigen::Vector4d::Zero()};  // the last accepted estimate
  double t_anchor_{0.0};
  bool have_anchor_{false};
  Eigen::Matrix4d R_{Eigen::Matrix4d::Identity()};
  Eigen::Matrix4d P0_{Eigen::Matrix4d::Identity()};
  Eigen::Matrix4d Qv_{Eigen::Matrix4d::Zero()};  // diag(velocity_noise_std^2)
  Eigen::Matrix4d Qw_{Eigen::Matrix4d::Zero()};  // diag(process_noise_std^2)
  Eigen::Vector4d x_{Eigen::Vector4d::Zero()};
  Eigen::Matrix4d P_{Eigen::Matrix4d::Identity()};
  // gauss_markov: the tracking error b, cov(q, b) and cov(b) (P_ is cov(q)).
  bool markov_{false};
  Eigen::Vector4d b_{Eigen::Vector4d::Zero()};
  Eigen::Matrix4d Pqb_{Eigen::Matrix4d::Zero()};
  Eigen::Matrix4d Pbb_{Eigen::Matrix4d::Zero()};
  Eigen::Matrix4d Pbb0_{Eigen::Matrix4d::Zero()};  // stationary: diag(tracking_error_std^2)
  // adaptive_noise_time_s: log lambda per component and the gain of one update.
  Eigen::Vector4d log_scale_{Eigen::Vector4d::Zero()};
  double scale_gain_{0.0};
  bool initialized_{false};
  bool has_candidate_{false};  // a measurement that could not be fused is held
  Eigen::Vector4d candidate_{Eigen::Vector4d::Zero()};
  Eigen::Matrix4d candidate_P_{Eigen::Matrix4d::Identity()};
  double since_candidate_s_{0.0};  // time since the candidate was measured, s
  // The candidate before it (moved like it), when the two were at most kMaxCandidateGap
  // apart: a third measurement on their line (constant rate) also restarts the filter.
  bool has_prev_candidate_{false};
  Eigen::Vector4d prev_candidate_{Eigen::Vector4d::Zero()};
  Eigen::Matrix4d prev_candidate_P_{Eigen::Matrix4d::Identity()};
  double candidate_gap_s_{0.0};  // time between the two, s
  double since_accept_s_{0.0};
  // Vehicle model and command history (a ring of fixed capacity).
  Eigen::Vector4d v_model_{Eigen::Vector4d::Zero()};
  double t_now_{0.0};             // time of the latest predict(), s
  std::vector<Segment> history_;  // capacity fixed at construction
  size_t capacity_{0};
  size_t history_next_{0};  // slot of the next segment
  size_t history_size_{0};
};

}  // namespace tcmpc::estimation

namespace tcmpc::common {
template <>
struct EnumTable<estimation::KfModel> {
  static constexpr std::array<EnumEntry<estimation::KfModel>, 3> entries{
      {{estimation::KfModel::kInput, "input"},
       {estimation::KfModel::kRandomWalk, "random_walk"},
       {estimation::KfModel::kFeatureRate, "feature_rate"}}};
};
template <>
struct EnumTable<estimation::TrackingError> {
  using T = estimation::TrackingError;
  static constexpr std::array<EnumEntry<T>, 2> entries{
      {{T::kWhite, "white"}, {T::kGaussMarkov, "gauss_markov"}}};
};
template <>
struct EnumTable<estimation::KfLatency> {
  using L = estimation::KfLatency;
  static constexpr std::array<EnumEntry<L>, 2> entries{
      {{L::kFixed, "fixed"}, {L::kPerFrame, "per_frame"}}};
};
template <>
struct EnumTable<estimation::MeasurementNoise> {
  using M = estimation::MeasurementNoise;
  static constexpr std::array<EnumEntry<M>, 2> entries{
      {{M::kPixels, "pixels"}, {M::kFixed, "fixed"}}};
};
}  // namespace tcmpc::common
