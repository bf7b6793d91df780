// Image files read one by one, decoded ahead on their own threads (internal to the replay
// module): the folder and pattern sources, and the EuRoC layout.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/replay/source.h"

namespace tcmpc::replay {

/// `files` with their times `t` (s, from the first; same length). `cut`: a last frame that
/// could not be listed (a row cut short), reported as one skipped frame; "" = none.
std::unique_ptr<FrameSource> openFileList(std::vector<std::filesystem::path> files,
                                          std::vector<double> t, std::string description,
                                          std::optional<features::CameraIntrinsics> intrinsics,
                                          std::string cut = "");

}  // namespace tcmpc::replay
