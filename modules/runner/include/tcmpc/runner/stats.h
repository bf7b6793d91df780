// Run statistics, fed one step record at a time (docs/design.md): counts of detections,
// violations, coasting, faults and solve times, and the metric samples (section 11).
// Every front end feeds the same accumulator, so their summaries cannot drift apart.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "tcmpc/control/controller.h"
#include "tcmpc/metrics/metrics.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/runner/records.h"
#include "tcmpc/runner/summary.h"

namespace tcmpc::runner {

class RunStats {
 public:
  /// @param bounds the input and state bounds violations are counted against
  ///   (control.mpc: u_min, u_max, e_min, e_max), whatever the controller.
  /// @param expected_frames capacity to reserve (0: none).
  RunStats(const control::MpcSettings& bounds, const metrics::MetricsSettings& metrics,
           int expected_frames = 0);

  /// One frame. `e_score` is the feature error the metrics and state violations use
  /// (the true error in simulation, std::nullopt when unknown at this frame).
  /// The metrics score the servo phase only (from the first servoing frame until the
  /// mission leaves kServo): the traverse flies towards the tag on purpose.
  /// `truth` (simulator; may be null) adds the estimator's consistency against the truth.
  void add(const pipeline::StepRecord& r, const std::optional<Eigen::Vector4d>& e_score,
           const DetectionRow& det = {}, const TruthRow* truth = nullptr);

  /// Fills the counting and metric fields of `s` (frames, violations, metrics, ...);
  /// the identity fields (controller, seed, ...) are the caller's.
  /// @param record_timing false: solve times are reported as 0.
  void fill(RunSummary* s, double ts, bool record_timing) const;

  int frames() const { return frames_; }

 private:
  /// A fused update's normalised innovation, or nullptr for any other frame (which breaks
  /// the run of consecutive updates the autocorrelation pairs).
  void addInnovation(const Eigen::Vector4d* nu);

  control::MpcSettings bounds_;
  metrics::MetricsSettings metrics_;
  std::vector<metrics::Sample> samples_;
  std::vector<double> solve_us_;
  std::vector<double> detect_us_;
  int servo_frames_{0};
  int servo_detected_{0};
  int out_of_view_{0};  // servo frames with the tag not wholly in the image (truth)
  int roi_detections_{0};
  int full_frame_detections_{0};
  int frames_{0};
  int detected_{0};
  int servoing_frames_{0};
  int input_violations_{0};
  int limited_{0};
  int state_violations_{0};
  int softened_{0};
  int faults_{0};
  int coasted_{0};
  int rejected_{0};
  int kf_updates_{0};
  double nis_sum_{0.0};
  // The fused updates' normalised innovations: sum nu^2, and over consecutive pairs
  // sum nu(k) nu(k-1), nu(k-1)^2 and nu(k)^2 (lag-1 autocorrelation).
  Eigen::Vector4d nu_sq_{Eigen::Vector4d::Zero()};
  Eigen::Vector4d nu_lag_{Eigen::Vector4d::Zero()};
  Eigen::Vector4d nu_prev_sq_{Eigen::Vector4d::Zero()};
  Eigen::Vector4d nu_next_sq_{Eigen::Vector4d::Zero()};
  Eigen::Vector4d nu_prev_{Eigen::Vector4d::Zero()};
  bool have_nu_prev_{false};
  int outliers_planted_{0};
  int outliers_fused_{0};
  int clean_rejected_{0};
  std::vector<double> meas_nees_;
  double corner_sq_{0.0};           // sum of squared corner errors, px^2
  int corner_n_{0};                 // axis samples in it
  std::vector<double> jitter_abs_;  // |frame-to-frame change| per axis, px
  bool have_prev_corner_{false};
  Eigen::Matrix<double, 2, 4> prev_corner_{Eigen::Matrix<double, 2, 4>::Zero()};
  int coast_run_{0};
  int max_coast_run_{0};
  bool target_lost_{false};
  bool interrupted_{false};
  bool servoing_phase_{false};  // from the first frame the controller ran until the
                                // mission leaves the servo phase
  std::optional<double> final_error_{};
};

/// Nearest-rank percentile p in [0, 1] of v (0 for an empty v).
double percentile(std::vector<double> v, double p);

}  // namespace tcmpc::runner
