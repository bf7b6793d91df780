// The V4L2 source without a camera: its conversions on synthetic driver buffers (row
// padding included), and what opening and listing say about nodes that are missing, not
// V4L2, or none at all (v4l2_rules_test holds the rules that need neither a buffer nor a
// node). The kernel's own fourcc macros (<linux/videodev2.h>) are the reference.
#include "tcmpc/replay/v4l2.h"

#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "tcmpc/common/luma.h"
#include "v4l2_convert.h"
#include "v4l2_device.h"

namespace tcmpc::replay {
namespace {
namespace fs = std::filesystem;
using v4l2::Layout;

constexpr unsigned char kPad = 0xEE;  // row padding: a value no test pixel has

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("tcmpc_v4l2_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// The luma every test frame carries, and chroma bytes unlike it (so that taking the
// wrong bytes of a YUV pair shows): Y in [5, 100], U and V in [150, 250].
unsigned char lumaAt(int x, int y) { return static_cast<unsigned char>(5 + 7 * x + 13 * y); }
unsigned char chromaAt(int x, int y, int k) {
  return static_cast<unsigned char>(150 + 3 * x + 5 * y + 40 * k);
}

bool isLuma(const vpImage<unsigned char>& g, int w, int h) {
  if (static_cast<int>(g.getWidth()) != w || static_cast<int>(g.getHeight()) != h) return false;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (g[y][x] != lumaAt(x, y)) return false;
  return true;
}

/// A packed YUV 4:2:2 buffer, rows `stride` bytes apart; `y_first` YUYV, else UYVY.
std::vector<unsigned char> yuv422(int w, int h, std::size_t stride, bool y_first) {
  std::vector<unsigned char> b(stride * h, kPad);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      unsigned char* p = &b[y * stride + 2 * x];
      const unsigned char c = chromaAt(x / 2, y, x % 2);  // U for even x, V for odd
      p[y_first ? 0 : 1] = lumaAt(x, y);
      p[y_first ? 1 : 0] = c;
    }
  return b;
}

bool convert(Layout l, const std::vector<unsigned char>& b, int w, int h, std::size_t stride,
             vpImage<unsigned char>* out, std::string* error) {
  return v4l2::bufferToGrey(l, b.data(), b.size(), w, h, stride, out, error);
}

// ------------------------------------------------------------------------ conversions

// GIVEN a YUYV frame whose rows carry 10 bytes of padding, WHEN converted, THEN the grey is
// exactly the Y bytes (neither the chroma nor the padding).
TEST(BufferToGrey, YuyvTakesTheYBytesAndSkipsTheRowPadding) {
  const int w = 6, h = 4;
  const std::size_t stride = 2 * w + 10;
  const auto b = yuv422(w, h, stride, true);
  vpImage<unsigned char> g;
  std::string error;
  ASSERT_TRUE(convert(Layout::kYEven, b, w, h, stride, &g, &error)) << error;
  EXPECT_TRUE(isLuma(g, w, h));
}

TEST(BufferToGrey, UyvyTakesTheOtherBytes) {
  const int w = 8, h = 3;
  const std::size_t stride = 2 * w + 4;
  const auto b = yuv422(w, h, stride, false);
  vpImage<unsigned char> g;
  std::string error;
  ASSERT_TRUE(convert(Layout::kYOdd, b, w, h, stride, &g, &error)) << error;
  EXPECT_TRUE(isLuma(g, w, h));
  // The same bytes read as YUYV are the chroma: not the luma.
  ASSERT_TRUE(convert(Layout::kYEven, b, w, h, stride, &g, &error)) << error;
  EXPECT_FALSE(isLuma(g, w, h));
}

// NV12 and YU12: the Y plane (padded rows) comes first, the chroma planes after it.
TEST(BufferToGrey, Nv12AndYu12TakeTheYPlane) {
  const int w = 6, h = 4;
  const std::size_t stride = w + 2;
  std::vector<unsigned char> b(stride * h + stride * h / 2, kPad);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) b[y * stride + x] = lumaAt(x, y);
  for (std::size_t i = stride * h; i < b.size(); ++i) b[i] = chromaAt(static_cast<int>(i), 0, 0);
  for (std::uint32_t code : {V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_YUV420}) {
    vpImage<unsigned char> g;
    std::string error;
    ASSERT_TRUE(convert(v4l2::layoutOf(code), b, w, h, stride, &g, &error)) << error;
    EXPECT_TRUE(isLuma(g, w, h)) << v4l2::fourccToString(code);
  }
}

TEST(BufferToGrey, GreyCopiesEachRowAndAStrideOfZeroMeansPacked) {
  const int w = 5, h = 3;
  std::vector<unsigned char> padded(8 * h, kPad), packed(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) padded[y * 8 + x] = packed[y * w + x] = lumaAt(x, y);
  vpImage<unsigned char> g;
  std::string error;
  ASSERT_TRUE(convert(Layout::kGrey, padded, w, h, 8, &g, &error)) << error;
  EXPECT_TRUE(isLuma(g, w, h));
  ASSERT_TRUE(convert(Layout::kGrey, packed, w, h, 0, &g, &error)) << error;
  EXPECT_TRUE(isLuma(g, w, h));
}

// BGR3 and RGB3 go through the project's BT.601 luma, each with its byte order.
TEST(BufferToGrey, Bgr3AndRgb3UseTheProjectsLuma) {
  const int w = 4, h = 3;
  const std::size_t stride = 3 * w + 3;
  std::vector<unsigned char> b(stride * h, kPad);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      unsigned char* p = &b[y * stride + 3 * x];
      p[0] = static_cast<unsigned char>(20 * x);
      p[1] = static_cast<unsigned char>(60 * y);
      p[2] = static_cast<unsigned char>(250 - 30 * x);
    }
  vpImage<unsigned char> bgr, rgb;
  std::string error;
  ASSERT_TRUE(convert(Layout::kBgr, b, w, h, stride, &bgr, &error)) << error;
  ASSERT_TRUE(convert(Layout::kRgb, b, w, h, stride, &rgb, &error)) << error;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const unsigned char* p = &b[y * stride + 3 * x];
      EXPECT_EQ(bgr[y][x], common::luma601(p[2], p[1], p[0])) << x << "," << y;
      EXPECT_EQ(rgb[y][x], common::luma601(p[0], p[1], p[2])) << x << "," << y;
    }
}

