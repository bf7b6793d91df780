#include "v4l2_convert.h"

#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace tcmpc::replay::v4l2 {
namespace {

constexpr int kMaxSide = 16384;          // px, V4L2's own limit for most drivers
constexpr double kMaxFps = 1000.0;       // frames/s
constexpr double kMaxTimeout = 3600.0;   // s
constexpr double kRateTolerance = 0.02;  // relative: 30 matches 30000/1001 = 29.97
constexpr double kMaxStampAge = 5.0;     // s: an older "monotonic" stamp is not this boot's

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string joinRates(const std::vector<double>& fps) {
  std::string s;
  for (double f : fps) s += (s.empty() ? "" : ",") + fpsText(f);
  return s;
}

std::string sizesText(const FormatCaps& f) {
  if (f.sizes.empty()) return "sizes not listed by the driver";
  std::string s;
  for (const SizeCaps& z : f.sizes) s += (s.empty() ? "" : "  ") + z.text();
  return s;
}

/// "YUYV 640x480@30,15  1280x720@10; MJPG ..." for the formats that pass `keep`.
template <class Keep>
std::string formatsText(const std::vector<FormatCaps>& offered, Keep keep) {
  std::string s;
  for (const FormatCaps& f : offered) {
    if (!keep(f)) continue;
    s += (s.empty() ? "" : "; ") + fourccToString(f.fourcc) + " " + sizesText(f);
  }
  return s;
}

std::string allConvertible() {
  std::string s;
  for (const std::string& f : convertibleFourccs()) s += (s.empty() ? "" : ", ") + f;
  return s;
}

}  // namespace

std::optional<std::uint32_t> fourccFromString(const std::string& s_in) {
  std::string s = s_in;
  std::uint32_t be = 0;
  const std::string suffix = "-BE";
  if (s.size() > suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0) {
    s.resize(s.size() - suffix.size());
    be = 1u << 31;
  }
  if (s.empty() || s.size() > 4) return std::nullopt;
  for (char c : s)
    if (c < 0x20 || c > 0x7e) return std::nullopt;
  s.resize(4, ' ');
  return v4l2_fourcc(s[0], s[1], s[2], s[3]) | be;
}

std::string fourccToString(std::uint32_t code) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const unsigned c = (code >> (8 * i)) & (i == 3 ? 0x7fu : 0xffu);
    s += (c >= 0x20 && c <= 0x7e) ? static_cast<char>(c) : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  if (code & (1u << 31)) s += "-BE";
  return s;
}

Layout layoutOf(std::uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_GREY:
      return Layout::kGrey;
    case V4L2_PIX_FMT_YUYV:
    case v4l2_fourcc('Y', 'U', 'Y', '2'):  // not a V4L2 code; some drivers report it
    case V4L2_PIX_FMT_YVYU:
      return Layout::kYEven;
    case V4L2_PIX_FMT_UYVY:
    case V4L2_PIX_FMT_VYUY:
      return Layout::kYOdd;
    case V4L2_PIX_FMT_NV12:
    case V4L2_PIX_FMT_NV21:
    case V4L2_PIX_FMT_YUV420:  // YU12
    case V4L2_PIX_FMT_YVU420:  // YV12
      return Layout::kYPlane;
    case V4L2_PIX_FMT_BGR24:
      return Layout::kBgr;
    case V4L2_PIX_FMT_RGB24:
      return Layout::kRgb;
    case V4L2_PIX_FMT_MJPEG:
    case V4L2_PIX_FMT_JPEG:
      return Layout::kJpeg;
    default:
      return Layout::kNone;
  }
}

int bytesPerPixel(Layout layout) {
  switch (layout) {
    case Layout::kGrey:
    case Layout::kYPlane:
      return 1;
    case Layout::kYEven:
    case Layout::kYOdd:
      return 2;
    case Layout::kBgr:
    case Layout::kRgb:
      return 3;
    default:
      return 0;
  }
}

