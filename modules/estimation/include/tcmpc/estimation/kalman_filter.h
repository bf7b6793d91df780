// Linear Kalman filter on the image-moment features q = (x_n, y_n, a_n, theta)
// (paper Sec. 2.3, DESIGN section 7). Pure maths: time enters as `ts` arguments, there is
// no clock, no I/O and no heap allocation after construction (fixed-size Eigen types).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"

namespace tcmpc::estimation {

/// Settings of the feature Kalman filter, config section `kf`.
///
/// Noise is diagonal. Units of q are (m, m, m, rad) as elsewhere in the project
/// (x_n, y_n, a_n are normalised image moments scaled by Z*, hence metres).
///
/// Process noise is a *random-walk density*: `process_noise_std` is the standard deviation
/// the prediction error accumulates over one second, so one prediction over ts seconds adds
///   Q(ts, u) = diag(s_i^2) * ts,   s_i = process_noise_std_i * g_i(u),
///   g_i = 1 + speed_noise_gain * |(vx, vy, vz)|   for i = 0, 1, 2 (x_n, y_n, a_n),
///   g_3 = 1 + yaw_rate_noise_gain * |wz|          for theta.
/// The gains model the error of Ts L_u u, which grows with the command (the depth in L_u
/// is only estimated, and the vehicle's velocity lags the command: 1 s/m by default, so at
/// 1 m/s the translational std doubles); with both gains 0, Q depends on ts only.
/// Prediction model of the filter (config `kf.model`).
enum class KfModel { kInput, kRandomWalk };

struct KfSettings {
  /// input: x(k) = x(k-1) + ts L_u u(k-1); random_walk: x(k) = x(k-1) (paper, A = I).
  KfModel model{KfModel::kInput};
  /// Std accumulated over 1 s, (m, m, m, rad)/sqrt(s), [1e-9, 1e3] (see fields()).
  Eigen::Vector4d process_noise_std{0.05, 0.05, 0.05, 0.05};
  /// Std multiplier per unit translational speed on the x_n, y_n, a_n terms, s/m, [0, 1e3].
  double speed_noise_gain{1.0};
  /// Std multiplier per unit yaw rate on the theta term, s/rad, [0, 1e3].
  double yaw_rate_noise_gain{0.0};
  /// Measurement noise std, R = diag(r_i^2), (m, m, m, rad), [1e-9, 1e3].
  Eigen::Vector4d measurement_noise_std{0.01, 0.01, 0.02, 0.03};
  /// Std of the estimate right after (re-)initialisation from a measurement,
  /// P0 = diag(p_i^2), (m, m, m, rad), > 0. Equal to the measurement noise by default
  /// (the posterior of one measurement under a flat prior). [1e-9, 1e3].
  Eigen::Vector4d initial_std{0.01, 0.01, 0.02, 0.03};
  /// Chi-square gate on NIS = r' S^-1 r, 4 dof; 13.28 = 99 %. A measurement with
  /// NIS > nis_gate is rejected. > 0.
  double nis_gate{13.28};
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
    v({"process_noise_std", "m/sqrt(s), m/sqrt(s), m/sqrt(s), rad/sqrt(s)", std_rule},
      s.process_noise_std);
    v({"speed_noise_gain", "s/m", Rule::range(0, 1e3)}, s.speed_noise_gain);
    v({"yaw_rate_noise_gain", "s/rad", Rule::range(0, 1e3)}, s.yaw_rate_noise_gain);
    v({"measurement_noise_std", "m, m, m, rad", std_rule}, s.measurement_noise_std);
    v({"initial_std", "m, m, m, rad", std_rule}, s.initial_std);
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

/// Result of one `update()` (or `step()`).
struct KfResult {
  KfStatus status{KfStatus::kNoMeasurement};
  /// Normalised innovation squared r' S^-1 r against the prediction; NaN when no
  /// innovation was formed (no measurement, not yet initialised, non-finite z).
  double nis{std::numeric_limits<double>::quiet_NaN()};
  double trace_p{0.0};                                // trace of P after the step
  Eigen::Vector4d estimate{Eigen::Vector4d::Zero()};  // x after the step, (m, m, m, rad)
  bool coasting{false};                               // see KalmanFilter::coasting()
  bool lost{true};                                    // see KalmanFilter::lost()
};

/// Kalman filter with A = I, C = I on q (paper Sec. 2.3):
///   predict:  x(k|k-1) = x(k-1|k-1) + ts L_u u(k-1)   (model "input"; 0 for "random_walk")
///             P(k|k-1) = P(k-1|k-1) + Q(ts, u(k-1))
///   update:   r = z - x (theta component wrapped to (-pi, pi]),  S = P + R,
///             NIS = r' S^-1 r,  K = P S^-1,  x += K r,
///             P = (I - K) P (I - K)' + K R K'   (Joseph form, then symmetrised).
/// Intermittent measurements: call `predict()` every frame and `update()` with the
/// detection or std::nullopt. Before the first measurement the filter is uninitialised
/// (lost() is true).
///
/// No single measurement ever (re)starts the filter, so that one outlier (a false corner)
/// can neither initialise it nor throw it off: a measurement that cannot be fused (the
/// filter is uninitialised or lost, or the measurement fails the gate) is held as the
/// *candidate*, predicted forward like the state (covariance R + accumulated Q). The next
/// measurement that fails the gate, or arrives while uninitialised or lost, but agrees
/// with the candidate (chi-square on their difference below nis_gate) restarts the filter
/// on it. An isolated outlier is rejected; a persistent jump (the prediction drifted while
/// coasting, the target moved) is adopted one frame later.
class KalmanFilter {
 public:
  /// @throws std::invalid_argument naming every field of `settings` that breaks its rule
  /// (messages prefixed "kf.").
  explicit KalmanFilter(const KfSettings& settings);