// A short frame (a USB packet lost) or a stride smaller than a row is a reason, not a read
// past the buffer; the last row needs no padding after it.
TEST(BufferToGrey, ShortFramesAndBadStridesAreReasons) {
  const int w = 6, h = 4;
  const std::size_t stride = 2 * w + 10;
  auto b = yuv422(w, h, stride, true);
  b.resize(stride * (h - 1) + 2 * w);  // the last row's padding cut off: still whole
  vpImage<unsigned char> g;
  std::string error;
  ASSERT_TRUE(convert(Layout::kYEven, b, w, h, stride, &g, &error)) << error;
  EXPECT_TRUE(isLuma(g, w, h));
  b.pop_back();
  EXPECT_FALSE(convert(Layout::kYEven, b, w, h, stride, &g, &error));
  EXPECT_NE(error.find("short frame: 77 bytes, 6x4 with bytesperline 22 needs 78"),
            std::string::npos)
      << error;
  EXPECT_FALSE(convert(Layout::kYEven, b, w, h, 2 * w - 2, &g, &error));
  EXPECT_NE(error.find("bytesperline 10 is less than a row of 12 bytes"), std::string::npos)
      << error;
  EXPECT_FALSE(convert(Layout::kNone, b, w, h, stride, &g, &error));
  EXPECT_FALSE(error.empty());
}

std::vector<unsigned char> jpegOf(const cv::Mat& m) {
  std::vector<unsigned char> bytes;
  EXPECT_TRUE(cv::imencode(".jpg", m, bytes, {cv::IMWRITE_JPEG_QUALITY, 95}));
  return bytes;
}

cv::Mat smoothGrey(int w, int h) {
  cv::Mat m(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<unsigned char>(y, x) = static_cast<unsigned char>(2 * x + y);
  return m;
}

double meanAbsDiff(const vpImage<unsigned char>& g, const cv::Mat& m) {
  double sum = 0.0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) sum += std::abs(g[y][x] - m.at<unsigned char>(y, x));
  return sum / (m.rows * m.cols);
}