const std::vector<std::string>& convertibleFourccs() {
  static const std::vector<std::string> k{"GREY", "YUYV", "YUY2", "YVYU", "UYVY", "VYUY", "NV12",
                                          "NV21", "YU12", "YV12", "BGR3", "RGB3", "MJPG", "JPEG"};
  return k;
}

std::string canonicalFourcc(const std::string& s) {
  if (s == "YUY2") return "YUYV";
  if (s == "Y8" || s == "Y800") return "GREY";
  if (s == "I420") return "YU12";
  return s;
}

std::string optionsError(const V4l2Options& o) {
  std::vector<std::string> errors;
  if (o.device.empty()) errors.push_back("v4l2.device = '': must name a V4L2 node (/dev/videoN)");
  if (!o.pixel_format.empty()) {
    const std::string f = canonicalFourcc(o.pixel_format);
    const std::optional<std::uint32_t> code = fourccFromString(f);
    if (!code)
      errors.push_back("v4l2.pixel_format = '" + o.pixel_format +
                       "': must be a fourcc of 1 to 4 printable characters (YUYV, MJPG, ...) "
                       "or '' (the camera's first convertible one)");
    else if (layoutOf(*code) == Layout::kNone)
      errors.push_back("v4l2.pixel_format = '" + o.pixel_format +
                       "': not converted to grey; must be one of " + allConvertible() +
                       ", or '' (the camera's first convertible one)");
  }
  const auto side = [&](const char* name, int v) {
    if (v < 1 || v > kMaxSide)
      errors.push_back(std::string("v4l2.") + name + " = " + std::to_string(v) +
                       ": must be in [1, " + std::to_string(kMaxSide) + "] (px)");
  };
  side("width", o.width);
  side("height", o.height);
  if (!(o.fps > 0.0 && o.fps <= kMaxFps))
    errors.push_back("v4l2.fps = " + num(o.fps) + ": must be in (0, " + num(kMaxFps) +
                     "] (frames/s)");
  if (!(o.timeout_s > 0.0 && o.timeout_s <= kMaxTimeout))
    errors.push_back("v4l2.timeout_s = " + num(o.timeout_s) + ": must be in (0, " +
                     num(kMaxTimeout) + "] (s)");
  std::string s;
  for (const std::string& e : errors) s += (s.empty() ? "" : "; ") + e;
  return s;
}

bool SizeCaps::contains(int w, int h) const {
  if (w <= 0 || h <= 0) return false;
  const auto in = [](std::uint32_t v, std::uint32_t lo, std::uint32_t hi, std::uint32_t step) {
    return v >= lo && v <= hi && (v - lo) % std::max<std::uint32_t>(step, 1) == 0;
  };
  return in(static_cast<std::uint32_t>(w), min_w, max_w, step_w) &&
         in(static_cast<std::uint32_t>(h), min_h, max_h, step_h);
}

bool SizeCaps::offersRate(double f) const {
  if (!fps.empty())
    return std::any_of(fps.begin(), fps.end(),
                       [&](double r) { return std::abs(r - f) <= kRateTolerance * f; });
  if (max_fps > 0.0)
    return f >= min_fps * (1.0 - kRateTolerance) && f <= max_fps * (1.0 + kRateTolerance);
  return true;  // not listed: the driver decides
}

std::string SizeCaps::text() const {
  std::string s = std::to_string(min_w) + "x" + std::to_string(min_h);
  if (max_w != min_w || max_h != min_h)
    s += "-" + std::to_string(max_w) + "x" + std::to_string(max_h) + "/" + std::to_string(step_w) +
         "x" + std::to_string(step_h);
  if (!fps.empty())
    s += "@" + joinRates(fps);
  else if (max_fps > 0.0)
    s += "@" + fpsText(min_fps) + "-" + fpsText(max_fps);
  return s;
}

V4l2Format FormatCaps::publicFormat() const {
  V4l2Format f;
  f.fourcc = fourccToString(fourcc);
  f.description = description;
  for (const SizeCaps& z : sizes) f.sizes.push_back(z.text());
  return f;
}

