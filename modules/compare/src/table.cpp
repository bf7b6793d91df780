#include "tcmpc/compare/table.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>

#include "text.h"

namespace tcmpc::compare {
namespace fs = std::filesystem;
using detail::csvLine;
using detail::fixed;

const std::vector<std::string>& tableColumns() {
  static const std::vector<std::string> c = [] {
    std::vector<std::string> out;
    for (const Metric& m : metricTable()) out.emplace_back(m.column);
    return out;
  }();
  return c;
}

std::string tableText(const Metric& m, const std::optional<double>& value) {
  return fixed(value, m.decimals);
}

namespace {

/// The decimals of the table's first column that aggregates `source` (runs.csv prints a
/// run's value as the table prints their mean).
int decimalsOf(RunValue source) {
  for (const Metric& m : metricTable())
    if (m.source == source) return m.decimals;
  return 3;
}

std::vector<RunResult> collectResults(const std::string& out, const std::vector<Job>& all_jobs,
                                      const std::map<int, int>& exit_codes) {
  std::vector<RunResult> results;
  for (const Job& j : all_jobs) {
    const auto it = exit_codes.find(j.index);
    // Not part of this (shard's) sweep, or never started (the sweep was interrupted): the
    // table is of the runs that ran.
    if (it == exit_codes.end() || it->second == -1) continue;
    RunResult r;
    r.job = &j;
    r.exit_code = it->second;
    if (r.exit_code == 0) r.values = readRunValues(fs::path(out) / j.dir / "summary.json");
    r.success = r.values && succeeded(*r.values);
    results.push_back(r);
  }
  return results;
}

void writeRunsCsv(const std::string& out, const std::vector<RunResult>& results) {
  const RunValue shown[] = {&RunValues::convergence_time_s, &RunValues::settling_time_s,
                            &RunValues::rmse_error, &RunValues::rmse_joint,
                            &RunValues::gate_crossed};
  std::vector<std::string> head = {"scenario", "variant",   "seed",   "dir",
                                   "status",   "exit_code", "success"};
  for (RunValue v : shown) head.emplace_back(summaryKey(v));
  head.insert(head.end(), {"distance_m", "lateral_m", "vertical_m", "yaw_deg", "pixel_noise_px",
                           "dropout_rate"});
  std::string runs = csvLine(head);
  for (const RunResult& r : results) {
    const Job& j = *r.job;
    std::vector<std::string> f = {j.scenario,
                                  j.variant,
                                  std::to_string(j.seed),
                                  j.dir,
                                  r.values ? "ok" : "failed",
                                  std::to_string(r.exit_code),
                                  r.success ? "1" : "0"};
    for (RunValue v : shown)
      f.push_back(fixed(r.values ? (*r.values).*v : std::nullopt, decimalsOf(v)));
    for (double v : startValues(j)) f.push_back(fixed(v, 4));
    runs += csvLine(f);
  }
  detail::writeFile(fs::path(out) / "runs.csv", runs);
}

/// The finite values of `source` over the runs that have them.
std::vector<double> valuesOf(const std::vector<const RunValues*>& ok, RunValue source) {
  std::vector<double> v;
  for (const RunValues* r : ok)
    if (const auto x = r->*source; x && std::isfinite(*x)) v.push_back(*x);
  return v;
}

std::optional<double> mean(const std::vector<double>& v) {
  if (v.empty()) return std::nullopt;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

std::optional<double> sampleStd(const std::vector<double>& v) {
  if (v.size() < 2) return std::nullopt;
  const double m = *mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

/// The seed of the run with the median `source` (ties by seed; even count: the lower
/// middle one, so the seed is one of the runs); none when no run has the value.
std::optional<int> medianRun(const std::vector<const RunResult*>& mine, RunValue source) {
  std::vector<std::pair<double, int>> by_value;
  for (const RunResult* r : mine)
    if (r->values && (*r->values).*source)
      by_value.push_back({*((*r->values).*source), r->job->seed});
  if (by_value.empty()) return std::nullopt;
  std::sort(by_value.begin(), by_value.end());
  return by_value[(by_value.size() - 1) / 2].second;
}

/// Fills `row` from its runs (those of its scenario and variant).
void aggregateRow(Row& row, const std::vector<const RunResult*>& mine) {
  std::vector<const RunValues*> ok;
  for (const RunResult* r : mine) {
    ++row.runs;
    row.failed += !r->values;
    row.success += r->success;
    if (r->values) ok.push_back(&*r->values);
  }
  for (const Metric& m : metricTable()) {
    std::optional<double> v;
    const std::vector<double> x = m.source ? valuesOf(ok, m.source) : std::vector<double>{};
    switch (m.stat) {
      case Stat::kScenario:
      case Stat::kVariant:
        continue;
      case Stat::kMedianRun:
        row.representative_seed = medianRun(mine, m.source);
        continue;
      case Stat::kRuns:
        v = row.runs;
        break;
      case Stat::kFailed:
        v = row.failed;
        break;
      case Stat::kSuccess:
        v = row.success;
        break;
      case Stat::kSuccessRate:
        if (row.runs > 0) v = static_cast<double>(row.success) / row.runs;
        break;
      case Stat::kMean:
        v = mean(x);
        break;
      case Stat::kStd:
        v = sampleStd(x);
        break;
      case Stat::kCount:
        v = static_cast<double>(x.size());
        break;
      case Stat::kSum:
        if (!x.empty()) v = std::accumulate(x.begin(), x.end(), 0.0);
        break;
    }
    row.values[m.column] = v;
  }
}

}  // namespace

std::vector<Row> aggregate(const std::vector<RunResult>& results) {
  std::vector<Row> rows;
  for (const RunResult& r : results) {
    const bool seen = std::any_of(rows.begin(), rows.end(), [&](const Row& x) {
      return x.scenario == r.job->scenario && x.variant == r.job->variant;
    });
    if (!seen) rows.push_back(Row{r.job->scenario, r.job->variant, 0, 0, 0, {}, std::nullopt});
  }
  for (Row& row : rows) {
    std::vector<const RunResult*> mine;
    for (const RunResult& r : results)
      if (r.job->scenario == row.scenario && r.job->variant == row.variant) mine.push_back(&r);
    aggregateRow(row, mine);
  }
  return rows;
}

namespace {

void writeTableCsv(const std::string& out, const std::vector<Row>& rows) {
  std::string csv = csvLine(tableColumns());
  for (const Row& row : rows) {
    std::vector<std::string> f;
    for (const Metric& m : metricTable()) {
      if (m.stat == Stat::kScenario) {
        f.push_back(row.scenario);
      } else if (m.stat == Stat::kVariant) {
        f.push_back(row.variant);
      } else if (m.stat == Stat::kMedianRun) {
        f.push_back(row.representative_seed ? std::to_string(*row.representative_seed) : "");
      } else {
        const auto it = row.values.find(m.column);
        f.push_back(tableText(m, it != row.values.end() ? it->second : std::nullopt));
      }
    }
    csv += csvLine(f);
  }
  detail::writeFile(fs::path(out) / "table.csv", csv);
}

/// How a table.md cell shows its columns.
enum class Form {
  kSuccess,  ///< "success/runs", then " (k failed)" when some failed
  kMeanStd,  ///< "mean ± std"; with a count column, " (n converged)" when not all did
  kMean,     ///< the value
  kOutOf,    ///< "a/b" ("—" when a is none)
  kSlash     ///< "a / b"
};

/// One cell of a table.md line: its heading, its form and the table columns it shows.
struct MdCell {
  const char* heading;
  Form form;
  std::vector<const char*> columns;
};

/// table.md: the paper's columns first.
const std::vector<MdCell>& mdCells() {
  static const std::vector<MdCell> c = {
      {"success", Form::kSuccess, {"success", "runs", "failed"}},
      {"conv. time (s)",
       Form::kMeanStd,
       {"convergence_time_s_mean", "convergence_time_s_std", "convergence_time_s_n"}},
      {"RMSE_error", Form::kMeanStd, {"rmse_error_mean", "rmse_error_std"}},
      {"RMSE_joint (flown)", Form::kMeanStd, {"rmse_joint_mean", "rmse_joint_std"}},
      {"RMSE_joint (generated)", Form::kMeanStd,
       {"rmse_joint_generated_mean", "rmse_joint_generated_std"}},
      {"settling (s)", Form::kMeanStd, {"settling_time_s_mean", "settling_time_s_std"}},
      {"osc. (1/s)", Form::kMeanStd, {"oscillation_hz_mean", "oscillation_hz_std"}},
      {"input viol.", Form::kMean, {"input_violations_mean"}},
      {"state viol.", Form::kMean, {"state_violations_mean"}},
      {"tag out of view", Form::kMean, {"tag_out_of_view_frames_mean"}},
      {"softened", Form::kMean, {"softened_steps_mean"}},
      {"coasted", Form::kMean, {"frames_coasted_mean"}},
      {"gate", Form::kOutOf, {"gate_crossed", "gate_runs"}},
      {"QP median / p99 (us)", Form::kSlash, {"qp_solve_us_median_mean", "qp_solve_us_p99_mean"}},
  };
  return c;
}

/// " (n converged)" when fewer runs than those that finished have the count column's source.
std::string convergedNote(const Row& r, const char* count) {
  const int n = static_cast<int>(*r.values.at(count));
  return n < r.runs - r.failed ? " (" + std::to_string(n) + " converged)" : "";
}

/// Column c of a row as table.md prints it ("—" for none).
std::string mdText(const Row& r, const char* c) {
  const auto v = r.values.at(c);
  return v ? fixed(v, metric(c).md_decimals) : std::string("—");
}

std::string mdCell(const Row& r, const MdCell& cell) {
  const auto& c = cell.columns;
  switch (cell.form) {
    case Form::kSuccess: {
      const int failed = static_cast<int>(*r.values.at(c[2]));
      return mdText(r, c[0]) + "/" + mdText(r, c[1]) +
             (failed ? " (" + std::to_string(failed) + " failed)" : "");
    }
    case Form::kMeanStd: {
      if (!r.values.at(c[0])) return c.size() > 2 ? "—" + convergedNote(r, c[2]) : std::string("—");
      std::string s = mdText(r, c[0]);
      if (r.values.at(c[1])) s += " ± " + mdText(r, c[1]);
      return c.size() > 2 ? s + convergedNote(r, c[2]) : s;
    }
    case Form::kMean:
      return mdText(r, c[0]);
    case Form::kOutOf:
      return r.values.at(c[0]) ? mdText(r, c[0]) + "/" + mdText(r, c[1]) : std::string("—");
    case Form::kSlash:
      return mdText(r, c[0]) + " / " + mdText(r, c[1]);
  }
  return "";
}

void writeTableMd(const std::string& out, const std::vector<Row>& rows) {
  std::string head = "| variant |", rule = "|---|";
  for (const MdCell& c : mdCells()) {
    head += " " + std::string(c.heading) + " |";
    rule += "---|";
  }
  std::string md, scenario;
  for (const Row& r : rows) {
    if (r.scenario != scenario) {
      scenario = r.scenario;
      md += (md.empty() ? "" : "\n") + std::string("### ") + scenario + "\n\n";
      md += head + "\n" + rule + "\n";
    }
    md += "| " + r.variant + " |";
    for (const MdCell& c : mdCells()) md += " " + mdCell(r, c) + " |";
    md += "\n";
  }
  detail::writeFile(fs::path(out) / "table.md", md);
}

}  // namespace

std::vector<Row> writeResults(const std::string& out, const std::vector<Job>& all_jobs,
                              const std::map<int, int>& exit_codes) {
  const std::vector<RunResult> results = collectResults(out, all_jobs, exit_codes);
  writeRunsCsv(out, results);
  const std::vector<Row> rows = aggregate(results);
  writeTableCsv(out, rows);
  writeTableMd(out, rows);
  return rows;
}

}  // namespace tcmpc::compare