// GIVEN MJPEG frames as a UVC camera sends them, WHEN converted, THEN a whole one decodes
// (also with zeros after its end marker), and a truncated, garbage or wrongly sized one
// is a frame with a reason.
TEST(BufferToGrey, MjpegDecodesAndACorruptFrameIsAReason) {
  const int w = 64, h = 48;
  const cv::Mat want = smoothGrey(w, h);
  std::vector<unsigned char> jpeg = jpegOf(want);
  vpImage<unsigned char> g;
  std::string error;
  ASSERT_TRUE(convert(Layout::kJpeg, jpeg, w, h, 0, &g, &error)) << error;
  EXPECT_LT(meanAbsDiff(g, want), 2.0);  // JPEG's loss at quality 95

  std::vector<unsigned char> padded = jpeg;
  padded.resize(jpeg.size() + 100, 0);
  EXPECT_TRUE(convert(Layout::kJpeg, padded, w, h, 0, &g, &error)) << error;

  const std::vector<unsigned char> cut(jpeg.begin(), jpeg.begin() + jpeg.size() / 2);
  EXPECT_FALSE(convert(Layout::kJpeg, cut, w, h, 0, &g, &error));
  EXPECT_NE(error.find("truncated MJPEG frame"), std::string::npos) << error;

  const std::vector<unsigned char> garbage(500, 0x5A);
  EXPECT_FALSE(convert(Layout::kJpeg, garbage, w, h, 0, &g, &error));
  EXPECT_NE(error.find("corrupt MJPEG frame of 500 bytes"), std::string::npos) << error;

  // Start and end markers but a mangled middle: the decoder itself refuses it.
  std::vector<unsigned char> mangled(jpeg.begin(), jpeg.begin() + 2);
  mangled.insert(mangled.end(), 300, 0x11);
  mangled.insert(mangled.end(), {0xFF, 0xD9});
  EXPECT_FALSE(convert(Layout::kJpeg, mangled, w, h, 0, &g, &error));
  EXPECT_NE(error.find("corrupt MJPEG"), std::string::npos) << error;

  EXPECT_FALSE(convert(Layout::kJpeg, jpeg, 2 * w, h, 0, &g, &error));
  EXPECT_NE(error.find("decodes to 64x48, the stream is 128x48"), std::string::npos) << error;
}

// Many UVC webcams send MJPEG without Huffman tables (the AVI1 convention: the decoder
// uses the standard ones). Such a frame, made by cutting the DHT segments out of a normal
// JPEG written with the standard tables, must decode.
TEST(BufferToGrey, MjpegWithoutHuffmanTablesDecodes) {
  const int w = 64, h = 48;
  const cv::Mat want = smoothGrey(w, h);
  const std::vector<unsigned char> jpeg = jpegOf(want);
  std::vector<unsigned char> stripped;
  std::size_t i = 0, removed = 0;
  while (i + 4 <= jpeg.size()) {  // walk the marker segments up to the scan
    if (jpeg[i] != 0xFF) break;
    const unsigned char marker = jpeg[i + 1];
    if (marker == 0xD8) {
      stripped.insert(stripped.end(), jpeg.begin() + i, jpeg.begin() + i + 2);
      i += 2;
      continue;
    }
    const std::size_t len = (jpeg[i + 2] << 8) | jpeg[i + 3];
    if (marker == 0xC4) {
      ++removed;
    } else {
      stripped.insert(stripped.end(), jpeg.begin() + i, jpeg.begin() + i + 2 + len);
    }
    i += 2 + len;
    if (marker == 0xDA) break;  // start of scan: the entropy-coded data follows
  }
  stripped.insert(stripped.end(), jpeg.begin() + i, jpeg.end());
  ASSERT_GT(removed, 0u);
  vpImage<unsigned char> g;
  std::string error;
  ASSERT_TRUE(convert(Layout::kJpeg, stripped, w, h, 0, &g, &error)) << error;
  EXPECT_LT(meanAbsDiff(g, want), 2.0);
}