  /// Time update over `ts` seconds with the command u_prev = (vx, vy, vz, wz) (m/s, rad/s)
  /// that was sent over that interval and the interaction matrix L_u_prev it was computed
  /// with (de/dt = L_u u). Also advances the coasting clock by ts.
  /// ts <= 0 or non-finite: nothing happens. Non-finite u_prev or L_u_prev: the state is
  /// not moved (random-walk step) and Q is taken at u = 0.
  /// @return true if the input model moved the state.
  bool predict(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev, double ts);

  /// Measurement update with this frame's features z = q (m, m, m, rad), or std::nullopt
  /// when there was no detection. Gate, reacquisition and loss policy: see KfStatus.
  KfResult update(const std::optional<Eigen::Vector4d>& z);

  /// predict(u_prev, L_u_prev, ts) then update(z).
  KfResult step(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev, double ts,
                const std::optional<Eigen::Vector4d>& z);

  /// Forgets the state: uninitialised, lost() true.
  void reset();

  /// Q(ts, u) of the class comment, the covariance one predict() adds.
  Eigen::Matrix4d processNoise(const Eigen::Vector4d& u, double ts) const;
  /// R = diag(measurement_noise_std^2).
  const Eigen::Matrix4d& measurementNoise() const { return R_; }

  const Eigen::Vector4d& estimate() const { return x_; }
  const Eigen::Matrix4d& covariance() const { return P_; }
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
  void initialize(const Eigen::Vector4d& z);
  bool agreesWithCandidate(const Eigen::Vector4d& z) const;
  KfResult result(KfStatus status, double nis) const;

  KfSettings settings_;
  bool input_model_{true};
  Eigen::Matrix4d R_{Eigen::Matrix4d::Identity()};
  Eigen::Matrix4d P0_{Eigen::Matrix4d::Identity()};
  Eigen::Vector4d x_{Eigen::Vector4d::Zero()};
  Eigen::Matrix4d P_{Eigen::Matrix4d::Identity()};
  bool initialized_{false};
  bool has_candidate_{false};  // a measurement that could not be fused is held
  Eigen::Vector4d candidate_{Eigen::Vector4d::Zero()};
  Eigen::Matrix4d candidate_P_{Eigen::Matrix4d::Identity()};
  double since_accept_s_{0.0};
};

}  // namespace tcmpc::estimation

namespace tcmpc::common {
template <>
struct EnumTable<estimation::KfModel> {
  static constexpr std::array<EnumEntry<estimation::KfModel>, 2> entries{
      {{estimation::KfModel::kInput, "input"}, {estimation::KfModel::kRandomWalk, "random_walk"}}};
};
}  // namespace tcmpc::common
