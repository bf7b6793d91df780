// The EuRoC / ASL dataset layout (internal to the replay module): mav0/cam0/data.csv
// (nanosecond stamps, file names), mav0/cam0/data/*.png and mav0/cam0/sensor.yaml.
#pragma once

#include <memory>
#include <string>

#include "tcmpc/replay/source.h"

namespace tcmpc::replay {

/// True for a folder holding mav0/ (a dataset root), or a camera folder (data.csv beside
/// data/ and sensor.yaml).
bool isEuroc(const std::string& path);

/// The camera options.sensor_label names ("" = cam0) of the dataset at `path` (its root,
/// its mav0, or the camera folder itself).
/// @throws InputError naming the file and line: no data.csv, a malformed row, stamps that
/// do not increase, a sensor.yaml without pinhole intrinsics or with a distortion model we
/// do not apply.
std::unique_ptr<FrameSource> openEuroc(const std::string& path, const SourceOptions& options);

}  // namespace tcmpc::replay
