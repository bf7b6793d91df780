// The V4L2 source's rules that need neither a driver buffer nor a device node: the fourcc
// names, the option rules, the format it chooses from what a driver offers, the timestamp
// it keeps, the reasons it gives for a node that does not open, and the device listing's
// text. v4l2_convert.cpp alone (no image decoder) is what they link, so this program
// loads no OpenCV codecs (v4l2_test converts buffers and opens nodes). The kernel's own
// fourcc macros (<linux/videodev2.h>) are the reference.
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "tcmpc/replay/v4l2.h"
#include "v4l2_convert.h"

namespace tcmpc::replay {
namespace {
using v4l2::Layout;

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
