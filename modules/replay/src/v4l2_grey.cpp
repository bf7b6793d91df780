// A driver's buffer to grey: in a file of its own because MJPEG frames go through
// OpenCV's image codecs, which no other part of v4l2_convert.cpp needs (so a program
// using only those loads no codec libraries).
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tcmpc/common/luma.h"
#include "v4l2_convert.h"

namespace tcmpc::replay::v4l2 {
namespace {

bool jpegToGrey(const unsigned char* data, std::size_t size, int width, int height,
                vpImage<unsigned char>* out, std::string* error) {
  const std::string what = "MJPEG frame of " + std::to_string(size) + " bytes";
  if (size < 4 || data[0] != 0xFF || data[1] != 0xD8) {
    *error = "corrupt " + what + " (no JPEG start-of-image marker)";
    return false;
  }
  // Entropy-coded data never holds FF D9 (an FF there is stuffed as FF 00), so a frame cut
  // short has no end-of-image marker; drivers may pad after it, so search from the end.
  bool eoi = false;
  for (std::size_t i = size - 1; i >= 3 && !eoi; --i) eoi = data[i - 1] == 0xFF && data[i] == 0xD9;
  if (!eoi) {
    *error = "truncated " + what + " (no JPEG end-of-image marker)";
    return false;
  }
  cv::Mat m;
  try {
    // imdecode does not write to its input; the Mat header only wraps the driver's buffer.
    const cv::Mat bytes(1, static_cast<int>(size), CV_8UC1, const_cast<unsigned char*>(data));
    m = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& ex) {
    *error = "corrupt " + what + " (" + ex.what() + ")";
    return false;
  }
  if (m.empty() || m.type() != CV_8UC1) {
    *error = "corrupt " + what + " (OpenCV cannot decode it)";
    return false;
  }
  if (m.cols != width || m.rows != height) {
    *error = what + " decodes to " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
             ", the stream is " + std::to_string(width) + "x" + std::to_string(height);
    return false;
  }
  out->resize(static_cast<unsigned>(height), static_cast<unsigned>(width));
  for (int y = 0; y < height; ++y)
    std::memcpy((*out)[y], m.ptr<unsigned char>(y), static_cast<std::size_t>(width));
  return true;
}

}  // namespace

bool bufferToGrey(Layout layout, const unsigned char* data, std::size_t size, int width, int height,
                  std::size_t stride, vpImage<unsigned char>* out, std::string* error) {
  if (width <= 0 || height <= 0) {
    *error = "empty frame (" + std::to_string(width) + "x" + std::to_string(height) + ")";
    return false;
  }
  if (layout == Layout::kNone) {
    *error = "pixel format not converted to grey";
    return false;
  }
  if (data == nullptr || size == 0) {
    *error = "empty buffer (0 bytes)";
    return false;
  }
  if (layout == Layout::kJpeg) return jpegToGrey(data, size, width, height, out, error);
  const std::size_t w = static_cast<std::size_t>(width), h = static_cast<std::size_t>(height);
  const std::size_t row = w * static_cast<std::size_t>(bytesPerPixel(layout));
  if (stride == 0) stride = row;
  if (stride < row) {
    *error = "bytesperline " + std::to_string(stride) + " is less than a row of " +
             std::to_string(row) + " bytes";
    return false;
  }
  // The last row needs only its pixels, not the padding after them.
  const std::size_t need = stride * (h - 1) + row;
  if (size < need) {
    *error = "short frame: " + std::to_string(size) + " bytes, " + std::to_string(width) + "x" +
             std::to_string(height) + " with bytesperline " + std::to_string(stride) + " needs " +
             std::to_string(need);
    return false;
  }
  out->resize(static_cast<unsigned>(h), static_cast<unsigned>(w));
  for (std::size_t y = 0; y < h; ++y) {
    const unsigned char* p = data + y * stride;
    unsigned char* q = (*out)[static_cast<unsigned>(y)];
    switch (layout) {
      case Layout::kGrey:
      case Layout::kYPlane:
        std::memcpy(q, p, w);
        break;
      case Layout::kYEven:  // Y0 U Y1 V: pixel x's Y is byte 2x
        for (std::size_t x = 0; x < w; ++x) q[x] = p[2 * x];
        break;
      case Layout::kYOdd:  // U Y0 V Y1: byte 2x + 1
        for (std::size_t x = 0; x < w; ++x) q[x] = p[2 * x + 1];
        break;
      case Layout::kBgr:
        for (std::size_t x = 0; x < w; ++x, p += 3) q[x] = common::luma601(p[2], p[1], p[0]);
        break;
      case Layout::kRgb:
        for (std::size_t x = 0; x < w; ++x, p += 3) q[x] = common::luma601(p[0], p[1], p[2]);
        break;
      default:
        break;
    }
  }
  return true;
}

}  // namespace tcmpc::replay::v4l2
