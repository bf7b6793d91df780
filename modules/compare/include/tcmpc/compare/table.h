// The results of a sweep: the index of the runs (runs.csv) and the table in the paper's
// Table 1 form (table.csv, table.md), aggregated from the run folders' summary.json by the
// metric table (metric_table.h).
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/compare/metric_table.h"
#include "tcmpc/compare/sweep.h"

namespace tcmpc::compare {

/// The aggregated row of one (scenario, variant).
struct Row {
  std::string scenario, variant;
  int runs{0}, failed{0}, success{0};
  /// Column -> value (nullopt: none) for every metric but scenario, variant and
  /// representative_seed.
  std::map<std::string, std::optional<double>> values;
  std::optional<int> representative_seed;
};

/// One run of the sweep with what its folder holds.
struct RunResult {
  const Job* job{nullptr};
  int exit_code{-1};
  std::optional<RunValues> values;  // its summary; nullopt: the run failed
  bool success{false};
};

/// The rows of the runs, one per (scenario, variant) in the runs' order.
std::vector<Row> aggregate(const std::vector<RunResult>& results);

/// The index of the runs (runs.csv) and the table (table.csv, table.md) from the run
/// folders of `jobs` under `out` and their exit codes (a job without a summary failed; one
/// with code -1 never started and is left out).
/// @return the rows, in the config's order.
std::vector<Row> writeResults(const std::string& out, const std::vector<Job>& all_jobs,
                              const std::map<int, int>& exit_codes);

/// The columns of table.csv, in order (the metric table's).
const std::vector<std::string>& tableColumns();

/// A value as table.csv prints it: the column's decimals, "" for none.
std::string tableText(const Metric& m, const std::optional<double>& value);

}  // namespace tcmpc::compare
