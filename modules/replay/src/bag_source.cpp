#include "bag_source.h"

namespace tcmpc::replay {

// Placeholder until the bag reader lands (issue 10, in progress on its own branch).
std::unique_ptr<FrameSource> openBag(const std::string& path, const SourceOptions&) {
  throw InputError(path + ": ROS bag replay is not built yet");
}

}  // namespace tcmpc::replay
