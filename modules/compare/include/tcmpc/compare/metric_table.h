// The metric table: every column of table.csv once, with where its value comes from in the
// runs' summary.json, how it is printed, which way is better and what it means. table.csv,
// table.md, runs.csv's decimals, the regression gate's direction and docs/compare.md's
// "Table columns" all read this one list.
#pragma once

#include <string>
#include <vector>

#include "tcmpc/compare/summary.h"

namespace tcmpc::compare {

/// Which way a column gets better (the regression gate's direction).
enum class Better {
  kNone,   ///< an identity or a count of the sweep itself: the gate refuses it
  kLower,  ///< smaller is better (times, errors, violations, failures)
  kHigher  ///< larger is better (successes, gate crossings, converged runs)
};

/// How a column's value is made from the runs of one (scenario, variant).
enum class Stat {
  kScenario,     ///< the scenario's name
  kVariant,      ///< the variant's name
  kRuns,         ///< runs that started
  kFailed,       ///< runs that failed (no summary, or a non-zero exit)
  kSuccess,      ///< runs that succeeded (see succeeded())
  kSuccessRate,  ///< kSuccess / kRuns
  kMean,         ///< mean of the source over the runs that have it
  kStd,          ///< sample standard deviation of the source (needs two runs)
  kCount,        ///< runs that have the source
  kSum,          ///< sum of the source (none when no run has it)
  kMedianRun     ///< seed of the run with the median source value (the lower middle one)
};

/// One column of table.csv.
struct Metric {
  const char* column;   // table.csv header
  Stat stat;            // how the runs' values become this column's value
  RunValue source;      // the RunValues member aggregated (nullptr: from the runs' status)
  int decimals;         // table.csv digits after the point (0: a whole number)
  int md_decimals;      // table.md digits after the point, where table.md shows it
  Better better;        // the gate's direction
  const char* unit;     // "" for a plain number
  const char* meaning;  // one line for docs/compare.md
};

/// Every column of table.csv, in order.
const std::vector<Metric>& metricTable();

/// The metric of a table.csv column. @throws std::out_of_range for an unknown column.
const Metric& metric(const std::string& column);

/// Where a column's value comes from, in words ("mean of `rmse_error`").
std::string sourceText(const Metric& m);

/// The "Table columns" section's table of docs/compare.md, generated from metricTable().
std::string metricTableMarkdown();

}  // namespace tcmpc::compare
