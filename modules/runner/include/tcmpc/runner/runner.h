// The run records of every front end (docs/design.md): the frame loop (frame_loop.h)
// hands every frame's record to one Runner, which owns the run folder, the record writers
// (config.yaml, steps.csv, summary.json, run.rawlog, the QP dump) and the run statistics,
// and produces the typed summary.
#pragma once

#include <atomic>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/io/rawlog.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/runner/qp_dump.h"
#include "tcmpc/runner/records.h"
#include "tcmpc/runner/run_folder.h"
#include "tcmpc/runner/stats.h"
#include "tcmpc/runner/summary.h"

namespace tcmpc::runner {

class RunResources;  // resources.h

struct RunOptions {
  std::string out_dir{};     // created if missing; empty: write nothing
  bool record_timing{true};  // false: qp_solve_us columns are written as 0, so the run's
                             // files are byte-identical for the same seed and config
  std::string dump_qp{};     // JSON-lines file of every QP solved; empty: none
  bool save_images{false};   // store each camera image (PNG) beside run.rawlog
  /// Files and folders the run reads (the config file, a replayed dataset, a baseline):
  /// no output may be, hold or lie inside one (the camera calibration file and a replay's
  /// input are added by the runner and the front end).
  std::vector<std::string> inputs{};
  /// Called about once per second of run time with (t, duration), for progress output.
  std::function<void(double, double)> progress{};
  /// Called with every frame's record (tests, live plots); may be empty.
  std::function<void(const pipeline::StepRecord&)> on_step{};
  /// When it becomes true (installStopHandlers(), or a test) the run ends after the
  /// current frame, whose command becomes hover. May be null.
  const std::atomic<bool>* stop{nullptr};
  /// The detector and offscreen context to use (a compare worker's, kept across its
  /// runs); null: the run builds its own.
  RunResources* resources{nullptr};
};

/// A run record (steps.csv, run.rawlog, an image, the QP dump) could not be written: a
/// fault that ends the run at once (exit 3), since flying on would record nothing.
class RecordingFailed : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Runner {
 public:
  /// Opens every output before the first frame (folder, steps.csv, QP dump, config.yaml),
  /// so a bad path fails here and leaves no partial run.
  /// @param identity the summary's identity fields (controller, kf, seed, scenario,
  ///   error_source); the counts are filled by the statistics.
  /// @throws std::runtime_error naming the path that cannot be written,
  ///         std::invalid_argument when the QP dump would be one of the run's own files.
  Runner(const config::AppConfig& cfg, const RunOptions& options, RunSummary identity,
         int expected_frames);
  ~Runner();
  Runner(const Runner&) = delete;
  Runner& operator=(const Runner&) = delete;

  /// True once the stop flag is raised (check before sending a frame's command).
  bool stopRequested() const;

  /// One frame: its record, the controller that produced it (for the QP dump), the ground
  /// truth columns (simulation; nullptr elsewhere) and the error the metrics score.
  /// @throws RecordingFailed naming the file at its first write error.
  void record(const pipeline::StepRecord& r, const control::Controller& controller,
              const TruthRow* truth, const std::optional<Eigen::Vector4d>& e_score,
              const DetectionRow& det = {}, const SourceFrame& source = {},
              const LinkRow& link = {});
  /// The summary's front-end fields (gate crossing, phase times), set before finish().
  RunSummary& summary() { return summary_; }

  /// Flushes and closes steps.csv and the dump, writes summary.json (atomically) and
  /// returns the summary. @throws std::runtime_error on a write error; RecordingFailed
  /// (the first error, after writing what still can be) when record() threw it.
  RunSummary finish();

 private:
  /// @throws RecordingFailed once a record writer has failed.
  void checkRecords();
  RunSummary finishRecords();

  const config::AppConfig& cfg_;
  RunOptions options_;
  RunSummary summary_;
  RunStats stats_;
  std::optional<RunFolder> folder_{};
  std::unique_ptr<StepsCsvWriter> steps_{};
  std::unique_ptr<QpDumpWriter> dump_{};
  std::unique_ptr<io::RawlogWriter> rawlog_{};
  std::FILE* image_times_{nullptr};  // run_Images/timestamps.txt with --save-images
  std::string recording_error_{};  // the first write error of the run's records
  qp::Problem qp_{};
  Eigen::VectorXd qp_x_{};
  qp::Info qp_info_{};
  double next_progress_{1.0};
  double total_s_{0.0};
};

/// For a run that ended on an error before writing its summary.json (a camera, dataset or
/// autopilot that failed before the first frame, say): gives `out_dir` a summary.json
/// that says so: `identity` with `why` as its abort_reason and no frames. A folder this
/// process has not opened yet is opened first (taking its lock, removing what an earlier
/// run left), unless `usage_error`: a run refused for its flags leaves the folder as it
/// was. Never throws: when the folder cannot be had (another run holds it, it cannot be
/// written, it is an input) nothing is written.
void recordFailedRun(const std::string& out_dir, const std::vector<std::string>& inputs,
                     RunSummary identity, const std::string& why, bool usage_error);

}  // namespace tcmpc::runner