// -------------------------------------------------------------------------- options

// Broken options are usage errors (std::invalid_argument: exit 2), found before the device
// is touched: not an InputError about the node.
TEST(V4l2Options, OpenRejectsThemBeforeTouchingTheDevice) {
  V4l2Options o;
  o.device = "/dev/video99";
  o.width = 0;
  EXPECT_THROW(openV4l2(o), std::invalid_argument);
}

// --------------------------------------------------------------------- opening nodes

std::string openError(const std::string& device) {
  V4l2Options o;
  o.device = device;
  try {
    openV4l2(o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(OpenV4l2, AMissingNodeIsAnInputErrorNamingIt) {
  ASSERT_FALSE(fs::exists("/dev/video99"));
  const std::string e = openError("/dev/video99");
  EXPECT_NE(e.find("/dev/video99: no such device node"), std::string::npos) << e;
  EXPECT_NE(e.find("--list-devices"), std::string::npos) << e;
}

TEST(OpenV4l2, ARegularFileOrAFolderIsNotAV4l2CaptureDevice) {
  const fs::path d = freshDir("regular");
  const fs::path file = d / "video0";
  std::ofstream(file) << "not a camera";
  std::string e = openError(file.string());
  EXPECT_NE(e.find(file.string() + ": not a V4L2 capture device (a regular file"),
            std::string::npos)
      << e;
  e = openError(d.string());
  EXPECT_NE(e.find(d.string() + ": not a V4L2 capture device (a folder"), std::string::npos) << e;
}

// /dev/null is a character device that opens, but VIDIOC_QUERYCAP is not its ioctl.
TEST(OpenV4l2, DevNullIsACharacterDeviceButNotV4l2) {
  const std::string e = openError("/dev/null");
  EXPECT_NE(e.find("/dev/null: not a V4L2 capture device (VIDIOC_QUERYCAP"), std::string::npos)
      << e;
}

// ------------------------------------------------------------------------- listing

// The listing finds what /dev holds (counted here independently); on this machine, none.
TEST(ListV4l2Devices, ListsEveryVideoNodeOfDevAndSaysWhenThereIsNone) {
  std::size_t nodes = 0;
  for (const auto& e : fs::directory_iterator("/dev")) {
    const std::string n = e.path().filename().string();
    if (n.rfind("video", 0) == 0 && n.size() > 5 &&
        n.find_first_not_of("0123456789", 5) == std::string::npos)
      ++nodes;
  }
  EXPECT_EQ(listV4l2Devices().size(), nodes);
  const std::string none = describeDevices({});
  EXPECT_EQ(none.rfind("no V4L2 devices found (/dev/video* is empty)", 0), 0u) << none;
}

TEST(ListV4l2Devices, NaturalOrderAndNodesThatCannotBeQueriedCarryTheReason) {
  EXPECT_EQ(v4l2::videoNodeNames(
                {"video10", "video2", "videoX", "video", "video0", "media0", "video1a", "video11"}),
            (std::vector<std::string>{"video0", "video2", "video10", "video11"}));
  const fs::path d = freshDir("list");
  for (const char* n : {"video10", "video0", "vbi0", "videos"}) std::ofstream(d / n) << "x";
  fs::create_symlink("/dev/null", d / "video3");
  const std::vector<V4l2Device> devices = v4l2::listDevicesIn(d.string());
  ASSERT_EQ(devices.size(), 3u);
  EXPECT_EQ(devices[0].path, (d / "video0").string());
  EXPECT_EQ(devices[1].path, (d / "video3").string());
  EXPECT_EQ(devices[2].path, (d / "video10").string());
  EXPECT_NE(devices[0].error.find("a regular file, not a character device"), std::string::npos)
      << devices[0].error;
  EXPECT_NE(devices[1].error.find("not a V4L2 device (VIDIOC_QUERYCAP"), std::string::npos)
      << devices[1].error;
  for (const V4l2Device& dev : devices) EXPECT_FALSE(dev.capture) << dev.path;
  EXPECT_TRUE(v4l2::listDevicesIn((d / "nope").string()).empty());
}

}  // namespace
}  // namespace tcmpc::replay
