// ROS 2 bag source (internal to the replay module): sensor_msgs/msg/Image and
// CompressedImage on one topic, CameraInfo for the intrinsics, from MCAP or sqlite3 storage.
#pragma once

#include <memory>
#include <string>

#include "tcmpc/replay/source.h"

namespace tcmpc::replay {

/// True for a .mcap or .db3 file, or a folder with a metadata.yaml.
bool isRos2Bag(const std::string& path);

/// @throws InputError naming the path: not MCAP / sqlite3, a metadata.yaml that lists no
/// readable file, no image topic (listing the topics and their types), several image
/// topics and options.topic empty (listing them), a topic that is not there.
std::unique_ptr<FrameSource> openRos2Bag(const std::string& path, const SourceOptions& options);

}  // namespace tcmpc::replay
