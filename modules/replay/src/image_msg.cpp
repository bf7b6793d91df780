#include "image_msg.h"

#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "grey.h"
#include "tcmpc/common/luma.h"

namespace tcmpc::replay {

bool rawToGrey(const RawImageView& msg, vpImage<unsigned char>* out, std::string* error) {
  const std::string& e = msg.encoding;
  // Byte offsets of R, G, B in a pixel (colour), or of the grey byte (gi).
  int bpp = 0, ri = -1, gi = -1, bi = -1;
  bool yuv = false;
  if (e == "mono8") {
    bpp = 1, gi = 0;
  } else if (e == "mono16") {
    bpp = 2, gi = msg.big_endian ? 0 : 1;  // the high byte: value >> 8
  } else if (e == "rgb8" || e == "rgba8") {
    bpp = e == "rgb8" ? 3 : 4, ri = 0, gi = 1, bi = 2;
  } else if (e == "bgr8" || e == "bgra8") {
    bpp = e == "bgr8" ? 3 : 4, ri = 2, gi = 1, bi = 0;
  } else if (e == "yuv422") {  // ROS's yuv422 is UYVY: U Y0 V Y1
    bpp = 2, gi = 1, yuv = true;
  } else if (e == "yuv422_yuy2" || e == "yuyv") {  // YUYV: Y0 U Y1 V
    bpp = 2, gi = 0, yuv = true;
  } else {
    *error = "encoding '" + e +
             "' is not read (mono8, mono16, rgb8, bgr8, rgba8, bgra8, yuv422, yuv422_yuy2)";
    return false;
  }
  const std::uint64_t w = msg.width, h = msg.height, step = msg.step;
  if (w == 0 || h == 0) {
    *error = "empty image (" + std::to_string(w) + "x" + std::to_string(h) + ")";
    return false;
  }
  // Checked before anything is allocated: a header may claim any size.
  if (step < w * bpp || msg.size < step * (h - 1) + w * bpp) {
    *error = e + " " + std::to_string(w) + "x" + std::to_string(h) + " with step " +
             std::to_string(step) + " needs " + std::to_string(step * h) + " bytes, has " +
             std::to_string(msg.size);
    return false;
  }
  out->resize(static_cast<unsigned>(h), static_cast<unsigned>(w));
  for (std::uint64_t y = 0; y < h; ++y) {
    const std::uint8_t* row = msg.data + y * step;
    unsigned char* q = (*out)[static_cast<unsigned>(y)];
    if (bpp == 1) {
      std::memcpy(q, row, static_cast<std::size_t>(w));
    } else if (yuv) {  // Y of pixel x: byte 4 (x / 2) + 2 (x % 2) + gi
      for (std::uint64_t x = 0; x < w; ++x) q[x] = row[4 * (x / 2) + 2 * (x % 2) + gi];
    } else if (ri < 0) {
      for (std::uint64_t x = 0; x < w; ++x) q[x] = row[x * bpp + gi];
    } else {
      for (std::uint64_t x = 0; x < w; ++x, row += bpp)
        q[x] = common::luma601(row[ri], row[gi], row[bi]);
    }
  }
  return true;
}

bool compressedToGrey(const std::string& format, const std::uint8_t* data, std::size_t size,
                      vpImage<unsigned char>* out, std::string* error) {
  const std::string what =
      "'" + format + "' CompressedImage of " + std::to_string(size) + " bytes";
  if (size == 0) {
    *error = "empty " + what;
    return false;
  }
  cv::Mat m;
  try {
    // imdecode does not write to its input; the Mat header only wraps the message's bytes.
    const cv::Mat bytes(1, static_cast<int>(size), CV_8UC1,
                        const_cast<std::uint8_t*>(data));
    m = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& ex) {
    *error = "cannot decode the " + what + " (" + ex.what() + ")";
    return false;
  }
  if (m.empty()) {
    *error = "cannot decode the " + what;
    return false;
  }
  if (!toGrey(m, out, error)) {
    *error = what + ": " + *error;
    return false;
  }
  return true;
}

}  // namespace tcmpc::replay
