// The regression gate: a sweep's table against a baseline table.csv, each checked column
// allowed to get worse (in the metric table's direction) by at most abs + rel |baseline|.
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "tcmpc/compare/table.h"

namespace tcmpc::compare {

/// Tolerance of one table metric: worse than baseline by more than abs + rel |baseline|.
struct Tolerance {
  double abs{0.0};
  double rel{0.0};
};
/// Reads a tolerance file: `metric: {abs: A, rel: R}` per checked column; a column must
/// have a better direction in the metric table.
/// @throws CompareConfigError naming the file and the entry.
std::map<std::string, Tolerance> loadTolerances(const std::string& path);

/// A baseline table.csv: (scenario, variant) -> column -> its text.
using Baseline = std::map<std::pair<std::string, std::string>, std::map<std::string, std::string>>;
/// Reads a table.csv written by compare (checked up front, before a sweep runs).
/// @throws CompareConfigError when it cannot be read or is not such a table (header).
Baseline loadBaseline(const std::string& path);

/// Compares rows with a baseline: one line per regression ("TC-MPC+KF on nominal:
/// rmse_error_mean 0.41 is worse than the baseline 0.35 by more than ..."); empty when
/// none. Worse is the metric table's direction of the column (Metric::better).
/// @throws CompareConfigError for a baseline value that is not a number.
std::vector<std::string> regressions(const std::vector<Row>& rows, const Baseline& baseline,
                                     const std::map<std::string, Tolerance>& tolerances);

}  // namespace tcmpc::compare
