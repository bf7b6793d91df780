// Live cameras for `tcmpc-ibvs live` (docs/replay.md, docs/outputs.md) through the Linux V4L2 API
// directly: mmap buffers with the driver's own capture timestamps, and a wait that never
// blocks longer than a timeout. A RealSense D435i's colour stream (a UVC node with YUYV
// 640x480 @ 30) works without the RealSense SDK. Frames come out as the same grey
// SourceFrame as the replay sources'.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "tcmpc/replay/source.h"

namespace tcmpc::replay {

/// What to open and how. Rules (openV4l2 throws std::invalid_argument naming the field,
/// e.g. "v4l2.width = 0: must be in [1, 16384]"): device not empty; pixel_format "" or one
/// of the fourccs we convert (GREY, YUYV, YUY2, YVYU, UYVY, VYUY, NV12, NV21, YU12, YV12,
/// BGR3, RGB3, MJPG, JPEG); width, height in [1, 16384]; fps in (0, 1000]; timeout_s in
/// (0, 3600].
struct V4l2Options {
  std::string device{"/dev/video0"};  // the V4L2 node
  /// fourcc ("YUYV", "MJPG", "GREY", "NV12", ...); "" = the first format the driver offers
  /// at this size and rate that we convert, preferring GREY, then YUYV, then MJPG.
  std::string pixel_format{};
  int width{640};    // px
  int height{480};   // px
  double fps{30.0};  // requested frame rate (VIDIOC_S_PARM), frames/s
  /// next() returns a frame with ok false and error "no frame for 1.0 s" when the driver
  /// delivers nothing for this long, s.
  double timeout_s{1.0};
};

/// One pixel format a device offers (VIDIOC_ENUM_FMT) with its frame sizes.
struct V4l2Format {
  std::string fourcc;       // "YUYV" (trailing spaces dropped: "Y16"; big-endian: "Y16-BE")
  std::string description;  // the driver's, "YUYV 4:2:2"
  /// "640x480@30,15" (discrete size, its frame rates in frames/s), "640x480" (rates not
  /// listed), "160x120-1280x720/8x8" (stepwise: min-max/step), rates as "@5-30" when a range.
  std::vector<std::string> sizes;
};

/// One /dev/video* node.
struct V4l2Device {
  std::string path;     // "/dev/video4"
  std::string card;     // VIDIOC_QUERYCAP card: "Intel(R) RealSense(TM) Depth Ca"
  std::string driver;   // "uvcvideo"
  std::string bus;      // bus_info: "usb-0000:00:14.0-2"
  bool capture{false};  // a single-planar video capture node with streaming I/O (openV4l2 can)
  std::vector<V4l2Format> formats;  // capture nodes only
  std::string error{};  // why it could not be queried ("" = it was): permission, not V4L2
};

/// The V4L2 nodes /dev/video0, /dev/video1, ... in natural order (video2 before video10).
/// A node that cannot be opened or is not V4L2 is listed with `error` set; never throws.
std::vector<V4l2Device> listV4l2Devices();

/// The text `tcmpc-ibvs live --list-devices` prints: per node its path, card, driver, bus,
/// and for capture nodes each format with its sizes and rates, marking the formats we do
/// not read; "no V4L2 devices found (/dev/video* is empty)..." with what to check when
/// `devices` is empty. Ends with a newline.
std::string describeDevices(const std::vector<V4l2Device>& devices);

/// Opens, configures and starts streaming `options.device` (4 mmap buffers). The source is
/// live: next() never returns std::nullopt. It waits at most options.timeout_s (frame
/// with ok false, error "no frame for 1.0 s", empty image, capture_s NaN, the index of the
/// next frame, not consumed); a frame the driver flags corrupt, too short or an MJPEG that
/// does not decode is a frame with ok false and the reason. It throws InputError when the
/// device goes away (unplugged). capture_s is the driver's buffer timestamp when it is on
/// CLOCK_MONOTONIC (uvcvideo: start of the frame), else the time the buffer was dequeued;
/// t = capture_s - the first frame's; name "frame N"; intrinsics() is std::nullopt (live
/// needs --camera). Not thread-safe: call next() from one thread (a grab thread); destroy
/// the source after that thread has returned from next().
/// @throws std::invalid_argument for options that break their rules (see V4l2Options).
/// @throws InputError naming the device and the reason: no such node, not a character
/// device, not a V4L2 capture device, permission denied (with the video-group hint),
/// busy, format, size or frame rate not offered (listing what is), or a failed set-up.
std::unique_ptr<FrameSource> openV4l2(const V4l2Options& options);

}  // namespace tcmpc::replay
