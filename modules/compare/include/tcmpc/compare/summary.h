// What compare takes from one run's summary.json: read with runner::RunSummary::fromJson
// (the summary's one field list), then each RunValues member from its RunSummary field
// (runFields, which also names the summary key for the docs).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/runner/summary.h"

namespace tcmpc::compare {

/// One run's values as compare aggregates them; nullopt: the run has none (it never
/// converged, never settled, solved no QP, did not fly the gate's traverse, ...).
struct RunValues {
  std::optional<double> convergence_time_s;      // s
  std::optional<double> settling_time_s;         // s
  std::optional<double> rmse_error;              // feature error RMSE
  std::optional<double> rmse_joint;              // feature error and input RMSE
  std::optional<double> rmse_joint_generated;    // the same with the generated input
  std::optional<double> oscillation_hz;          // 1/s, mean over the four input axes
  std::optional<double> input_violations;        // steps
  std::optional<double> state_violations;        // steps
  std::optional<double> tag_out_of_view_frames;  // frames
  std::optional<double> softened_steps;          // steps
  std::optional<double> frames_coasted;          // frames
  std::optional<double> qp_solve_us_median;      // us; only when QPs were solved and timed
  std::optional<double> qp_solve_us_p99;         // us; likewise
  std::optional<double> gate_crossed;            // 1 or 0; only when the traverse flew
};

/// A member of RunValues (what a metric aggregates).
using RunValue = std::optional<double> RunValues::*;

/// How a summary.json entry becomes its RunValues member.
enum class ReadAs {
  kNumber,       ///< a number; null or missing: none
  kMeanOfList,   ///< a list of numbers, their mean (oscillation per axis)
  kWhenTimed,    ///< a number > 0 of a run with qp_solves > 0 (--no-timing writes 0)
  kWhenTraverse  ///< a boolean as 1 / 0, of a run whose phase_times.traverse is set
};

/// One summary.json entry compare reads.
struct RunField {
  const char* key;  // summary.json key (docs and tests)
  RunValue member;
  ReadAs read;
  std::optional<double> (*get)(const runner::RunSummary&);  // the field's value
};

/// Every summary.json entry compare reads, in RunValues order.
const std::vector<RunField>& runFields();

/// The summary.json key of a RunValues member ("" for none).
const char* summaryKey(RunValue member);

/// The values of one run from the text of its summary.json.
/// @return nullopt when the text is not a summary.json object (a failed run).
std::optional<RunValues> parseRunValues(const std::string& summary_json);

/// The values of one run from its summary.json.
/// @return nullopt when the file is missing or not a JSON object (a failed run).
std::optional<RunValues> readRunValues(const std::filesystem::path& summary_json);

/// A run succeeded: it settled, and went through the gate when the traverse flew.
bool succeeded(const RunValues& v);

}  // namespace tcmpc::compare
