#include "tcmpc/runner/image_frontend.h"

#include <string>

#include "tcmpc/detection/tag_bitmap.h"

namespace tcmpc::runner {

std::optional<features::Corners> detectInto(detection::TagDetector& detector,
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

}  // namespace tcmpc::runner
