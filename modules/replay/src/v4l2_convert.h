// The V4L2 source's pure parts (internal to the replay module, unit-tested without a
// camera): fourcc names, pixel buffers to grey, option rules, choosing a format from what
// a driver offers, which timestamp a buffer gets, and the messages for failed opens.
#pragma once

#include <visp3/core/vpImage.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/replay/v4l2.h"

namespace tcmpc::replay::v4l2 {

/// "YUYV" -> v4l2_fourcc('Y','U','Y','V'); 1-4 printable ASCII characters, padded with
/// spaces ("Y16" -> "Y16 "); std::nullopt for anything else.
std::optional<std::uint32_t> fourccFromString(const std::string& s);
/// The inverse: trailing spaces dropped, '?' for a byte that is not printable, "-BE" when
/// bit 31 (v4l2_fourcc_be) is set.
std::string fourccToString(std::uint32_t code);

/// How the grey is taken from a buffer.
enum class Layout {
  kGrey,    // GREY: 1 byte per pixel
  kYEven,   // YUYV (YUY2), YVYU: Y in bytes 0 and 2 of each 4
  kYOdd,    // UYVY, VYUY: Y in bytes 1 and 3 of each 4
  kYPlane,  // NV12, NV21, YU12 (I420), YV12: a full-resolution Y plane first
  kBgr,     // BGR3: B G R, BT.601 luma
  kRgb,     // RGB3: R G B, BT.601 luma
  kJpeg,    // MJPG, JPEG: decoded by OpenCV as grey
  kNone,    // not converted
};
Layout layoutOf(std::uint32_t fourcc);
/// Bytes per pixel in a row of the (first) plane; 0 for kJpeg and kNone.
int bytesPerPixel(Layout layout);
/// The fourccs the options may name, in the order of the rule's message.
const std::vector<std::string>& convertibleFourccs();

/// Grey copy of a `width` x `height` frame of `layout` in `data` (`size` bytes, rows
/// `stride` bytes apart; stride 0 = tightly packed; ignored for kJpeg). JPEG must decode to
/// width x height. @return false with *error set (the reason, for SourceFrame::error) when
/// the buffer is too short, the stride too small, the JPEG corrupt or truncated (no
/// end-of-image marker), or the layout kNone. Never throws.
bool bufferToGrey(Layout layout, const unsigned char* data, std::size_t size, int width, int height,
                  std::size_t stride, vpImage<unsigned char>* out, std::string* error);

/// The options' rule violations as "v4l2.width = 0: must be in [1, 16384]", one per field,
/// "; "-joined; "" when they are valid. Aliases normalised first (see canonicalFourcc).
std::string optionsError(const V4l2Options& o);
/// The V4L2 fourcc for a name a user may type: "YUY2" -> "YUYV", "Y8"/"Y800" -> "GREY",
/// "I420" -> "YU12"; the rest unchanged.
std::string canonicalFourcc(const std::string& s);

/// One VIDIOC_ENUM_FRAMESIZES answer with its VIDIOC_ENUM_FRAMEINTERVALS rates.
struct SizeCaps {
  std::uint32_t min_w{0}, max_w{0}, step_w{1};  // px; a discrete size has min == max
  std::uint32_t min_h{0}, max_h{0}, step_h{1};  // px
  std::vector<double> fps;            // discrete rates, frames/s, driver order (empty: see range)
  double min_fps{0.0}, max_fps{0.0};  // a stepwise or continuous rate range; 0 = not known
  bool contains(int w, int h) const;
  /// The rate is offered (within 2 %, V4L2 rates are fractions), or the rates are unknown.
  bool offersRate(double fps_wanted) const;
  std::string text() const;  // as V4l2Format::sizes
};

/// One VIDIOC_ENUM_FMT answer with its sizes.
struct FormatCaps {
  std::uint32_t fourcc{0};
  std::string description;
  std::vector<SizeCaps> sizes;
  V4l2Format publicFormat() const;
};

/// The format to set: the requested fourcc (or alias: MJPG and JPEG match each other) or,
/// with none requested, the first convertible format by preference GREY, YUYV, MJPG, then
/// the rest in driver order, among those offering width x height at the rate.
/// @return its index in `offered`.
/// @throws InputError naming `device`: the format is not offered (listing the formats), no
/// offered format is convertible (listing them), the size is not offered (listing the
/// sizes of the format(s) in question), the rate is not offered at that size (listing the
/// rates).
std::size_t chooseFormat(const std::string& device, const std::vector<FormatCaps>& offered,
                         const V4l2Options& o);

/// The capture instant for a dequeued buffer, s on CLOCK_MONOTONIC: the buffer's
/// `stamp_s` when its `flags` say V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC and it is at most
/// 5 s before `now_s` (and not after it), else `now_s` (the time DQBUF returned).
double captureTime(std::uint32_t flags, double stamp_s, double now_s);

/// Why open(2) of `path` failed with `err` (errno), for "<path>: <reason>": EACCES gets the
/// video-group hint, ENOENT says there is no such node, EBUSY names another program.
std::string openErrorReason(const std::string& path, int err);

/// Frame rate of a V4L2 interval (numerator / denominator s): denominator / numerator,
/// 0 when either is 0.
double fpsOf(std::uint32_t numerator, std::uint32_t denominator);
/// "30", "7.5", "29.97": a rate in frames/s for messages.
std::string fpsText(double fps);

/// The node names of `dir` that are V4L2 video nodes ("video" + digits), in natural order.
std::vector<std::string> videoNodeNames(const std::vector<std::string>& names);

}  // namespace tcmpc::replay::v4l2
