// The sweep: every run of a compare config as a job (a child command line and a run
// folder), its deterministic shards, the job list file and the pool of worker processes.
#pragma once

#include <array>
#include <atomic>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "tcmpc/compare/config.h"

namespace tcmpc::compare {

/// One random start of an envelope (the quantities of EnvelopeRanges, drawn).
struct EnvelopeStart {
  double distance{0}, lateral{0}, vertical{0}, yaw_deg{0}, pixel_noise{0}, dropout{0};
  /// In the order of the runs.csv and jobs.csv columns.
  std::array<double, 6> values() const {
    return {distance, lateral, vertical, yaw_deg, pixel_noise, dropout};
  }
};

/// One run of the sweep.
struct Job {
  int index{0};  // position in the full sweep (scenario-major, then variant, then seed)
  std::string scenario, variant;
  int seed{0};                         // envelope: the start's index
  std::string dir;                     // relative to OUT: runs/<scenario>/<variant>/seed-<n>
  std::vector<std::string> args;       // the child's command line after the program name
  std::optional<EnvelopeStart> start;  // envelope scenarios only
};

/// Every run of the sweep, in its fixed order. @param timing false: --no-timing.
/// @throws CompareConfigError when two jobs would share a run folder (a config built in
/// code; loadCompareConfig refuses the names and seeds that would).
std::vector<Job> expand(const CompareConfig& cfg, bool timing);

/// `dir` has the form of a run folder expand writes, runs/<scenario>/<variant>/seed-<n> or
/// start-<n>, each name one plain path component: strictly under OUT, whatever the file it
/// was read from (jobs.csv, sweep.json) says.
bool isRunDir(const std::string& dir);

/// The file compare writes into each run folder before its child starts: what marks a
/// folder as a compare run that a later compare into the same OUT may remove.
inline constexpr const char* kRunMarker = "compare_job.txt";
/// The i-th of n deterministic slices (1-based): jobs with index % n == i - 1.
std::vector<Job> shard(const std::vector<Job>& jobs, int i, int n);
/// Parses "i/n". @throws CompareConfigError.
std::pair<int, int> parseShard(const std::string& text);

/// The sweep's job list (OUT/jobs.csv, the same in every shard) and back.
void writeJobs(const std::string& path, const std::vector<Job>& jobs);
/// @throws CompareConfigError when the file is missing, a line is malformed or names a
/// folder that is not a run folder (isRunDir) or is named twice.
std::vector<Job> readJobs(const std::string& path);

/// A job's envelope start in the runs.csv / jobs.csv column order; NaN (an empty field)
/// for a job that is not an envelope start.
std::array<double, 6> startValues(const Job& j);

struct SweepOptions {
  std::string program;  // the tcmpc-ibvs executable the workers run
  std::string out;      // OUT folder
  int jobs{1};          // worker processes, each running one run at a time
  /// Called after each finished run with (done, total, failed); may be empty.
  std::function<void(int, int, int)> progress{};
  /// Raised: no new run starts, and the workers are sent SIGINT so that the runs in
  /// progress end after their current frame (exit 130, marked interrupted).
  const std::atomic<bool>* stop{nullptr};
};

/// Runs the jobs in up to `jobs` worker processes (`program compare-worker`, worker.h),
/// each writing its run folder (kRunMarker, then the run's log.txt and outputs there). A
/// failed run is counted, never fatal; a worker that dies (a crash, a kill) loses only the
/// run it was running, whose code is the worker's (128 + the signal), and is replaced.
/// @return the exit code of each job, by job index (-1: not run, interrupted).
std::map<int, int> runSweep(const std::vector<Job>& jobs, const SweepOptions& options);

}  // namespace tcmpc::compare
