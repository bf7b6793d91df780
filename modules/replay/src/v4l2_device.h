// Querying V4L2 nodes (internal to the replay module; the tests point it at their own
// folders and files).
#pragma once

#include <string>
#include <vector>

#include "tcmpc/replay/v4l2.h"

namespace tcmpc::replay::v4l2 {

/// One node's identity and formats; `error` says why it could not be queried (no such
/// node, not a character device, permission, not V4L2). Never throws.
V4l2Device queryDevice(const std::string& path);

/// queryDevice for each `dir`/video<N>, in natural order; empty when `dir` cannot be read.
std::vector<V4l2Device> listDevicesIn(const std::string& dir);

}  // namespace tcmpc::replay::v4l2
