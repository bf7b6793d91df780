// V4L2 capture with the kernel API directly (no libv4l, no OpenCV videoio): the buffers'
// own timestamps are kept, and next() waits in poll() with a deadline, so a camera that
// stops never blocks the caller for longer than the timeout.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <utility>

#include "tcmpc/replay/v4l2.h"
#include "v4l2_convert.h"
#include "v4l2_device.h"

namespace tcmpc::replay {
namespace v4l2 {
namespace {

constexpr unsigned kBuffers = 4;  // requested; the driver may give more, at least 2
constexpr int kMaxEnum = 256;     // entries per VIDIOC_ENUM_* list (a buggy driver ends)
constexpr int kMaxRestarts = 3;   // EIO restarts without a good frame between them

/// ioctl(2), retried when a signal interrupts it.
int xioctl(int fd, unsigned long request, void* arg) {
  int r = 0;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

std::string text(const __u8* s, std::size_t n) {
  const char* c = reinterpret_cast<const char*>(s);
  return std::string(c, ::strnlen(c, n));
}

double nowSeconds() {
  // libstdc++'s steady_clock is CLOCK_MONOTONIC, the clock of V4L2's monotonic stamps.
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// A file descriptor closed once, on destruction.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(Fd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  Fd& operator=(Fd&& o) noexcept {
    std::swap(fd_, o.fd_);
    return *this;
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_{-1};
};

/// One mmap'ed driver buffer, unmapped on destruction.
class Mapping {
 public:
  Mapping(void* start, std::size_t length) : start_(start), length_(length) {}
  ~Mapping() {
    if (start_ != MAP_FAILED) ::munmap(start_, length_);
  }
  Mapping(Mapping&& o) noexcept
      : start_(std::exchange(o.start_, MAP_FAILED)), length_(std::exchange(o.length_, 0)) {}
  Mapping& operator=(Mapping&&) = delete;
  Mapping(const Mapping&) = delete;
  Mapping& operator=(const Mapping&) = delete;
  const unsigned char* data() const { return static_cast<const unsigned char*>(start_); }
  std::size_t length() const { return length_; }

 private:
  void* start_{MAP_FAILED};
  std::size_t length_{0};
};

/// Why `path` is not a node we could open, or "" when it is a character device.
std::string nodeProblem(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return openErrorReason(path, errno);
  if (S_ISCHR(st.st_mode)) return "";
  const char* kind = S_ISREG(st.st_mode)   ? "a regular file"
                     : S_ISDIR(st.st_mode) ? "a folder"
                                           : "not a character device";
  return std::string("not a V4L2 capture device (") + kind + ", not a character device node)";
}

/// The device's own capabilities (a node of a multi-node device), else the whole device's.
std::uint32_t capsOf(const v4l2_capability& cap) {
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
}

bool isCapture(std::uint32_t caps) {
  return (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
}

/// Why a node with `caps` cannot be captured from, or "".
std::string captureProblem(std::uint32_t caps) {
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE)
      return "not a V4L2 capture device this source reads (multi-planar capture only)";
    if (caps & V4L2_CAP_META_CAPTURE)
      return "not a V4L2 capture device (a metadata node: a UVC camera or RealSense has "
             "several nodes; `tcmpc-ibvs live --list-devices` shows which capture)";
    return "not a V4L2 capture device (no video capture capability)";
  }
  if (!(caps & V4L2_CAP_STREAMING))
    return "not a V4L2 capture device this source reads (no streaming I/O, read() only)";
  return "";
}

/// The rates at one discrete size (VIDIOC_ENUM_FRAMEINTERVALS), into `z`.
void enumerateRates(int fd, std::uint32_t fourcc, SizeCaps* z) {
  v4l2_frmivalenum iv{};
  iv.pixel_format = fourcc;
  iv.width = z->min_w;
  iv.height = z->min_h;
  for (iv.index = 0; iv.index < kMaxEnum && xioctl(fd, VIDIOC_ENUM_FRAMEINTERVALS, &iv) == 0;
       ++iv.index) {
    if (iv.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
      const double f = fpsOf(iv.discrete.numerator, iv.discrete.denominator);
      if (f > 0.0) z->fps.push_back(f);
      continue;
    }
    // Stepwise or continuous: one entry; the longest interval is the slowest rate.
    z->min_fps = fpsOf(iv.stepwise.max.numerator, iv.stepwise.max.denominator);
    z->max_fps = fpsOf(iv.stepwise.min.numerator, iv.stepwise.min.denominator);
    break;
  }
}

/// Every single-planar capture format with its sizes and rates (VIDIOC_ENUM_FMT,
/// VIDIOC_ENUM_FRAMESIZES, VIDIOC_ENUM_FRAMEINTERVALS). A driver that answers none of the
/// size queries gives formats without sizes.
std::vector<FormatCaps> enumerateFormats(int fd) {
  std::vector<FormatCaps> formats;
  v4l2_fmtdesc d{};
  d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (d.index = 0; d.index < kMaxEnum && xioctl(fd, VIDIOC_ENUM_FMT, &d) == 0; ++d.index) {
    FormatCaps f;
    f.fourcc = d.pixelformat;
    f.description = text(d.description, sizeof d.description);
    v4l2_frmsizeenum s{};
    s.pixel_format = d.pixelformat;
    for (s.index = 0; s.index < kMaxEnum && xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &s) == 0;
         ++s.index) {
      SizeCaps z;
      if (s.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        z.min_w = z.max_w = s.discrete.width;
        z.min_h = z.max_h = s.discrete.height;
        enumerateRates(fd, d.pixelformat, &z);
        f.sizes.push_back(std::move(z));
        continue;
      }
      z.min_w = s.stepwise.min_width;
      z.max_w = s.stepwise.max_width;
      z.step_w = std::max<std::uint32_t>(s.stepwise.step_width, 1);
      z.min_h = s.stepwise.min_height;
      z.max_h = s.stepwise.max_height;
      z.step_h = std::max<std::uint32_t>(s.stepwise.step_height, 1);
      f.sizes.push_back(std::move(z));
      break;  // stepwise and continuous have one entry
    }
    formats.push_back(std::move(f));
  }
  return formats;
}

/// "1.0", "0.25": the timeout as the message shows it.
std::string secondsText(double s) {
  std::string t = fpsText(s);
  if (t.find('.') == std::string::npos) t += ".0";
  return t;
}

class V4l2Source : public FrameSource {
 public:
  explicit V4l2Source(const V4l2Options& o)
      : path_(o.device), width_(o.width), height_(o.height), timeout_s_(o.timeout_s) {
    const std::string problem = nodeProblem(path_);
    if (!problem.empty()) throw InputError(path_ + ": " + problem);
    const int fd = ::open(path_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      const int e = errno;
      throw InputError(path_ + ": " + openErrorReason(path_, e));
    }
    fd_ = Fd(fd);

    v4l2_capability cap{};
    if (xioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
      const int e = errno;
      throw InputError(path_ + ": not a V4L2 capture device (VIDIOC_QUERYCAP: " + std::strerror(e) +
                       ")");
    }
    card_ = text(cap.card, sizeof cap.card);
    const std::string not_capture = captureProblem(capsOf(cap));
    if (!not_capture.empty()) throw InputError(path_ + " (" + card_ + "): " + not_capture);

    const std::vector<FormatCaps> offered = enumerateFormats(fd);
    const FormatCaps& chosen = offered[chooseFormat(path_, offered, o)];
    fourcc_ = chosen.fourcc;
    layout_ = layoutOf(fourcc_);
    setFormat(chosen);
    setRate(o.fps);
    mapBuffers();
    startStreaming();
    description_ = "V4L2 " + path_ + " (" + card_ + ", " + fourccToString(fourcc_) + " " +
                   std::to_string(width_) + "x" + std::to_string(height_) + " @ " +
                   (fps_ > 0.0 ? fpsText(fps_) + " fps" : "the driver's rate") + ")";
  }

