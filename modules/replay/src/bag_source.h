// ROS 1 bag source (internal to the replay module): sensor_msgs/Image and
// sensor_msgs/CompressedImage on one topic, sensor_msgs/CameraInfo for the intrinsics.
#pragma once

#include <memory>
#include <string>

#include "tcmpc/replay/source.h"

namespace tcmpc::replay {

/// @throws InputError naming the path: not a bag, no image topic (listing the topics and
/// types it has), several image topics and options.topic empty (listing them), a topic
/// that is not there.
std::unique_ptr<FrameSource> openBag(const std::string& path, const SourceOptions& options);

}  // namespace tcmpc::replay
