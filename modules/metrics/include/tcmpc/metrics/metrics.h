// The paper's evaluation metrics (paper Sec. 3, Table 1; docs/paper.md) and the
// comparison table of `compare`. Pure maths on a recorded run: no I/O, no clock.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/common/params.h"

namespace tcmpc::metrics {

/// Settings, config section `metrics`.
struct MetricsSettings {
  /// |e| below which the run counts as converged (paper: 0.1), > 0.
  double convergence_threshold{0.1};
  /// A command component counts as positive above +deadband and negative below -deadband;
  /// values inside the band have no sign and neither start nor end a sign change.
  /// 0: every non-zero value has a sign. Default 0.01: commands below 1 cm/s (0.01 rad/s)
  /// are hover-level jitter from pixel noise after convergence, not the oscillation of
  /// the paper's velocity plots, and would otherwise dominate the count. m/s for vx, vy,
  /// vz and rad/s for wz (one band for all four components), >= 0.
  double oscillation_deadband{0.01};

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"convergence_threshold", "", Rule::gt(0)}, s.convergence_threshold);
    v({"oscillation_deadband", "m/s, rad/s", Rule::ge(0)}, s.oscillation_deadband);
  }
};

/// One control step of a run.
struct Sample {
  double t{0.0};                               // s, non-decreasing
  Eigen::Vector4d e{Eigen::Vector4d::Zero()};  // feature error q - q*, (m, m, m, rad)
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};  // command sent (vx, vy, vz, wz), m/s, rad/s
  bool servoing{false};                        // the step belongs to the servoing phase
  /// The controller's own command, before the safety limiter (the paper's v_e); nullopt:
  /// the same as u.
  std::optional<Eigen::Vector4d> u_generated{};
};

/// Metrics of one run, computed over the servoing samples only (in their order; the
/// servoing phase is normally one contiguous stretch; if not, its gaps are bridged).
/// With N servoing samples, |e| the Euclidean norm of the 4-vector e and
/// v_e = (vx, vy, vz) the translational command:
///   rmse_error = sqrt( (1/N) sum |e_k|^2 )
///   rmse_joint = sqrt( (1/N) sum |e_k|^2 + (1/N) sum |v_e,k|^2 )   (paper Sec. 3)
/// with v_e the command flown (after the limiter); rmse_joint_generated is the same sum with
/// the command the controller generated (before it), the paper's own v_e: a controller
/// whose plan the limiter clips scores its plan there, not the limiter's.
struct RunMetrics {
  /// t of the first servoing sample with |e| < convergence_threshold, minus t of the first
  /// servoing sample (so 0 if it starts converged), s. nullopt if |e| never falls below.
  /// First crossing, as in the paper; the error may rise again afterwards.
  std::optional<double> convergence_time_s{};
  /// t of the first servoing sample after which |e| stays below convergence_threshold to
  /// the last servoing sample, minus t of the first servoing sample, s; nullopt if the last
  /// sample is not below. Never earlier than convergence_time_s (docs/paper.md: MPC
  /// variants first cross at 2.1-2.4 s but settle at 3.3-3.6 s).
  std::optional<double> settling_time_s{};
  double rmse_error{0.0};
  double rmse_joint{0.0};
  double rmse_joint_generated{0.0};
  double max_speed{0.0};  // max |v_e| over the servoing samples, m/s
  /// Sign changes of each command component (vx, vy, vz, wz) between successive servoing
  /// samples (see MetricsSettings::oscillation_deadband).
  Eigen::Vector4i sign_changes{Eigen::Vector4i::Zero()};
  /// sign_changes / duration_s per component, 1/s; 0 when duration_s is 0.
  Eigen::Vector4d oscillation_hz{Eigen::Vector4d::Zero()};
  double duration_s{0.0};  // t(last servoing sample) - t(first servoing sample), s
  std::size_t samples{0};  // N; 0 -> the RMSEs and max_speed are NaN
};

/// Computes RunMetrics over the samples with servoing = true.
/// @throws std::invalid_argument if `settings` breaks a rule (message names the key).
RunMetrics computeRunMetrics(const std::vector<Sample>& samples,
                             const MetricsSettings& settings = {});

/// Mean and sample standard deviation (divisor n - 1) of one metric over runs.
/// n = 0: both NaN; n = 1: stddev NaN.
struct Stat {
  double mean{0.0};
  double stddev{0.0};
  std::size_t n{0};
};

/// Stat of the finite values in `values` (NaN entries are skipped and not counted).
Stat summarize(const std::vector<double>& values);

/// One row of the comparison table (paper Table 1 form), aggregated over repeated runs.
struct VariantSummary {
  std::string method{};
  std::size_t runs{0};
  std::size_t converged{0};   // runs with a convergence time
  Stat convergence_time_s{};  // over the converged runs only
  std::size_t settled{0};     // runs with a settling time
  Stat settling_time_s{};     // over the settled runs only
  Stat rmse_error{};
  Stat rmse_joint{};
  Stat max_speed{};       // m/s
  Stat oscillation_hz{};  // of the sum of the four components' rates, 1/s
};

/// Aggregates the runs of one method (controller variant).
VariantSummary aggregate(const std::string& method, const std::vector<RunMetrics>& runs);

/// Markdown table, one row per variant, cells "mean ± std" ("mean" alone when n = 1, "-"
/// when n = 0): Method | Time (s) | Settling (s) | RMSE_error | RMSE_joint | Max speed (m/s) |
/// Oscillation (1/s) | Converged ("k/n"). Ends with a newline.
std::string markdownTable(const std::vector<VariantSummary>& rows);

/// CSV text with a header line: method, runs, converged, then <metric>_mean, <metric>_std
/// for time_s, settling_s, rmse_error, rmse_joint, max_speed, oscillation_hz (empty field for NaN,
/// 9 significant digits). Methods containing ',' or '"' are quoted.
std::string csvTable(const std::vector<VariantSummary>& rows);

}  // namespace tcmpc::metrics
