#include "tcmpc/compare/metric_table.h"

#include <stdexcept>

namespace tcmpc::compare {

const std::vector<Metric>& metricTable() {
  using B = Better;
  using S = Stat;
  using R = RunValues;
  static const std::vector<Metric> t = {
      {"scenario", S::kScenario, nullptr, 0, 0, B::kNone, "", "scenario name from the config"},
      {"variant", S::kVariant, nullptr, 0, 0, B::kNone, "", "variant name from the config"},
      {"runs", S::kRuns, nullptr, 0, 0, B::kNone, "runs", "runs that started"},
      {"failed", S::kFailed, nullptr, 0, 0, B::kLower, "runs",
       "runs without a summary or with a non-zero exit code"},
      {"success", S::kSuccess, nullptr, 0, 0, B::kHigher, "runs",
       "runs that settled (and went through the gate when the traverse flew)"},
      {"success_rate", S::kSuccessRate, nullptr, 3, 3, B::kHigher, "", "success / runs"},
      {"convergence_time_s_mean", S::kMean, &R::convergence_time_s, 3, 3, B::kLower, "s",
       "time until the feature error first fell below the threshold"},
      {"convergence_time_s_std", S::kStd, &R::convergence_time_s, 3, 3, B::kLower, "s",
       "its spread over the runs"},
      {"convergence_time_s_n", S::kCount, &R::convergence_time_s, 0, 0, B::kHigher, "runs",
       "runs that converged"},
      {"rmse_error_mean", S::kMean, &R::rmse_error, 4, 4, B::kLower, "",
       "RMS of the feature error over the run"},
      {"rmse_error_std", S::kStd, &R::rmse_error, 4, 4, B::kLower, "", "its spread"},
      {"rmse_joint_mean", S::kMean, &R::rmse_joint, 4, 4, B::kLower, "",
       "RMS of the feature error and the translational command flown (after the limiter)"},
      {"rmse_joint_std", S::kStd, &R::rmse_joint, 4, 4, B::kLower, "", "its spread"},
      {"rmse_joint_generated_mean", S::kMean, &R::rmse_joint_generated, 4, 4, B::kLower, "",
       "the same with the command the controller generated (before the limiter: the paper's)"},
      {"rmse_joint_generated_std", S::kStd, &R::rmse_joint_generated, 4, 4, B::kLower, "",
       "its spread"},
      {"settling_time_s_mean", S::kMean, &R::settling_time_s, 3, 3, B::kLower, "s",
       "time after which the feature error stayed below the threshold"},
      {"settling_time_s_std", S::kStd, &R::settling_time_s, 3, 3, B::kLower, "s", "its spread"},
      {"oscillation_hz_mean", S::kMean, &R::oscillation_hz, 3, 2, B::kLower, "1/s",
       "sign changes of the command per second, mean of its four components"},
      {"oscillation_hz_std", S::kStd, &R::oscillation_hz, 3, 2, B::kLower, "1/s", "its spread"},
      {"input_violations_mean", S::kMean, &R::input_violations, 2, 1, B::kLower, "steps",
       "servo steps whose command (before the clamp) left the input bounds"},
      {"state_violations_mean", S::kMean, &R::state_violations, 2, 1, B::kLower, "steps",
       "servoing steps whose feature error left the state bounds"},
      {"tag_out_of_view_frames_mean", S::kMean, &R::tag_out_of_view_frames, 2, 1, B::kLower,
       "frames", "servo-phase frames without the whole tag in the image"},
      {"softened_steps_mean", S::kMean, &R::softened_steps, 2, 1, B::kLower, "steps",
       "steps whose QP was solved with softened constraints"},
      {"frames_coasted_mean", S::kMean, &R::frames_coasted, 2, 1, B::kLower, "frames",
       "frames the Kalman filter bridged without a measurement"},
      {"gate_crossed", S::kSum, &R::gate_crossed, 0, 0, B::kHigher, "runs",
       "runs that went through the gate (empty: no run flew the traverse)"},
      {"gate_runs", S::kCount, &R::gate_crossed, 0, 0, B::kNone, "runs",
       "runs that flew the traverse"},
      {"qp_solve_us_median_mean", S::kMean, &R::qp_solve_us_median, 1, 1, B::kLower, "us",
       "median QP solve time (empty: no QP, or --no-timing)"},
      {"qp_solve_us_p99_mean", S::kMean, &R::qp_solve_us_p99, 1, 1, B::kLower, "us",
       "99th percentile QP solve time (likewise)"},
      {"representative_seed", S::kMedianRun, &R::rmse_error, 0, 0, B::kNone, "",
       "the run to look at: median rmse_error (the lower middle one of an even count)"},
  };
  return t;
}

const Metric& metric(const std::string& column) {
  for (const Metric& m : metricTable())
    if (column == m.column) return m;
  throw std::out_of_range("compare: no table column " + column);
}

std::string sourceText(const Metric& m) {
  const std::string key = m.source ? "`" + std::string(summaryKey(m.source)) + "`" : "";
  switch (m.stat) {
    case Stat::kScenario:
    case Stat::kVariant:
      return "compare config";
    case Stat::kRuns:
      return "the runs' exit codes";
    case Stat::kFailed:
      return "exit code, summary present";
    case Stat::kSuccess:
    case Stat::kSuccessRate:  // see succeeded()
      return "`" + std::string(summaryKey(&RunValues::settling_time_s)) + "`, `" +
             summaryKey(&RunValues::gate_crossed) + "`";
    case Stat::kMean:
      return "mean of " + key;
    case Stat::kStd:
      return "sample std of " + key;
    case Stat::kCount:
      return "runs with " + key;
    case Stat::kSum:
      return "sum of " + key;
    case Stat::kMedianRun:
      return "seed of the median " + key;
  }
  return "";
}

namespace {
const char* betterText(Better b) {
  switch (b) {
    case Better::kLower:
      return "lower";
    case Better::kHigher:
      return "higher";
    case Better::kNone:
      break;
  }
  return "—";
}
}  // namespace

std::string metricTableMarkdown() {
  std::string md =
      "| column | from summary.json | csv decimals | better | unit | meaning |\n"
      "|---|---|---|---|---|---|\n";
  for (const Metric& m : metricTable()) {
    const bool text = m.stat == Stat::kScenario || m.stat == Stat::kVariant;
    md += "| `" + std::string(m.column) + "` | " + sourceText(m) + " | " +
          (text ? std::string("—") : std::to_string(m.decimals)) + " | " + betterText(m.better) +
          " | " + (*m.unit ? m.unit : "—") + " | " + m.meaning + " |\n";
  }
  return md;
}

}  // namespace tcmpc::compare
