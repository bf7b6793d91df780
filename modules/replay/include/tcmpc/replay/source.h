// Recorded image sequences for `tcmpc-ibvs replay` (docs/replay.md, docs/outputs.md): one interface
// over image folders, printf patterns, videos, MRPT rawlogs and ROS 1 bags, delivering
// grey frames with their timestamps, in order, and saying which frames it could not read.
#pragma once

#include <visp3/core/vpImage.h>

#include <limits>
#include <memory>
#include <optional>
#include <string>

#include "tcmpc/features/features.h"

namespace tcmpc::replay {

/// The input cannot be replayed at all (missing path, empty folder, not a container we
/// read, a bag without an image topic, mixed image sizes): the CLI exits 3 with what().
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One frame of the sequence, read or not.
struct SourceFrame {
  int index{0};   // position in the sequence, 0-based, unreadable frames included
  double t{0.0};  // timestamp, s, from the first frame of the sequence
  /// Capture instant on CLOCK_MONOTONIC (std::chrono::steady_clock), s; NaN when the
  /// source does not know it (files). Live sources: for latency and staleness checks.
  double capture_s{std::numeric_limits<double>::quiet_NaN()};
  std::string name;   // what names it for the user: file name, "frame 12", "topic @ stamp"
  bool ok{false};     // false: unreadable (corrupt, truncated): skipped, counted, warned
  std::string error;  // why it was skipped (ok false)
  bool timeout{false};  // ok false because no frame came in time (a camera), not a bad one
  vpImage<unsigned char> image;  // grey (colour sources are converted, BT.601 luma)
  /// The vehicle's roll and pitch when the image was taken, when the container has them
  /// (a rawlog's pose), rad: the virtual camera levels the corners with them.
  double decode_us{0.0};  // wall-clock time reading and decoding it took, us (every source
                          // measures it, on whichever thread it decodes)
  bool have_attitude{false};
  double roll{0.0};
  double pitch{0.0};
  /// Frames the camera's driver dropped just before this one (V4L2: a gap in its
  /// sequence numbers); 0 for sources that cannot tell.
  int dropped_before{0};
  /// The command sent at this frame, when the recording carries it (our rawlogs).
  std::optional<Eigen::Vector4d> u_flown;
};

/// Where a sequence's timestamps come from when its container has none.
struct SourceOptions {
  std::string topic;  // ROS bag: the image topic ("" = the only one, or an error listing them)
  /// MRPT rawlog: the sensorLabel of the image observations ("" = the only image sensor,
  /// or an error listing them).
  std::string sensor_label;
  /// Stereo pairs (rawlog CObservationStereoImages): the right image instead of the left.
  bool stereo_right{false};
  double fps{0.0};    // frames per second for sources without timestamps (0 = none given)
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  /// The next frame (ok or skipped), std::nullopt at the end. Never throws for one bad
  /// frame; throws InputError for a fault that ends the sequence (a frame whose size
  /// differs from the first, naming it).
  virtual std::optional<SourceFrame> next() = 0;
  /// The camera the container describes (rawlog cameraParams, bag CameraInfo), if any.
  virtual std::optional<features::CameraIntrinsics> intrinsics() const { return std::nullopt; }
  /// True when every frame carries the command that was flown (SourceFrame::u_flown).
  virtual bool flownCommands() const { return false; }
  /// True once the end was found cut short (the file ends inside a record): what followed
  /// is lost. Asked after the last next().
  virtual bool truncated() const { return false; }
  /// One line for the user: "folder runs/x/run_Images (215 images, timestamps.txt)".
  virtual std::string describe() const = 0;
};

/// Opens `path` as whichever it is: a folder of images (png, jpg, jpeg, pgm, ppm; natural
/// sort by name), a printf pattern (`img-%04d.png`), a video (OpenCV), an MRPT `.rawlog`,
/// or a ROS 1 `.bag`. Timestamps: the container's; else `timestamps.txt` beside the images
/// (one per line, s); else options.fps; else InputError saying how to give them.
/// @throws InputError naming the path and what is wrong.
std::unique_ptr<FrameSource> openSource(const std::string& path, const SourceOptions& options);

}  // namespace tcmpc::replay
