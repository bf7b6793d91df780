#include "tcmpc/runner/frame_loop.h"

#include <chrono>
#include <iostream>

namespace tcmpc::runner {
namespace {

using Clock = std::chrono::steady_clock;

/// The loop's end for a frame that is not processed; nullopt: go on to the next frame.
std::optional<LoopResult> endWithoutFrame(const FeedFrame& f, const Runner& runner) {
  switch (f.status) {
    case ReadStatus::kOk:
      return std::nullopt;
    case ReadStatus::kCorrupt:  // the next good frame answers a stop request
      std::cerr << "warning: " << f.name << ": skipped (" << f.why << ")\n";
      return std::nullopt;
    case ReadStatus::kTimeout:  // no frame may come for a while: answer it now
      break;
    case ReadStatus::kEnd: {
      LoopResult r;
      r.end = f.why.empty() ? LoopEnd::kDone : LoopEnd::kFeedFault;
      r.why = f.why;
      return r;
    }
  }
  if (runner.stopRequested()) {
    LoopResult r;
    r.end = LoopEnd::kInterrupted;
    return r;
  }
  return std::nullopt;
}

/// Detection into the observation; the corners found (for the hint), if any.
std::optional<features::Corners> detect(const LoopParts& parts, const FeedFrame& f,
                                        const RoiHint& hint, pipeline::Observation* obs,
                                        DetectionRow* det) {
  if (!f.detect) return std::nullopt;
  obs->detected = false;
  if (!f.image || !parts.detector) return std::nullopt;
  return detectInto(*parts.detector, *f.image, hint, obs, det);
}

SourceFrame sourceFrame(const FeedFrame& f, const pipeline::Observation& obs) {
  SourceFrame s;
  s.detected = obs.detected;
  s.pixels = obs.pixels;
  s.image = f.image;
  s.attitude = f.recorded_attitude;
  return s;
}

}  // namespace

LoopResult runFrames(const LoopParts& parts, RoiHint& hint, Runner& runner) {
  LoopResult result;
  for (;;) {
    if (std::string why = parts.plant.fault(); !why.empty()) {
      result.end = LoopEnd::kPlantFault;
      result.why = std::move(why);
      break;
    }
    const FeedFrame f = parts.feed.next();
    if (f.status != ReadStatus::kOk) {
      if (std::optional<LoopResult> end = endWithoutFrame(f, runner)) {
        result.end = end->end;
        result.why = end->why;
        break;
      }
      continue;
    }
    pipeline::Observation obs = f.obs;
    DetectionRow det;
    const std::optional<features::Corners> found = detect(parts, f, hint, &obs, &det);
    parts.feed.adjust(obs, found.has_value());
    const Clock::time_point t0 = Clock::now();
    pipeline::StepRecord r = parts.pipeline.step(obs);
    result.pipeline_us.push_back(
        std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    hint.update(r, found);
    if (parts.mission) parts.mission->update(r);
    parts.pipeline.commandSent(r.u);
    const bool next_gate = parts.mission && parts.mission->takeGateChange();
    const bool stop = runner.stopRequested();
    if (stop) parts.pipeline.forceHover(r, pipeline::Fault::kInterrupted);
    const LinkRow link = parts.plant.apply(r.u, f, obs.have_attitude);
    TruthRow truth;
    const std::optional<Eigen::Vector4d> e = parts.scorer.score(f, obs, r, &truth);
    ++result.frames;
    try {
      runner.record(r, parts.pipeline.controller(), truth.valid ? &truth : nullptr, e, det,
                    sourceFrame(f, obs), link);
    } catch (const RecordingFailed& failed) {
      result.end = LoopEnd::kRecordFault;
      result.why = failed.what();
      break;
    }
    if (stop) {
      result.end = LoopEnd::kInterrupted;
      break;
    }
    if (parts.mission && parts.mission->finished(r.t)) break;
    if (next_gate) {
      parts.pipeline.restart();
      hint.forget();
      if (parts.next_gate) parts.next_gate(parts.mission->gate());
    }
  }
  if (result.end == LoopEnd::kDone) {  // a link that failed with the last frame
    if (std::string why = parts.plant.fault(); !why.empty()) {
      result.end = LoopEnd::kPlantFault;
      result.why = std::move(why);
    }
  }
  RunSummary& s = runner.summary();
  s.interrupted = result.end == LoopEnd::kInterrupted;
  if (result.end == LoopEnd::kFeedFault || result.end == LoopEnd::kPlantFault ||
      result.end == LoopEnd::kRecordFault)
    s.abort_reason = result.why;
  return result;
}

}  // namespace tcmpc::runner