std::size_t chooseFormat(const std::string& device, const std::vector<FormatCaps>& offered,
                         const V4l2Options& o) {
  const int w = o.width, h = o.height;
  const std::string size = std::to_string(w) + "x" + std::to_string(h);
  // A format whose driver lists no sizes may still take this one: S_FMT will tell.
  const auto hasSize = [&](const FormatCaps& f) {
    return f.sizes.empty() || std::any_of(f.sizes.begin(), f.sizes.end(),
                                          [&](const SizeCaps& z) { return z.contains(w, h); });
  };
  const auto fits = [&](const FormatCaps& f) {
    return f.sizes.empty() || std::any_of(f.sizes.begin(), f.sizes.end(), [&](const SizeCaps& z) {
             return z.contains(w, h) && z.offersRate(o.fps);
           });
  };
  // "YUYV 640x480@30,15; MJPG 640x480@30": the rates of the formats at this size.
  const auto ratesAtSize = [&](const auto& keep) {
    std::string s;
    for (const FormatCaps& f : offered) {
      if (!keep(f)) continue;
      for (const SizeCaps& z : f.sizes)
        if (z.contains(w, h))
          s += (s.empty() ? "" : "; ") + fourccToString(f.fourcc) + " " + z.text();
    }
    return s;
  };
  const std::string rate_msg = " at " + fpsText(o.fps) + " frames/s";
  if (offered.empty())
    throw InputError(device + ": the driver lists no pixel formats (VIDIOC_ENUM_FMT)");

  if (!o.pixel_format.empty()) {
    const std::string want = canonicalFourcc(o.pixel_format);
    const bool want_jpeg = want == "MJPG" || want == "JPEG";
    const auto matches = [&](const FormatCaps& f) {
      const std::string name = fourccToString(f.fourcc);
      return name == want || (want_jpeg && layoutOf(f.fourcc) == Layout::kJpeg);
    };
    const auto it = std::find_if(offered.begin(), offered.end(), matches);
    if (it == offered.end())
      throw InputError(device + ": does not offer the pixel format " + want + "; it offers " +
                       formatsText(offered, [](const FormatCaps&) { return true; }));
    for (std::size_t i = 0; i < offered.size(); ++i)
      if (matches(offered[i]) && fits(offered[i])) return i;
    if (!hasSize(*it))
      throw InputError(device + ": " + want + " is not offered at " + size +
                       "; its sizes: " + sizesText(*it));
    throw InputError(device + ": " + want + " " + size + " is not offered" + rate_msg +
                     "; it runs at " + ratesAtSize(matches) + " (frames/s)");
  }

  // Preference: GREY (no conversion), YUYV (the UVC default, Y is the camera's luma), MJPG
  // (a decode per frame), then the rest in the driver's order.
  const auto rank = [](std::uint32_t c) {
    return c == V4L2_PIX_FMT_GREY    ? 0
           : c == V4L2_PIX_FMT_YUYV  ? 1
           : c == V4L2_PIX_FMT_MJPEG ? 2
                                     : 3;
  };
  const auto convertible = [](const FormatCaps& f) { return layoutOf(f.fourcc) != Layout::kNone; };
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < offered.size(); ++i)
    if (convertible(offered[i])) order.push_back(i);
  if (order.empty())
    throw InputError(device + ": offers no pixel format converted to grey (it offers " +
                     formatsText(offered, [](const FormatCaps&) { return true; }) +
                     "; converted: " + allConvertible() +
                     "); a RealSense has several nodes: its colour stream is the one with YUYV");
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return rank(offered[a].fourcc) < rank(offered[b].fourcc);
  });
  for (std::size_t i : order)
    if (fits(offered[i])) return i;
  const auto sized = [&](const FormatCaps& f) { return convertible(f) && hasSize(f); };
  if (std::any_of(offered.begin(), offered.end(), sized))
    throw InputError(device + ": " + size + " is not offered" + rate_msg + "; it runs at " +
                     ratesAtSize(sized) + " (frames/s)");
  throw InputError(device + ": no convertible pixel format is offered at " + size +
                   "; the sizes: " + formatsText(offered, convertible));
}

