// The V4L2 source without a camera: its conversions on synthetic driver buffers (row
// padding included), the format it chooses from what a driver offers, the timestamp it
// keeps, its option rules, and what it says about nodes that are missing, not V4L2, or
// none at all. The kernel's own fourcc macros (<linux/videodev2.h>) are the reference.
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

// ---------------------------------------------------------------------------- fourcc

TEST(Fourcc, MatchesTheKernelsCodesBothWays) {
  EXPECT_EQ(v4l2::fourccFromString("YUYV"), V4L2_PIX_FMT_YUYV);
  EXPECT_EQ(v4l2::fourccFromString("MJPG"), V4L2_PIX_FMT_MJPEG);
  EXPECT_EQ(v4l2::fourccFromString("GREY"), V4L2_PIX_FMT_GREY);
  EXPECT_EQ(v4l2::fourccFromString("NV12"), V4L2_PIX_FMT_NV12);
  EXPECT_EQ(v4l2::fourccFromString("Y16"), V4L2_PIX_FMT_Y16);  // padded: 'Y' '1' '6' ' '
  EXPECT_EQ(v4l2::fourccFromString("Y16-BE"), V4L2_PIX_FMT_Y16_BE);
  EXPECT_EQ(v4l2::fourccToString(V4L2_PIX_FMT_UYVY), "UYVY");
  EXPECT_EQ(v4l2::fourccToString(V4L2_PIX_FMT_YUV420), "YU12");
  EXPECT_EQ(v4l2::fourccToString(V4L2_PIX_FMT_Y16), "Y16");
  EXPECT_EQ(v4l2::fourccToString(V4L2_PIX_FMT_Y16_BE), "Y16-BE");
  EXPECT_EQ(v4l2::fourccToString(v4l2_fourcc('A', 1, 'B', 'C')), "A?BC");
  EXPECT_FALSE(v4l2::fourccFromString(""));
  EXPECT_FALSE(v4l2::fourccFromString("YUYVX"));
  EXPECT_FALSE(v4l2::fourccFromString(std::string("Y\x01UV")));
}

