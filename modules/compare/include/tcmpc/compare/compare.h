// `tcmpc-ibvs compare` (issue 12, DESIGN section 10): a sweep of controller variants over
// scenarios and seeds, each run a `simulate` (or `replay`) child process in its own run
// folder, aggregated into the paper's Table 1 form (table.csv, table.md) with a
// per-run index (runs.csv). Sharding (--shard i/n, compare-merge) and --jobs never change
// the table: it depends only on the runs' summaries, which --no-timing makes exact.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace tcmpc::compare {

/// A compare config that cannot be used: the CLI exits 2 with what().
class CompareConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One row of the table: a controller and its settings.
struct Variant {
  std::string name;        // "TC-MPC+KF"
  std::string controller;  // ibvs | mpc | mpc1 | mpc2 | tcmpc
  bool kf{true};
  std::vector<std::string> sets;  // extra --set key=value
};

/// Ranges a robustness envelope draws its random starts from (uniform, seeded).
struct EnvelopeRanges {
  double distance[2]{2.0, 3.5};     // m in front of the tag
  double lateral[2]{-1.0, 1.0};     // m, right +
  double vertical[2]{-0.5, 0.5};    // m, down +
  double yaw_deg[2]{-35.0, 35.0};   // deg
  double pixel_noise[2]{0.3, 0.3};  // px (geometric camera)
  double dropout[2]{0.0, 0.0};      // rate 0..0.95
};

/// One group of columns: a simulated scene (a config file and overrides), a replayed
/// dataset, or an envelope of random starts.
struct Scenario {
  std::string name;
  std::string config;             // simulate --config ("" = built-in defaults)
  std::vector<std::string> sets;  // --set key=value for every run of it
  std::string replay;             // a dataset to replay instead of simulating
  bool envelope{false};
  int starts{0};  // envelope: random starts drawn
  EnvelopeRanges ranges{};
};

struct CompareConfig {
  std::vector<Variant> variants;
  std::vector<Scenario> scenarios;
  std::vector<int> seeds{1, 2, 3, 4, 5};
  std::string camera_mode{"render"};  // simulate --camera-mode
  uint64_t envelope_seed{1};          // the envelopes' start generator
  std::string text;                   // the file as read (copied to OUT/compare.yaml)
};

/// Reads and checks a compare config (variants, scenarios, seeds or repeats); relative
/// paths are resolved from the file's folder. `repeats` > 0 replaces the seeds by 1..N.
/// @throws CompareConfigError naming the entry and what is wrong.
CompareConfig loadCompareConfig(const std::string& path, int repeats = 0);

/// One run of the sweep.
/// One random start of an envelope (the quantities of EnvelopeRanges, drawn).
struct EnvelopeStart {
  double distance{0}, lateral{0}, vertical{0}, yaw_deg{0}, pixel_noise{0}, dropout{0};
  /// In the order of the runs.csv and jobs.csv columns.
  std::array<double, 6> values() const {
    return {distance, lateral, vertical, yaw_deg, pixel_noise, dropout};
  }
};

struct Job {
  int index{0};  // position in the full sweep (scenario-major, then variant, then seed)
  std::string scenario, variant;
  int seed{0};                         // envelope: the start's index
  std::string dir;                     // relative to OUT: runs/<scenario>/<variant>/seed-<n>
  std::vector<std::string> args;       // the child's command line after the program name
  std::optional<EnvelopeStart> start;  // envelope scenarios only
};

/// Every run of the sweep, in its fixed order. @param timing false: --no-timing.
std::vector<Job> expand(const CompareConfig& cfg, bool timing);
/// The i-th of n deterministic slices (1-based): jobs with index % n == i - 1.
std::vector<Job> shard(const std::vector<Job>& jobs, int i, int n);
/// Parses "i/n". @throws CompareConfigError.
std::pair<int, int> parseShard(const std::string& text);

struct SweepOptions {
  std::string program;  // the tcmpc-ibvs executable the children run
  std::string out;      // OUT folder
  int jobs{1};          // parallel children
  /// Called after each finished run with (done, total, failed); may be empty.
  std::function<void(int, int, int)> progress{};
  const std::atomic<bool>* stop{nullptr};  // raised: no new run starts
};

/// Runs the jobs as child processes, at most `jobs` at a time, each writing its run
/// folder (and log.txt there). A failed run is counted, never fatal.
/// @return the exit code of each job, by job index (-1: not run, interrupted).
std::map<int, int> runSweep(const std::vector<Job>& jobs, const SweepOptions& options);

/// The aggregated row of one (scenario, variant).
struct Row {
  std::string scenario, variant;
  int runs{0}, failed{0}, success{0};
  std::map<std::string, std::optional<double>> values;  // column -> value (nullopt: none)
  std::optional<int> representative_seed;
};

/// The index of the runs (runs.csv) and the table (table.csv, table.md) from the run
/// folders of `jobs` under `out` and their exit codes (a job without a summary failed; one
/// with code -1 never started and is left out).
/// @return the rows, in the config's order.
std::vector<Row> writeResults(const std::string& out, const std::vector<Job>& all_jobs,
                              const std::map<int, int>& exit_codes);

/// The columns of table.csv, in order.
const std::vector<std::string>& tableColumns();

/// Tolerance of one table metric: worse than baseline by more than abs + rel |baseline|.
struct Tolerance {
  double abs{0.0};
  double rel{0.0};
};
/// Reads a tolerance file: `metric: {abs: A, rel: R}` per checked column.
/// @throws CompareConfigError.
std::map<std::string, Tolerance> loadTolerances(const std::string& path);

/// A baseline table.csv: (scenario, variant) -> column -> its text.
using Baseline = std::map<std::pair<std::string, std::string>, std::map<std::string, std::string>>;
/// Reads a table.csv written by compare (checked up front, before a sweep runs).
/// @throws CompareConfigError when it cannot be read or is not such a table (header).
Baseline loadBaseline(const std::string& path);

/// Compares rows with a baseline: one line per regression ("TC-MPC+KF on nominal:
/// rmse_error_mean 0.41 is worse than the baseline 0.35 by more than ..."); empty when
/// none. success_rate and gate_crossed are better higher, the rest lower.
/// @throws CompareConfigError for a baseline value that is not a number.
std::vector<std::string> regressions(const std::vector<Row>& rows, const Baseline& baseline,
                                     const std::map<std::string, Tolerance>& tolerances);

/// The sweep's job list (OUT/jobs.csv, the same in every shard) and back.
void writeJobs(const std::string& path, const std::vector<Job>& jobs);
std::vector<Job> readJobs(const std::string& path);

/// compare-merge: the union of shard folders' runs into `out` (the jobs.csv of every
/// folder must be the same), then writeResults over the whole sweep.
/// @throws CompareConfigError when the folders are not shards of one sweep.
std::vector<Row> merge(const std::vector<std::string>& dirs, const std::string& out);

}  // namespace tcmpc::compare
