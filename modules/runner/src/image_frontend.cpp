#include "tcmpc/runner/image_frontend.h"

#include <string>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/detection/tag_bitmap.h"
#include "tcmpc/replay/source.h"

namespace tcmpc::runner {

std::optional<features::Corners> detectInto(detection::TargetDetector& detector,
                                            const vpImage<unsigned char>& image,
                                            const RoiHint& hint, pipeline::Observation* obs,
                                            DetectionRow* row) {
  const detection::Detection d = detector.detect(image, hint.predict());
  row->ran = true;
  row->source = d.source;
  row->detect_us = d.detect_us;
  row->tags_seen = d.tags_seen;
  if (!d.found) return std::nullopt;
  obs->detected = true;
  obs->pixels = d.pixels;
  return d.pixels;
}

void checkTargetId(const config::AppConfig& cfg) {
  const int codes = detection::tagFamilyCodes(cfg.detection.family);
  if (cfg.target.tag_id >= codes)
    throw config::ConfigError({"target.tag_id = " + std::to_string(cfg.target.tag_id) +
                               ": no such tag in detection.family " + cfg.detection.family +
                               " (ids 0.." + std::to_string(codes - 1) +
                               ", or -1 for the largest tag seen)"});
}

void checkFrameSize(const std::string& name, const vpImage<unsigned char>& image,
                    const features::CameraIntrinsics& k, const std::string& what) {
  if (static_cast<int>(image.getWidth()) == k.width &&
      static_cast<int>(image.getHeight()) == k.height)
    return;
  throw replay::InputError(name + " is " + std::to_string(image.getWidth()) + "x" +
                           std::to_string(image.getHeight()) + ", the calibration " +
                           std::to_string(k.width) + "x" + std::to_string(k.height) + ": " + what);
}

RunSummary runIdentity(const config::AppConfig& cfg, const std::string& scenario,
                       const std::string& error_source) {
  RunSummary s;
  s.controller = common::enumName(cfg.control.controller);
  s.kf = cfg.kf.enabled;
  s.seed = cfg.sim.seed;
  s.scenario = scenario;
  s.target = common::enumName(cfg.target.kind);
  s.error_source = error_source;
  return s;
}

}  // namespace tcmpc::runner
