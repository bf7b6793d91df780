// The metric table and the summary reader: docs/compare.md states the same columns, and a
// run's summary.json becomes the values the table aggregates.
#include "tcmpc/compare/metric_table.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "tcmpc/compare/table.h"
#include "tcmpc/runner/summary.h"
#include "tcmpc/testing/files.h"

namespace tcmpc::compare {
namespace {

/// The table of the "## Table columns" section of docs/compare.md (its '|' lines).
std::string documentedTable() {
  const std::string doc = testing::slurp(std::string(TCMPC_SOURCE_DIR) + "/docs/compare.md");
  EXPECT_FALSE(doc.empty()) << "docs/compare.md is missing";
  std::string table;
  bool in = false;
  for (const std::string& l : testing::lines(doc)) {
    if (l.rfind("## ", 0) == 0) in = l == "## Table columns";
    if (in && l.rfind('|', 0) == 0) table += l + "\n";
  }
  return table;
}

TEST(MetricTable, DocsCompareMdListsEveryColumnAsTheTableDoes) {
  EXPECT_EQ(documentedTable(), metricTableMarkdown())
      << "docs/compare.md, section \"Table columns\": replace its table by\n"
      << metricTableMarkdown();
}

TEST(MetricTable, ColumnsAreUniqueAndEachSourceIsASummaryKey) {
  std::set<std::string> seen;
  for (const Metric& m : metricTable()) {
    EXPECT_TRUE(seen.insert(m.column).second) << m.column << " twice";
    if (m.source) {
      EXPECT_STRNE(summaryKey(m.source), "") << m.column;
    }
    EXPECT_NE(std::string(m.meaning), "") << m.column;
  }
  EXPECT_EQ(tableColumns().front(), "scenario");
  EXPECT_EQ(tableColumns().size(), metricTable().size());
  EXPECT_THROW(metric("rmse"), std::out_of_range);
}

TEST(RunSummary, ValuesAreReadOnlyWhereTheyMeanSomething) {
  nlohmann::json s = runner::RunSummary{}.toJson();  // every key, as the runner writes it
  s["convergence_time_s"] = 2.5;
  s["settling_time_s"] = nullptr;  // never settled
  s["rmse_error"] = 0.25;
  s["oscillation_hz"] = {1.0, 2.0, 3.0, 6.0};
  s["qp_solves"] = 0;  // no QP: its times (0) are not times
  s["qp_solve_us_median"] = 0.0;
  s["phase_times"]["traverse"] = nullptr;  // never flew at the gate
  s["gate_crossed"] = false;
  const auto v = parseRunValues(s.dump());
  ASSERT_TRUE(v);
  EXPECT_EQ(v->convergence_time_s, 2.5);
  EXPECT_FALSE(v->settling_time_s);
  EXPECT_EQ(v->rmse_error, 0.25);
  EXPECT_EQ(v->oscillation_hz, 3.0);  // the mean of the four axes
  EXPECT_FALSE(v->qp_solve_us_median);
  EXPECT_FALSE(v->gate_crossed);
  EXPECT_FALSE(v->rmse_joint);  // null: undefined
  EXPECT_FALSE(succeeded(*v));  // not settled
  s["settling_time_s"] = 3.0;
  s["qp_solves"] = 120;
  s["qp_solve_us_median"] = 41.5;
  s["phase_times"]["traverse"] = 4.0;
  const auto w = parseRunValues(s.dump());
  ASSERT_TRUE(w);
  EXPECT_EQ(w->qp_solve_us_median, 41.5);
  EXPECT_EQ(w->gate_crossed, 0.0);  // flew the traverse and missed the gate
  EXPECT_FALSE(succeeded(*w));
  s["gate_crossed"] = true;
  EXPECT_TRUE(succeeded(*parseRunValues(s.dump())));
  EXPECT_FALSE(parseRunValues("{\"rmse_error\": 0.2"));  // cut short
  EXPECT_FALSE(parseRunValues("[1, 2]"));
  EXPECT_FALSE(parseRunValues("{\"rmse_error\": 0.2}"));  // not a summary of this program
  EXPECT_FALSE(readRunValues("/nonexistent/summary.json"));
}

}  // namespace
}  // namespace tcmpc::compare