double captureTime(std::uint32_t flags, double stamp_s, double now_s) {
  if ((flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) return now_s;
  const double age = now_s - stamp_s;
  // The stamp is truncated to microseconds, so it is never after now; the margin is for
  // rounding only.
  if (!(age >= -1e-6 && age <= kMaxStampAge)) return now_s;
  return stamp_s;
}

std::string openErrorReason(const std::string& path, int err) {
  switch (err) {
    case ENOENT:
      return "no such device node (is the camera plugged in? `tcmpc-ibvs live "
             "--list-devices` lists the nodes)";
    case EACCES:
    case EPERM:
      return "permission denied: add yourself to the video group (sudo usermod -aG video "
             "$USER, then log in again) or check `ls -l " +
             path + "`";
    case EBUSY:
      return "busy: another program is using the camera (`fuser " + path + "` names it)";
    case ENODEV:
    case ENXIO:
      return "no device behind the node (unplugged?)";
    default:
      return std::string("cannot open (") + std::strerror(err) + ")";
  }
}

double fpsOf(std::uint32_t numerator, std::uint32_t denominator) {
  if (numerator == 0 || denominator == 0) return 0.0;
  return static_cast<double>(denominator) / static_cast<double>(numerator);
}

std::string fpsText(double fps) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", fps);
  std::string s = buf;
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

std::vector<std::string> videoNodeNames(const std::vector<std::string>& names) {
  const std::string prefix = "video";
  std::vector<std::string> nodes;
  for (const std::string& n : names) {
    if (n.size() <= prefix.size() || n.compare(0, prefix.size(), prefix) != 0) continue;
    if (n.find_first_not_of("0123456789", prefix.size()) != std::string::npos) continue;
    nodes.push_back(n);
  }
  // Natural order: the numbers by value (by length, then digits: no overflow).
  std::sort(nodes.begin(), nodes.end(), [&](const std::string& a, const std::string& b) {
    return a.size() != b.size() ? a.size() < b.size() : a < b;
  });
  return nodes;
}

}  // namespace tcmpc::replay::v4l2

namespace tcmpc::replay {

std::string describeDevices(const std::vector<V4l2Device>& devices) {
  if (devices.empty())
    return "no V4L2 devices found (/dev/video* is empty): plug the camera in and check that "
           "its driver is loaded (`lsmod | grep uvcvideo`; a RealSense D435i's colour stream "
           "is a UVC node, no SDK needed); in a container, pass the node in (docker run "
           "--device /dev/video0)\n";
  std::string s;
  for (const V4l2Device& d : devices) {
    s += d.path + ":";
    if (!d.card.empty() || !d.driver.empty())
      s += " " + (d.card.empty() ? std::string("?") : d.card) + " (" + d.driver +
           (d.bus.empty() ? "" : ", " + d.bus) + ")";
    s += "\n";
    if (!d.error.empty()) {
      s += "  " + d.error + "\n";
      continue;
    }
    if (!d.capture) {
      s += "  not a video capture node (metadata, output or multi-planar)\n";
      continue;
    }
    if (d.formats.empty()) s += "  no pixel formats listed\n";
    for (const V4l2Format& f : d.formats) {
      std::string fourcc = f.fourcc;
      if (fourcc.size() < 4) fourcc.resize(4, ' ');
      s += "  " + fourcc + "  " + f.description;
      const std::optional<std::uint32_t> code = v4l2::fourccFromString(f.fourcc);
      if (!code || v4l2::layoutOf(*code) == v4l2::Layout::kNone) s += " (not converted to grey)";
      s += ":";
      if (f.sizes.empty()) s += " sizes not listed";
      for (const std::string& z : f.sizes) s += "  " + z;
      s += "\n";
    }
  }
  return s;
}

}  // namespace tcmpc::replay
