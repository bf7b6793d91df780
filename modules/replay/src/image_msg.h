// Image messages to grey, for ROS 1 and ROS 2 bags alike (internal to the replay module):
// sensor_msgs Image (raw pixels, any of the usual encodings) and CompressedImage (png, jpeg).
#pragma once

#include <visp3/core/vpImage.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace tcmpc::replay {

/// A sensor_msgs/Image's fields, its pixels not copied.
struct RawImageView {
  std::uint64_t width{0}, height{0};  // px
  std::string encoding;               // "mono8", "rgb8", ...
  bool big_endian{false};
  std::uint64_t step{0};  // bytes per row
  const std::uint8_t* data{nullptr};
  std::size_t size{0};  // bytes at data
};

/// Grey copy of a raw image. Colour goes through common::luma601 (as every other colour
/// input), mono16 keeps its high byte, YUV 4:2:2 keeps Y (the camera's own BT.601 luma).
/// @return false with *error set for another encoding or a malformed message.
bool rawToGrey(const RawImageView& msg, vpImage<unsigned char>* out, std::string* error);

/// Grey from a CompressedImage's bytes (png, jpeg: whatever OpenCV sniffs), decoded
/// IMREAD_UNCHANGED and converted by toGrey, exactly as an image file of a folder is.
/// @return false with *error set when they do not decode.
bool compressedToGrey(const std::string& format, const std::uint8_t* data, std::size_t size,
                      vpImage<unsigned char>* out, std::string* error);

}  // namespace tcmpc::replay