  ~V4l2Source() override {
    // STREAMOFF returns the buffers to the application; the mappings and then the file
    // descriptor go with the members (declaration order reversed), which frees them.
    if (streaming_) {
      int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      xioctl(fd_.get(), VIDIOC_STREAMOFF, &type);
    }
  }
  V4l2Source(const V4l2Source&) = delete;
  V4l2Source& operator=(const V4l2Source&) = delete;

  std::optional<SourceFrame> next() override {
    using Clock = std::chrono::steady_clock;
    const Clock::time_point deadline =
        Clock::now() +
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s_));
    for (;;) {
      const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now());
      if (left.count() <= 0) return timeoutFrame();
      pollfd p{fd_.get(), POLLIN, 0};
      const int r = ::poll(&p, 1, static_cast<int>(left.count()));
      if (r < 0) {
        if (errno == EINTR) continue;  // the deadline stays
        fail("poll", errno);
      }
      if (r == 0) continue;  // the next turn returns the timeout frame
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      if (xioctl(fd_.get(), VIDIOC_DQBUF, &buf) != 0) {
        const int e = errno;
        if (e == EAGAIN) {
          // Readable but no buffer: a spurious wake-up, unless the driver signals an error
          // (every buffer is queued, so it has no other reason to).
          if (p.revents & (POLLERR | POLLHUP | POLLNVAL))
            throw InputError(path_ +
                             ": the driver signals an error and delivers no frame "
                             "(unplugged or stopped?)");
          continue;
        }
        if (e == EIO) return restartAfterIoError();
        fail("VIDIOC_DQBUF", e);
      }
      return frameOf(buf);
    }
  }

  std::string describe() const override { return description_; }

 private:
  [[noreturn]] void fail(const std::string& what, int err) const {
    if (err == ENODEV || err == ENXIO)
      throw InputError(path_ + ": the device is gone (" + what + ": " + std::strerror(err) +
                       "; unplugged?)");
    throw InputError(path_ + ": " + what + " failed (" + std::strerror(err) + ")");
  }

  void setFormat(const FormatCaps& chosen) {
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<std::uint32_t>(width_);
    fmt.fmt.pix.height = static_cast<std::uint32_t>(height_);
    fmt.fmt.pix.pixelformat = fourcc_;
    fmt.fmt.pix.field = V4L2_FIELD_ANY;
    if (xioctl(fd_.get(), VIDIOC_S_FMT, &fmt) != 0) {
      const int e = errno;
      if (e == EBUSY)
        throw InputError(path_ + ": busy: another program is streaming from it (`fuser " + path_ +
                         "` names it)");
      fail("VIDIOC_S_FMT " + fourccToString(fourcc_), e);
    }
    // Drivers adjust what they cannot do instead of refusing it.
    const v4l2_pix_format& pix = fmt.fmt.pix;
    if (pix.pixelformat != fourcc_ || static_cast<int>(pix.width) != width_ ||
        static_cast<int>(pix.height) != height_) {
      std::string sizes;
      for (const SizeCaps& z : chosen.sizes) sizes += (sizes.empty() ? "" : "  ") + z.text();
      throw InputError(path_ + ": asked for " + fourccToString(fourcc_) + " " +
                       std::to_string(width_) + "x" + std::to_string(height_) +
                       ", the driver set " + fourccToString(pix.pixelformat) + " " +
                       std::to_string(pix.width) + "x" + std::to_string(pix.height) +
                       (sizes.empty() ? "" : "; its sizes: " + sizes));
    }
    if (pix.field != V4L2_FIELD_NONE && pix.field != V4L2_FIELD_ANY)
      throw InputError(path_ + ": the driver delivers interlaced fields (v4l2_field " +
                       std::to_string(pix.field) + "): progressive frames only");
    stride_ = pix.bytesperline;  // 0 (compressed, or an old driver): tightly packed
  }

  void setRate(double fps) {
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_.get(), VIDIOC_G_PARM, &parm) != 0) return;  // rate not settable, not known
    if (!(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      fps_ = fpsOf(parm.parm.capture.timeperframe.numerator,
                   parm.parm.capture.timeperframe.denominator);
      return;  // the driver's fixed rate (0: not known)
    }
    // 30 -> 1/30 s; 29.97 -> 1000/29970 s.
    v4l2_fract& tpf = parm.parm.capture.timeperframe;
    const bool whole = std::abs(fps - std::round(fps)) < 1e-9;
    tpf.numerator = whole ? 1 : 1000;
    tpf.denominator = static_cast<std::uint32_t>(std::lround(whole ? fps : fps * 1000.0));
    if (xioctl(fd_.get(), VIDIOC_S_PARM, &parm) != 0) {
      const int e = errno;
      fail("VIDIOC_S_PARM " + fpsText(fps) + " frames/s", e);
    }
    // The driver answers with the rate it set, the nearest it has.
    fps_ = fpsOf(tpf.numerator, tpf.denominator);
    if (fps_ > 0.0 && std::abs(fps_ - fps) > 0.02 * fps)
      throw InputError(path_ + ": asked for " + fpsText(fps) + " frames/s, the driver set " +
                       fpsText(fps_));
  }

  void mapBuffers() {
    v4l2_requestbuffers req{};
    req.count = kBuffers;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_.get(), VIDIOC_REQBUFS, &req) != 0) {
      const int e = errno;
      if (e == EINVAL) throw InputError(path_ + ": the driver does not stream into mmap buffers");
      if (e == EBUSY)
        throw InputError(path_ + ": busy: another program is streaming from it (`fuser " + path_ +
                         "` names it)");
      fail("VIDIOC_REQBUFS", e);
    }
    if (req.count < 2)
      throw InputError(path_ + ": the driver gave " + std::to_string(req.count) +
                       " buffer(s), streaming needs at least 2");
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      buf.index = i;
      if (xioctl(fd_.get(), VIDIOC_QUERYBUF, &buf) != 0) fail("VIDIOC_QUERYBUF", errno);
      void* p =
          ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_.get(), buf.m.offset);
      if (p == MAP_FAILED) {
        const int e = errno;
        fail("mmap of buffer " + std::to_string(i), e);
      }
      buffers_.emplace_back(p, buf.length);
    }
  }

  void queue(std::uint32_t index) {
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    buf.index = index;
    if (xioctl(fd_.get(), VIDIOC_QBUF, &buf) != 0) fail("VIDIOC_QBUF", errno);
  }

  void startStreaming() {
    for (std::uint32_t i = 0; i < buffers_.size(); ++i) queue(i);
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_.get(), VIDIOC_STREAMON, &type) != 0) fail("VIDIOC_STREAMON", errno);
    streaming_ = true;
  }

  /// EIO: the driver's queue is in error (a USB hiccup); STREAMOFF takes every buffer
  /// back, STREAMON starts again. Too many in a row end the sequence.
  std::optional<SourceFrame> restartAfterIoError() {
    if (++restarts_ > kMaxRestarts)
      throw InputError(path_ + ": the driver keeps failing (VIDIOC_DQBUF: EIO, " +
                       std::to_string(kMaxRestarts) + " restarts without a frame)");
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_.get(), VIDIOC_STREAMOFF, &type) != 0) fail("VIDIOC_STREAMOFF", errno);
    streaming_ = false;
    have_sequence_ = false;
    startStreaming();
    SourceFrame f = emptyFrame();
    f.error = "the driver reported an I/O error (VIDIOC_DQBUF: EIO); streaming restarted";
    return f;
  }

  /// Not a frame: the source's name, the next frame's index (not consumed), no capture.
  SourceFrame emptyFrame() const {
    SourceFrame f;
    f.index = index_;
    f.name = "V4L2 " + path_;
    f.t = t0_ ? nowSeconds() - *t0_ : 0.0;
    return f;
  }

  SourceFrame timeoutFrame() const {
    SourceFrame f = emptyFrame();
    f.error = "no frame for " + secondsText(timeout_s_) + " s";
    f.timeout = true;
    return f;
  }

  SourceFrame frameOf(const v4l2_buffer& buf) {
    const double now = nowSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    if (buf.index >= buffers_.size())
      throw InputError(path_ + ": the driver returned buffer " + std::to_string(buf.index) +
                       " of " + std::to_string(buffers_.size()));
    SourceFrame f;
    f.index = index_++;
    f.name = "frame " + std::to_string(f.index);
    const double stamp = static_cast<double>(buf.timestamp.tv_sec) +
                         1e-6 * static_cast<double>(buf.timestamp.tv_usec);
    f.capture_s = captureTime(buf.flags, stamp, now);
    // The driver numbers every frame it captures: a gap is frames it dropped (the queue
    // was full: we were slow). A restart of streaming may start the count again.
    if (have_sequence_ && buf.sequence > last_sequence_ + 1)
      f.dropped_before = static_cast<int>(buf.sequence - last_sequence_ - 1);
    last_sequence_ = buf.sequence;
    have_sequence_ = true;
    if (!t0_) t0_ = f.capture_s;
    f.t = f.capture_s - *t0_;
    const Mapping& m = buffers_[buf.index];
    if (buf.flags & V4L2_BUF_FLAG_ERROR) {
      f.error = "the driver flagged the frame corrupt (V4L2_BUF_FLAG_ERROR, " +
                std::to_string(buf.bytesused) + " bytes)";
    } else {
      // bytesused 0 from an old driver of a raw format means a full buffer.
      std::size_t used = buf.bytesused;
      if (used == 0 && layout_ != Layout::kJpeg) used = m.length();
      used = std::min(used, m.length());
      f.ok = bufferToGrey(layout_, m.data(), used, width_, height_, stride_, &f.image, &f.error);
      if (f.ok) restarts_ = 0;
    }
    queue(buf.index);  // back to the driver whether it converted or not
    f.decode_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    return f;
  }

  std::string path_;
  std::string card_;
  std::string description_;
  int width_{0}, height_{0};  // px
  double timeout_s_{1.0};
  std::uint32_t fourcc_{0};
  Layout layout_{Layout::kNone};
  std::size_t stride_{0};  // bytes per row of the (first) plane, 0 = packed
  double fps_{0.0};        // the driver's rate after S_PARM, frames/s, 0 = not known
  // Destroyed in reverse: the mappings before the descriptor they map.
  Fd fd_;
  std::vector<Mapping> buffers_;
  bool streaming_{false};
  int index_{0};
  std::optional<double> t0_;  // the first frame's capture_s
  int restarts_{0};
  std::uint32_t last_sequence_{0};  // of the last frame dequeued
  bool have_sequence_{false};       // since streaming (re)started
};

}  // namespace

