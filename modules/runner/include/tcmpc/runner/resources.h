// What a run can take from outside instead of building it: the target detector and the
// renderer's offscreen context. Building them is most of a rendered run's start-up (the
// AprilTag family's decode table, Mesa's software rasteriser), so a process that runs many
// runs (a compare worker, compare/sweep.h) keeps one RunResources for all of them; a single
// run passes none and builds its own. Neither carries anything from one run to the next
// that changes a result: a detector keeps only reused buffers, a context only its
// framebuffer, and a run's output is byte-identical either way.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "tcmpc/config/config.h"
#include "tcmpc/detection/target_detector.h"
#include "tcmpc/render/renderer.h"

namespace tcmpc::runner {

class RunResources {
 public:
  /// The detector for cfg's detection, target and camera settings: the one an earlier
  /// run made when every one of those settings is the same, else a new one. One run at a
  /// time may use it. @throws std::invalid_argument for bad detector settings.
  detection::TargetDetector& detector(const config::AppConfig& cfg);
  /// The offscreen context for images of this size, opened on first use.
  /// @throws std::runtime_error when no EGL display can be opened.
  std::shared_ptr<render::OffscreenContext> renderContext(int width, int height);

 private:
  std::map<std::string, std::unique_ptr<detection::TargetDetector>> detectors_;
  std::map<std::pair<int, int>, std::shared_ptr<render::OffscreenContext>> contexts_;
};

/// resources->detector(cfg), or (no resources) a detector built into `own`.
detection::TargetDetector& detectorFor(const config::AppConfig& cfg, RunResources* resources,
                                       std::optional<detection::TargetDetector>& own);

}  // namespace tcmpc::runner
