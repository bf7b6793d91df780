#include "tcmpc/runner/resources.h"

namespace tcmpc::runner {

namespace {

/// Every setting a detector is built from, as text: the detection, target and camera
/// sections of a configuration that is otherwise the defaults. New fields of those
/// sections are part of the key without a change here.
std::string detectorKey(const config::AppConfig& cfg) {
  config::AppConfig k;
  k.detection = cfg.detection;
  k.target = cfg.target;
  k.camera.intrinsics = cfg.camera.intrinsics;
  return config::toYaml(k);
}

}  // namespace

detection::TargetDetector& RunResources::detector(const config::AppConfig& cfg) {
  const std::string key = detectorKey(cfg);
  auto it = detectors_.find(key);
  if (it == detectors_.end())
    it = detectors_
             .emplace(key, std::make_unique<detection::TargetDetector>(cfg.detection, cfg.target,
                                                                       cfg.camera.intrinsics))
             .first;
  // A run may have switched the tag it follows (a course's next gate): each run starts on
  // its configuration's.
  it->second->setTagId(cfg.target.tag_id);
  return *it->second;
}

std::shared_ptr<render::OffscreenContext> RunResources::renderContext(int width, int height) {
  auto& c = contexts_[{width, height}];
  if (!c) c = std::make_shared<render::OffscreenContext>(width, height);
  return c;
}

detection::TargetDetector& detectorFor(const config::AppConfig& cfg, RunResources* resources,
                                       std::optional<detection::TargetDetector>& own) {
  if (resources) return resources->detector(cfg);
  return own.emplace(cfg.detection, cfg.target, cfg.camera.intrinsics);
}

}  // namespace tcmpc::runner