V4l2Device queryDevice(const std::string& path) {
  V4l2Device d;
  d.path = path;
  d.error = nodeProblem(path);
  if (!d.error.empty()) return d;
  const Fd fd(::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
  if (fd.get() < 0) {
    d.error = openErrorReason(path, errno);
    return d;
  }
  v4l2_capability cap{};
  if (xioctl(fd.get(), VIDIOC_QUERYCAP, &cap) != 0) {
    const int e = errno;
    d.error = std::string("not a V4L2 device (VIDIOC_QUERYCAP: ") + std::strerror(e) + ")";
    return d;
  }
  d.card = text(cap.card, sizeof cap.card);
  d.driver = text(cap.driver, sizeof cap.driver);
  d.bus = text(cap.bus_info, sizeof cap.bus_info);
  d.capture = isCapture(capsOf(cap));
  if (d.capture)
    for (const FormatCaps& f : enumerateFormats(fd.get())) d.formats.push_back(f.publicFormat());
  return d;
}

std::vector<V4l2Device> listDevicesIn(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    names.push_back(e.path().filename().string());
  std::vector<V4l2Device> devices;
  for (const std::string& n : videoNodeNames(names))
    devices.push_back(queryDevice((std::filesystem::path(dir) / n).string()));
  return devices;
}

}  // namespace v4l2

std::vector<V4l2Device> listV4l2Devices() {
  try {
    return v4l2::listDevicesIn("/dev");
  } catch (const std::exception&) {
    return {};  // a listing never fails the command (bad_alloc, a folder gone mid-read)
  }
}

std::unique_ptr<FrameSource> openV4l2(const V4l2Options& options) {
  const std::string bad = v4l2::optionsError(options);
  if (!bad.empty()) throw std::invalid_argument(bad);
  return std::make_unique<v4l2::V4l2Source>(options);
}

}  // namespace tcmpc::replay
