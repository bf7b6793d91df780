// The one frame loop of `simulate`, `replay` and `live` (docs/design.md): a feed hands
// over a frame, the detector finds the tag in it, the pipeline computes the command, the
// optional mission replaces it, a stop request turns it into the interrupted hover, the
// plant flies it, the scorer gives the error the metrics score, and the runner records
// it. What differs between the front ends lives in three small policy objects:
//   feed:   the simulated capture | recorded frames | the newest camera frame
//   plant:  the simulator | the autopilot link | none
//   scorer: the true feature error (simulation) | the measured error
#pragma once

#include <visp3/core/vpImage.h>

#include <Eigen/Core>
#include <array>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/detection/target_detector.h"
#include "tcmpc/pipeline/mission.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/runner/frame_reader.h"
#include "tcmpc/runner/image_frontend.h"
#include "tcmpc/runner/records.h"
#include "tcmpc/runner/runner.h"

namespace tcmpc::runner {

/// One frame as a feed hands it to the loop.
struct FeedFrame {
  /// kOk: process it; kCorrupt: warn and skip; kTimeout: no frame yet (the loop checks the
  /// stop request and the plant, then asks again); kEnd: the feed is over (`why` non-empty
  /// when it ended on a fault: a lost camera, a diverged simulation).
  ReadStatus status{ReadStatus::kEnd};
  std::string why{};   // kEnd: the fault; kCorrupt: why the frame was skipped
  std::string name{};  // names the frame in messages
  /// Time and attitude; the corners too when `detect` is false (the geometric camera).
  pipeline::Observation obs{};
  const vpImage<unsigned char>* image{nullptr};  // recorded with --save-images (may be null)
  bool detect{false};  // run the detector on `image` (false: obs holds the measurement)
  /// Steady-clock times, s: when the frame reached the loop, and when it was captured
  /// (NaN: unknown; the link then counts its latency from the arrival).
  double arrival_s{std::numeric_limits<double>::quiet_NaN()};
  double capture_s{std::numeric_limits<double>::quiet_NaN()};
  /// The attitude to store in run.rawlog with the frame (live: what ATTITUDE said).
  std::optional<std::array<double, 2>> recorded_attitude{};
};

/// Where frames come from.
class Feed {
 public:
  virtual ~Feed() = default;
  virtual FeedFrame next() = 0;
  /// After detection, before the pipeline (the simulator plants its outlier corners; the
  /// live feed stamps when the frame's command leaves, Observation::command_t).
  virtual void adjust(pipeline::Observation& /*obs*/, bool /*found*/) {}
};

/// Where the command goes.
class Plant {
 public:
  virtual ~Plant() = default;
  /// The frame's command, after the mission and the stop request, leaves now.
  /// @return the link's row of steps.csv (invalid without a link).
  virtual LinkRow apply(const Eigen::Vector4d& u, const FeedFrame& f, bool attitude) = 0;
  /// Non-empty once the plant has failed (the autopilot went silent): the run ends.
  virtual std::string fault() const { return {}; }
};

/// No vehicle: an open-loop replay.
class NoPlant final : public Plant {
 public:
  LinkRow apply(const Eigen::Vector4d&, const FeedFrame&, bool) override { return {}; }
};

/// What the metrics score.
class Scorer {
 public:
  virtual ~Scorer() = default;
  /// The error scored at this frame (nullopt: unknown) and, in simulation, the truth
  /// columns (*truth stays invalid elsewhere).
  virtual std::optional<Eigen::Vector4d> score(const FeedFrame& f,
                                               const pipeline::Observation& obs,
                                               const pipeline::StepRecord& r, TruthRow* truth) = 0;
};

/// The measured error, where the controller ran: replay and live have no truth.
class MeasuredScorer final : public Scorer {
 public:
  std::optional<Eigen::Vector4d> score(const FeedFrame&, const pipeline::Observation&,
                                       const pipeline::StepRecord& r, TruthRow*) override {
    return r.servoing ? std::optional<Eigen::Vector4d>(r.e) : std::nullopt;
  }
};

/// How the loop ended.
enum class LoopEnd {
  kDone,         ///< the feed ended, or the mission finished
  kInterrupted,  ///< a stop request: the last row is the interrupted hover
  kFeedFault,    ///< the feed ended on a fault (LoopResult::why)
  kPlantFault,   ///< the plant failed (LoopResult::why)
  kRecordFault,  ///< a record could not be written (LoopResult::why): the frame's command
                 ///< was the last; Runner::finish() then throws RecordingFailed
};

struct LoopResult {
  LoopEnd end{LoopEnd::kDone};
  std::string why{};
  int frames{0};                    // frames processed
  std::vector<double> pipeline_us;  // pipeline.step() wall time per frame, us
};

/// What one run is made of. The detector may be null when no feed frame asks for it.
struct LoopParts {
  Feed& feed;
  Plant& plant;
  Scorer& scorer;
  pipeline::Pipeline& pipeline;
  detection::TargetDetector* detector{nullptr};
  pipeline::Mission* mission{nullptr};
  /// Called once the mission moved on to the next gate of a course, before the next frame
  /// (the simulation retargets its camera); the loop itself restarts the pipeline and the
  /// detector's hint, whose old target is gone.
  std::function<void(int gate)> next_gate{};
};

/// Runs frames until the feed ends, the mission finishes, a stop request (the frame in
/// hand becomes the interrupted hover, is flown and recorded) or a fault; every frame is
/// recorded by `runner`. The summary's end fields (interrupted, abort_reason) are set.
/// @param hint where the detector looks first (updated every frame).
LoopResult runFrames(const LoopParts& parts, RoiHint& hint, Runner& runner);

}  // namespace tcmpc::runner
