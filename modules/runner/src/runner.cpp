#include "tcmpc/runner/runner.h"

#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace tcmpc::runner {
namespace {

/// summary.json's text. JSON is UTF-8: a path that is not (a file system allows any
/// bytes) is written with U+FFFD for its bad bytes.
std::string summaryText(const RunSummary& s) {
  return s.toJson().dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace

Runner::Runner(const config::AppConfig& cfg, const RunOptions& options, RunSummary identity,
               int expected_frames)
    : cfg_(cfg),
      options_(options),
      summary_(std::move(identity)),
      stats_(cfg.control.mpc, cfg.metrics, expected_frames),
      total_s_(expected_frames * cfg.control.ts) {
  // Every output is opened before the first frame, so a bad path fails here; the folder
  // first, so that a --dump-qp into a fresh --out can be created. If one output cannot be
  // opened, the ones already created are removed again: a failed start leaves no files.
  std::vector<std::string> inputs = options_.inputs;
  inputs.push_back(cfg.camera.calibration_file);
  checkNotAnInput(options_.dump_qp, inputs, "--dump-qp");
  if (!options_.dump_qp.empty() && !options_.out_dir.empty()) {
    // The dump must not be (or overwrite) one of the run's own files.
    std::error_code ec;
    const std::filesystem::path dump = std::filesystem::weakly_canonical(options_.dump_qp, ec);
    for (const char* name : RunFolder::kRunFiles) {
      std::error_code ec2;
      if (!ec && dump == std::filesystem::weakly_canonical(
                             std::filesystem::path(options_.out_dir) / name, ec2))
        throw std::invalid_argument("--dump-qp " + options_.dump_qp + ": is the run's own " + name +
                                    " in --out " + options_.out_dir + ": choose another file");
    }
  }
  if (!options_.out_dir.empty()) folder_.emplace(options_.out_dir, inputs);
  try {
    if (!options_.dump_qp.empty()) dump_ = std::make_unique<QpDumpWriter>(options_.dump_qp);
    if (folder_) {
      steps_ = std::make_unique<StepsCsvWriter>(folder_->file("steps.csv").string(),
                                                options_.record_timing);
      const std::string yaml = config::toYaml(cfg_);
      folder_->writeAtomically("config.yaml", yaml);
      rawlog_ = std::make_unique<io::RawlogWriter>(
          folder_->file("run.rawlog").string(),
          options_.save_images ? folder_->file(RunFolder::kImagesDir).string() : "",
          cfg_.camera.intrinsics);
      rawlog_->writeConfig(yaml);
      if (options_.save_images) {
        // One time per stored image, so that `replay --input DIR/run_Images` needs no --fps.
        const std::string times =
            (folder_->file(RunFolder::kImagesDir) / "timestamps.txt").string();
        image_times_ = std::fopen(times.c_str(), "w");
        if (!image_times_) throw std::runtime_error(times + ": cannot create");
      }
    }
  } catch (...) {
    std::error_code ec;
    steps_.reset();
    rawlog_.reset();
    if (dump_) {
      dump_.reset();
      std::filesystem::remove(options_.dump_qp, ec);
    }
    if (folder_)
      for (const char* name : RunFolder::kRunFiles)
        std::filesystem::remove(folder_->file(name), ec);
    throw;
  }
}

Runner::~Runner() {
  if (image_times_) std::fclose(image_times_);
}

bool Runner::stopRequested() const { return options_.stop && options_.stop->load(); }

void Runner::record(const pipeline::StepRecord& r, const control::Controller& controller,
                    const TruthRow* truth, const std::optional<Eigen::Vector4d>& e_score,
                    const DetectionRow& det, const SourceFrame& source, const LinkRow& link) {
  stats_.add(r, e_score, det, truth);
  if (options_.on_step) options_.on_step(r);
  if (dump_ && r.control.has_qp && controller.lastQp(&qp_, &qp_x_, &qp_info_))
    dump_->write(r.frame, qp_, qp_x_, qp_info_);
  if (steps_) steps_->write(r, truth ? *truth : TruthRow{}, det, link);
  if (rawlog_) {
    io::RawlogFrame f;
    f.t = r.t;
    f.frame = r.frame;
    f.u = r.u;
    f.detected = source.detected;
    f.pixels = source.pixels;
    f.q_valid = r.servoing;
    f.q = r.q;
    if (truth && truth->valid)
      f.truth = io::RawlogPose{truth->x, truth->y, truth->z, truth->roll, truth->pitch, truth->yaw};
    f.attitude = source.attitude;
    f.image = options_.save_images ? source.image : nullptr;
    rawlog_->write(f);
    if (image_times_ && f.image && std::fprintf(image_times_, "%.9f\n", r.t) < 0)
      recording_error_ = (folder_->file(RunFolder::kImagesDir) / "timestamps.txt").string() +
                         ": write failed";
  }
  checkRecords();
  const double t_end = r.t + cfg_.control.ts;
  if (options_.progress && t_end >= next_progress_) {
    options_.progress(t_end, total_s_);
    next_progress_ += 1.0;
  }
}

void Runner::checkRecords() {
  if (recording_error_.empty() && steps_) recording_error_ = steps_->error();
  if (recording_error_.empty() && rawlog_) recording_error_ = rawlog_->error();
  if (!recording_error_.empty()) throw RecordingFailed(recording_error_);
}

RunSummary Runner::finish() {
  if (!recording_error_.empty()) {
    // Whatever can still be written is (a summary that says why the run ended), but the
    // run fails with its first error, not with the ones that follow from it.
    summary_.abort_reason = recording_error_;
    try {
      finishRecords();
    } catch (const std::exception&) {
    }
    throw RecordingFailed(recording_error_);
  }
  return finishRecords();
}

RunSummary Runner::finishRecords() {
  if (steps_) steps_->close();
  if (dump_) dump_->close();
  if (rawlog_) rawlog_->close();
  if (image_times_) {
    const bool bad = std::fclose(image_times_) != 0;
    image_times_ = nullptr;
    if (bad) throw std::runtime_error("run_Images/timestamps.txt: write failed");
  }
  stats_.fill(&summary_, cfg_.control.ts, options_.record_timing);
  summary_.deriveRates();
  if (folder_) folder_->writeAtomically("summary.json", summaryText(summary_));
  return summary_;
}

void recordFailedRun(const std::string& out_dir, const std::vector<std::string>& inputs,
                     RunSummary identity, const std::string& why, bool usage_error) {
  if (out_dir.empty()) return;
  try {
    identity.abort_reason = why;
    identity.deriveRates();
    const std::string text = summaryText(identity);
    if (RunFolder::openedByThisProcess(out_dir)) {
      // The folder holds this run's files: its own summary, when it got as far as writing
      // one, stands; else one is added beside what the run wrote.
      if (!std::filesystem::exists(std::filesystem::path(out_dir) / "summary.json"))
        writeFileAtomically(out_dir, "summary.json", text);
      return;
    }
    if (usage_error) return;
    const RunFolder folder(out_dir, inputs);  // the lock; earlier runs' files go
    folder.writeAtomically("summary.json", text);
  } catch (const std::exception&) {
    // The folder is busy, unwritable or an input: the error already said what failed.
  }
}

}  // namespace tcmpc::runner