TEST(Fourcc, EachConvertibleNameHasALayoutAndDepthHasNone) {
  for (const std::string& name : v4l2::convertibleFourccs()) {
    const auto code = v4l2::fourccFromString(name);
    ASSERT_TRUE(code) << name;
    EXPECT_NE(v4l2::layoutOf(*code), Layout::kNone) << name;
  }
  EXPECT_EQ(v4l2::layoutOf(V4L2_PIX_FMT_YUYV), Layout::kYEven);
  EXPECT_EQ(v4l2::layoutOf(V4L2_PIX_FMT_UYVY), Layout::kYOdd);
  EXPECT_EQ(v4l2::layoutOf(V4L2_PIX_FMT_Z16), Layout::kNone);  // a RealSense depth node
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

TEST(V4l2Options, DefaultsAreValidAndEachBrokenRuleNamesItsField) {
  EXPECT_EQ(v4l2::optionsError(V4l2Options{}), "");
  const auto errorWith = [](auto change) {
    V4l2Options o;
    change(o);
    return v4l2::optionsError(o);
  };
  EXPECT_NE(
      errorWith([](V4l2Options& o) { o.width = 0; }).find("v4l2.width = 0: must be in [1, 16384]"),
      std::string::npos);
  EXPECT_NE(errorWith([](V4l2Options& o) { o.height = 20000; }).find("v4l2.height = 20000"),
            std::string::npos);
  EXPECT_NE(
      errorWith([](V4l2Options& o) { o.fps = 0.0; }).find("v4l2.fps = 0: must be in (0, 1000]"),
      std::string::npos);
  EXPECT_NE(errorWith([](V4l2Options& o) { o.fps = std::nan(""); }).find("v4l2.fps = nan"),
            std::string::npos);
  EXPECT_NE(errorWith([](V4l2Options& o) { o.timeout_s = -1.0; }).find("v4l2.timeout_s = -1"),
            std::string::npos);
  EXPECT_NE(errorWith([](V4l2Options& o) { o.device = ""; }).find("v4l2.device = ''"),
            std::string::npos);
  EXPECT_NE(errorWith([](V4l2Options& o) {
              o.pixel_format = "Z16";
            }).find("v4l2.pixel_format = 'Z16': not converted to grey; must be one of GREY"),
            std::string::npos);
  EXPECT_NE(errorWith([](V4l2Options& o) { o.pixel_format = "YUYV2"; }).find("fourcc of 1 to 4"),
            std::string::npos);
  EXPECT_EQ(errorWith([](V4l2Options& o) { o.pixel_format = "YUY2"; }), "");  // an alias
  // Both fields are named when both are wrong.
  const std::string two = errorWith([](V4l2Options& o) { o.width = -1, o.fps = -1; });
  EXPECT_NE(two.find("v4l2.width"), std::string::npos) << two;
  EXPECT_NE(two.find("v4l2.fps"), std::string::npos) << two;
}

// Broken options are usage errors (std::invalid_argument: exit 2), found before the device
// is touched: not an InputError about the node.
TEST(V4l2Options, OpenRejectsThemBeforeTouchingTheDevice) {
  V4l2Options o;
  o.device = "/dev/video99";
  o.width = 0;
  EXPECT_THROW(openV4l2(o), std::invalid_argument);
}

// ---------------------------------------------------------------- choosing a format

v4l2::SizeCaps discrete(std::uint32_t w, std::uint32_t h, std::vector<double> fps) {
  v4l2::SizeCaps z;
  z.min_w = z.max_w = w;
  z.min_h = z.max_h = h;
  z.fps = std::move(fps);
  return z;
}

v4l2::FormatCaps format(std::uint32_t fourcc, std::string description,
                        std::vector<v4l2::SizeCaps> sizes) {
  v4l2::FormatCaps f;
  f.fourcc = fourcc;
  f.description = std::move(description);
  f.sizes = std::move(sizes);
  return f;
}

// What a D435i's colour node lists through uvcvideo (YUYV only, firmware 5.x).
std::vector<v4l2::FormatCaps> d435iColour() {
  const std::vector<double> r{60, 30, 15, 6};
  return {format(
      V4L2_PIX_FMT_YUYV, "YUYV 4:2:2",
      {discrete(320, 180, r), discrete(320, 240, r), discrete(424, 240, r), discrete(640, 360, r),
       discrete(640, 480, r), discrete(848, 480, r), discrete(960, 540, r),
       discrete(1280, 720, {30, 15, 6}), discrete(1920, 1080, {30, 15, 6})})};
}

std::string chooseError(const std::vector<v4l2::FormatCaps>& offered, const V4l2Options& o) {
  try {
    v4l2::chooseFormat("/dev/video4", offered, o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// GIVEN a RealSense D435i's colour node, WHEN opened with the default options, THEN YUYV
// 640x480 @ 30 is chosen; its depth node (Z16 only) is refused with a hint to the others.
TEST(ChooseFormat, DefaultOptionsTakeTheD435iColourStream) {
  const auto colour = d435iColour();
  const std::size_t i = v4l2::chooseFormat("/dev/video4", colour, V4l2Options{});
  EXPECT_EQ(colour[i].fourcc, V4L2_PIX_FMT_YUYV);
  const std::vector<v4l2::FormatCaps> depth{
      format(V4L2_PIX_FMT_Z16, "16-bit Depth", {discrete(640, 480, {30})})};
  const std::string e = chooseError(depth, V4l2Options{});
  EXPECT_NE(e.find("/dev/video4: offers no pixel format converted to grey (it offers Z16 "
                   "640x480@30"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("RealSense"), std::string::npos) << e;
}

// Without a requested format: GREY, then YUYV, then MJPG, then the rest in driver order,
// among the formats offering the size at the rate.
TEST(ChooseFormat, PrefersGreyThenYuyvThenMjpegAmongThoseAtTheSizeAndRate) {
  const std::vector<v4l2::FormatCaps> offered{
      format(V4L2_PIX_FMT_MJPEG, "Motion-JPEG", {discrete(640, 480, {30})}),
      format(V4L2_PIX_FMT_NV12, "Y/UV 4:2:0", {discrete(640, 480, {30})}),
      format(V4L2_PIX_FMT_YUYV, "YUYV 4:2:2", {discrete(640, 480, {30})}),
      format(V4L2_PIX_FMT_GREY, "8-bit Greyscale", {discrete(1280, 800, {30})}),
      format(V4L2_PIX_FMT_Z16, "16-bit Depth", {discrete(640, 480, {30})})};
  EXPECT_EQ(v4l2::chooseFormat("d", offered, V4l2Options{}), 2u);  // YUYV: GREY lacks 640x480
  V4l2Options big;
  big.width = 1280, big.height = 800;
  EXPECT_EQ(v4l2::chooseFormat("d", offered, big), 3u);  // GREY
  auto slow_yuyv = offered;
  slow_yuyv[2].sizes = {discrete(640, 480, {10})};  // a webcam's YUYV at USB 2 speeds
  EXPECT_EQ(v4l2::chooseFormat("d", slow_yuyv, V4l2Options{}), 0u);  // MJPG
  slow_yuyv[0].sizes = {discrete(640, 480, {10})};
  EXPECT_EQ(v4l2::chooseFormat("d", slow_yuyv, V4l2Options{}), 1u);  // NV12, the only one left
  auto no_yuyv = offered;
  no_yuyv.erase(no_yuyv.begin() + 2);
  EXPECT_EQ(v4l2::chooseFormat("d", no_yuyv, V4l2Options{}), 0u);  // MJPG before NV12
}

TEST(ChooseFormat, ARequestedFormatSizeOrRateNotOfferedListsWhatIs) {
  const std::vector<v4l2::FormatCaps> offered{
      format(V4L2_PIX_FMT_YUYV, "YUYV 4:2:2",
             {discrete(640, 480, {30, 15}), discrete(1280, 720, {10})}),
      format(V4L2_PIX_FMT_JPEG, "JFIF JPEG", {discrete(640, 480, {30})})};
  V4l2Options o;
  o.pixel_format = "MJPG";  // matches the driver's JPEG
  EXPECT_EQ(v4l2::chooseFormat("/dev/video4", offered, o), 1u);
  o.pixel_format = "YUY2";  // the alias of YUYV
  EXPECT_EQ(v4l2::chooseFormat("/dev/video4", offered, o), 0u);
  o.pixel_format = "GREY";
  std::string e = chooseError(offered, o);
  EXPECT_NE(e.find("/dev/video4: does not offer the pixel format GREY; it offers YUYV "
                   "640x480@30,15  1280x720@10; JPEG 640x480@30"),
            std::string::npos)
      << e;
  o.pixel_format = "YUYV";
  o.width = 800, o.height = 600;
  e = chooseError(offered, o);
  EXPECT_NE(e.find("/dev/video4: YUYV is not offered at 800x600; its sizes: 640x480@30,15  "
                   "1280x720@10"),
            std::string::npos)
      << e;
  o.width = 640, o.height = 480, o.fps = 25;
  e = chooseError(offered, o);
  EXPECT_NE(e.find("/dev/video4: YUYV 640x480 is not offered at 25 frames/s; it runs at YUYV "
                   "640x480@30,15"),
            std::string::npos)
      << e;
  o.pixel_format = "";
  e = chooseError(offered, o);
  EXPECT_NE(e.find("640x480 is not offered at 25 frames/s; it runs at YUYV 640x480@30,15; "
                   "JPEG 640x480@30"),
            std::string::npos)
      << e;
  o.fps = 30, o.width = 320, o.height = 240;
  e = chooseError(offered, o);
  EXPECT_NE(e.find("no convertible pixel format is offered at 320x240"), std::string::npos) << e;
  EXPECT_NE(chooseError({}, V4l2Options{}).find("lists no pixel formats"), std::string::npos);
}

// Rates are fractions: 30 matches 30000/1001; a stepwise size takes any step of its grid;
// a size whose rates the driver does not list takes any rate.
TEST(ChooseFormat, RatesAndStepwiseSizes) {
  EXPECT_NEAR(v4l2::fpsOf(1001, 30000), 29.97, 1e-3);
  EXPECT_EQ(v4l2::fpsOf(0, 30), 0.0);
  EXPECT_TRUE(discrete(640, 480, {v4l2::fpsOf(1001, 30000)}).offersRate(30.0));
  EXPECT_FALSE(discrete(640, 480, {25.0}).offersRate(30.0));
  EXPECT_TRUE(discrete(640, 480, {}).offersRate(30.0));
  v4l2::SizeCaps step;
  step.min_w = 160, step.max_w = 1280, step.step_w = 8;
  step.min_h = 120, step.max_h = 720, step.step_h = 8;
  EXPECT_TRUE(step.contains(640, 480));
  EXPECT_FALSE(step.contains(644, 480));
  EXPECT_FALSE(step.contains(1288, 480));
  EXPECT_EQ(step.text(), "160x120-1280x720/8x8");
  step.min_fps = 5, step.max_fps = 30;
  EXPECT_EQ(step.text(), "160x120-1280x720/8x8@5-30");
  EXPECT_TRUE(step.offersRate(30.0));
  EXPECT_FALSE(step.offersRate(60.0));
  EXPECT_EQ(discrete(640, 480, {30, 7.5, v4l2::fpsOf(1001, 30000)}).text(), "640x480@30,7.5,29.97");
}

// ------------------------------------------------------------------------- timestamps

// The driver's stamp when it is on the monotonic clock and plausible (not in the future,
// not older than 5 s), else the time DQBUF returned.
TEST(CaptureTime, TheDriversMonotonicStampOnlyWhenPlausible) {
  const double now = 1000.0;
  const std::uint32_t mono = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  EXPECT_EQ(v4l2::captureTime(mono, now - 0.030, now), now - 0.030);
  EXPECT_EQ(
      v4l2::captureTime(mono | V4L2_BUF_FLAG_TSTAMP_SRC_SOE | V4L2_BUF_FLAG_DONE, now - 0.030, now),
      now - 0.030);
  EXPECT_EQ(v4l2::captureTime(V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN, now - 0.030, now), now);
  EXPECT_EQ(v4l2::captureTime(V4L2_BUF_FLAG_TIMESTAMP_COPY, now - 0.030, now), now);
  EXPECT_EQ(v4l2::captureTime(mono, now - 10.0, now), now);
  EXPECT_EQ(v4l2::captureTime(mono, now + 1.0, now), now);
  EXPECT_EQ(v4l2::captureTime(mono, 0.0, now), now);
}

TEST(SourceFrame, CaptureTimeIsNaNUnlessTheSourceKnowsIt) {
  EXPECT_TRUE(std::isnan(SourceFrame{}.capture_s));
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

TEST(OpenV4l2, PermissionAndBusyReasonsSayWhatToDo) {
  EXPECT_NE(v4l2::openErrorReason("/dev/video0", EACCES).find("add yourself to the video group"),
            std::string::npos);
  EXPECT_NE(v4l2::openErrorReason("/dev/video0", EBUSY).find("busy: another program"),
            std::string::npos);
  EXPECT_NE(v4l2::openErrorReason("/dev/video0", ENOENT).find("no such device node"),
            std::string::npos);
  EXPECT_NE(v4l2::openErrorReason("/dev/video0", EIO).find("cannot open ("), std::string::npos);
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

// A D435i as --list-devices shows it: its colour node's formats and sizes, its depth
// node's format marked, its metadata node, and a node that could not be opened.
TEST(DescribeDevices, RendersFormatsSizesAndProblems) {
  std::vector<V4l2Device> devices(4);
  devices[0].path = "/dev/video0";
  devices[0].card = "Intel(R) RealSense(TM) Depth Ca";
  devices[0].driver = "uvcvideo";
  devices[0].bus = "usb-0000:00:14.0-2";
  devices[0].capture = true;
  devices[0].formats = {V4l2Format{"Z16", "16-bit Depth", {"640x480@30,15"}}};
  devices[1] = devices[0];
  devices[1].path = "/dev/video1";
  devices[1].capture = false;
  devices[1].formats.clear();
  devices[2] = devices[0];
  devices[2].path = "/dev/video4";
  devices[2].formats = {V4l2Format{"YUYV", "YUYV 4:2:2", {"640x480@30,15", "1280x720@30"}},
                        V4l2Format{"GREY", "8-bit Greyscale", {}}};
  devices[3].path = "/dev/video6";
  devices[3].error = "permission denied: add yourself to the video group";
  const std::string s = describeDevices(devices);
  const std::string want =
      "/dev/video0: Intel(R) RealSense(TM) Depth Ca (uvcvideo, usb-0000:00:14.0-2)\n"
      "  Z16   16-bit Depth (not converted to grey):  640x480@30,15\n"
      "/dev/video1: Intel(R) RealSense(TM) Depth Ca (uvcvideo, usb-0000:00:14.0-2)\n"
      "  not a video capture node (metadata, output or multi-planar)\n"
      "/dev/video4: Intel(R) RealSense(TM) Depth Ca (uvcvideo, usb-0000:00:14.0-2)\n"
      "  YUYV  YUYV 4:2:2:  640x480@30,15  1280x720@30\n"
      "  GREY  8-bit Greyscale: sizes not listed\n"
      "/dev/video6:\n"
      "  permission denied: add yourself to the video group\n";
  EXPECT_EQ(s, want);
  // A listed format is what the driver's enumeration gave, in the sizes' own words.
  const V4l2Format f = format(V4L2_PIX_FMT_YUYV, "YUYV 4:2:2",
                              {discrete(640, 480, {30, 15}), discrete(1280, 720, {30})})
                           .publicFormat();
  EXPECT_EQ(f.fourcc, "YUYV");
  EXPECT_EQ(f.description, "YUYV 4:2:2");
  EXPECT_EQ(f.sizes, (std::vector<std::string>{"640x480@30,15", "1280x720@30"}));
}

}  // namespace
}  // namespace tcmpc::replay
