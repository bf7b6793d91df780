// A V4L2 capture node at the libc boundary, for `live --device` without a camera: loaded
// with LD_PRELOAD, it answers open/close/stat/ioctl/mmap/munmap/poll for one path with the
// kernel's streaming semantics (VIDIOC_REQBUFS, QUERYBUF, mmap of each buffer, QBUF,
// DQBUF with sequence numbers and CLOCK_MONOTONIC timestamps, STREAMON/STREAMOFF, EAGAIN
// on a non-blocking DQBUF with nothing done, EINVAL for a buffer the application does not
// own) and passes every other call through. One GREY format at the size of a PGM image.
//
// Environment:
//   TCMPC_FAKE_V4L2_NODE    the node's path (required)
//   TCMPC_FAKE_V4L2_IMAGE   a binary PGM (P5, 8 bit): every frame's pixels
//   TCMPC_FAKE_V4L2_SCRIPT  faults by frame number n (0-based, counting delivered frames):
//                           eagain@n  a wake-up with no buffer before frame n
//                           eio@n     VIDIOC_DQBUF fails with EIO instead of frame n (until
//                                     the application restarts streaming)
//                           skip@n:k  k sequence numbers (and periods) skipped before frame n
//                           stall@n:s no frame for s seconds before frame n
//   TCMPC_FAKE_V4L2_LOG     one line per frame dequeued: sequence,timestamp_s,index
// A buffer the driver owns (queued) is overwritten with zeros when it is queued, as its
// content is undefined then: an application reading the wrong buffer sees black. A frame
// due while no buffer is queued is lost, as a driver loses it: a gap in the sequence.
#include <dlfcn.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>
#include <mutex>
#include <string>
#include <vector>

namespace {

template <class F>
F real(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}

double monotonic() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Fault {
  enum Kind { kEagain, kEio, kSkip, kStall } kind;
  int frame;
  double arg;
};

enum class Owner { kApp, kQueued, kDone };

struct Buffer {
  unsigned char* data{nullptr};
  Owner owner{Owner::kApp};
  v4l2_buffer done{};  // what DQBUF returns once filled
};

class Node {
 public:
  Node() {
    const char* node = std::getenv("TCMPC_FAKE_V4L2_NODE");
    if (node) path_ = node;
    if (const char* img = std::getenv("TCMPC_FAKE_V4L2_IMAGE")) loadPgm(img);
    if (const char* s = std::getenv("TCMPC_FAKE_V4L2_SCRIPT")) parseScript(s);
    if (const char* l = std::getenv("TCMPC_FAKE_V4L2_LOG")) log_path_ = l;
  }
  bool is(const char* path) const { return !path_.empty() && path && path_ == path; }
  bool isFd(int fd) const { return fd >= 0 && fd == fd_; }
  std::mutex& mutex() { return m_; }

  int open() {
    if (fd_ >= 0) return busy();
    fd_ = static_cast<int>(syscall_memfd());
    return fd_;
  }
  void close() {
    freeBuffers();
    streaming_ = false;
    fd_ = -1;
  }
  int ioctl(unsigned long req, void* arg);
  void* mmap(std::size_t length, off_t offset) {
    const std::size_t i = static_cast<std::size_t>(offset) / size();
    if (static_cast<std::size_t>(offset) % size() != 0 || i >= buffers_.size() || length != size()) {
      errno = EINVAL;
      return MAP_FAILED;
    }
    return buffers_[i].data;
  }
  bool owns(void* p) const {
    for (const Buffer& b : buffers_)
      if (b.data == p) return true;
    return false;
  }
  /// poll() for the node: POLLIN once a buffer is done (or an error or a spurious wake-up
  /// is due), waiting at most timeout_ms (< 0: for ever) for the next frame.
  int poll(short* revents, int timeout_ms);

 private:
  static int busy() {
    errno = EBUSY;
    return -1;
  }
  static long syscall_memfd() { return memfd_create("tcmpc-fake-v4l2", MFD_CLOEXEC); }
  std::size_t size() const { return static_cast<std::size_t>(width_) * height_; }
  void loadPgm(const char* file);
  void parseScript(const std::string& s);
  void freeBuffers() {
    for (Buffer& b : buffers_) munmapReal(b.data, size());
    buffers_.clear();
  }
  static void munmapReal(void* p, std::size_t n) {
    static const auto f = real<int (*)(void*, std::size_t)>("munmap");
    f(p, n);
  }
  const Fault* faultAt(Fault::Kind k, int frame) const {
    for (const Fault& f : faults_)
      if (f.kind == k && f.frame == frame) return &f;
    return nullptr;
  }
  /// Fills the oldest queued buffer if its frame is due; true when one became done.
  bool produce(double now);
  int reqbufs(v4l2_requestbuffers* r);
  int querybuf(v4l2_buffer* b) const;
  int qbuf(const v4l2_buffer* b);
  int dqbuf(v4l2_buffer* b);
  int streamon();
  int streamoff();
  int format(v4l2_format* f) const;
  int parm(v4l2_streamparm* p, bool set);

  std::mutex m_;
  std::string path_, log_path_;
  int fd_{-1};
  int width_{640}, height_{480};
  std::vector<unsigned char> image_;
  std::vector<Fault> faults_;
  std::vector<Buffer> buffers_;
  std::deque<std::size_t> queued_, done_;
  bool streaming_{false};
  double fps_{30.0};
  double next_due_{0.0};
  int frame_{0};          // frames delivered (made done)
  unsigned sequence_{0};  // the next sequence number
  bool eio_{false};       // the queue is in error until STREAMOFF
  bool wake_pending_{false};
  double wake_at_{0.0};
};

void Node::loadPgm(const char* file) {
  std::ifstream in(file, std::ios::binary);
  // Header tokens, each possibly preceded by '#' comment lines.
  const auto token = [&in]() {
    std::string t;
    while (in >> t && t[0] == '#') std::getline(in, t);
    return t;
  };
  const std::string magic = token();
  const int w = std::atoi(token().c_str()), h = std::atoi(token().c_str());
  const int maxval = std::atoi(token().c_str());
  in.get();
  if (magic != "P5" || w <= 0 || h <= 0 || maxval != 255) {
    std::fprintf(stderr, "fake_v4l2: %s: not an 8-bit binary PGM\n", file);
    std::abort();
  }
  width_ = w;
  height_ = h;
  image_.resize(size());
  in.read(reinterpret_cast<char*>(image_.data()), static_cast<std::streamsize>(size()));
}

void Node::parseScript(const std::string& s) {
  std::size_t pos = 0;
  while (pos < s.size()) {
    std::size_t end = s.find(',', pos);
    if (end == std::string::npos) end = s.size();
    const std::string item = s.substr(pos, end - pos);
    pos = end + 1;
    const std::size_t at = item.find('@');
    if (at == std::string::npos) continue;
    const std::string name = item.substr(0, at);
    Fault f{Fault::kEagain, std::atoi(item.c_str() + at + 1), 0.0};
    const std::size_t colon = item.find(':', at);
    if (colon != std::string::npos) f.arg = std::atof(item.c_str() + colon + 1);
    if (name == "eagain") f.kind = Fault::kEagain;
    else if (name == "eio") f.kind = Fault::kEio;
    else if (name == "skip") f.kind = Fault::kSkip;
    else if (name == "stall") f.kind = Fault::kStall;
    else continue;
    faults_.push_back(f);
  }
}

int Node::reqbufs(v4l2_requestbuffers* r) {
  if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP || streaming_) {
    errno = r->memory != V4L2_MEMORY_MMAP ? EINVAL : EBUSY;
    return -1;
  }
  freeBuffers();
  const unsigned n = r->count == 0 ? 0 : std::min(std::max(r->count, 2u), 8u);
  static const auto mm = real<void* (*)(void*, std::size_t, int, int, int, off_t)>("mmap");
  for (unsigned i = 0; i < n; ++i) {
    Buffer b;
    b.data = static_cast<unsigned char*>(
        mm(nullptr, size(), PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0));
    buffers_.push_back(b);
  }
  r->count = n;
  queued_.clear();
  done_.clear();
  return 0;
}

int Node::querybuf(v4l2_buffer* b) const {
  if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->index >= buffers_.size()) {
    errno = EINVAL;
    return -1;
  }
  b->memory = V4L2_MEMORY_MMAP;
  b->length = static_cast<unsigned>(size());
  b->m.offset = static_cast<unsigned>(b->index * size());
  b->flags = buffers_[b->index].owner == Owner::kQueued ? V4L2_BUF_FLAG_QUEUED : 0;
  return 0;
}

int Node::qbuf(const v4l2_buffer* b) {
  // The kernel refuses a buffer it already has (queued or done, not yet dequeued).
  if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP ||
      b->index >= buffers_.size() || buffers_[b->index].owner != Owner::kApp) {
    errno = EINVAL;
    return -1;
  }
  Buffer& buf = buffers_[b->index];
  std::memset(buf.data, 0, size());  // the driver's now: its content is undefined
  buf.owner = Owner::kQueued;
  queued_.push_back(b->index);
  return 0;
}

bool Node::produce(double now) {
  if (!streaming_ || eio_ || now < next_due_) return false;
  // No buffer to capture into: the driver loses the frame (its sequence number too).
  while (queued_.empty() && now >= next_due_ + 1.0 / fps_) {
    ++sequence_;
    next_due_ += 1.0 / fps_;
  }
  if (queued_.empty()) return false;
  if (faultAt(Fault::kEio, frame_)) {
    eio_ = true;  // this frame is lost to an I/O error; the queue stays in error
    return false;
  }
  const std::size_t i = queued_.front();
  queued_.pop_front();
  Buffer& buf = buffers_[i];
  if (!image_.empty()) std::memcpy(buf.data, image_.data(), size());
  buf.owner = Owner::kDone;
  v4l2_buffer& d = buf.done;
  d = v4l2_buffer{};
  d.index = static_cast<unsigned>(i);
  d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  d.memory = V4L2_MEMORY_MMAP;
  d.bytesused = static_cast<unsigned>(size());
  d.length = static_cast<unsigned>(size());
  d.field = V4L2_FIELD_NONE;
  d.flags = V4L2_BUF_FLAG_DONE | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  d.sequence = sequence_++;
  const double stamp = next_due_;  // start of exposure: when the frame was due
  d.timestamp.tv_sec = static_cast<time_t>(stamp);
  d.timestamp.tv_usec = static_cast<suseconds_t>((stamp - static_cast<double>(d.timestamp.tv_sec)) * 1e6);
  done_.push_back(i);
  ++frame_;
  next_due_ += 1.0 / fps_;
  if (const Fault* f = faultAt(Fault::kSkip, frame_)) {
    sequence_ += static_cast<unsigned>(f->arg);
    next_due_ += f->arg / fps_;
  }
  if (const Fault* f = faultAt(Fault::kStall, frame_)) next_due_ += f->arg;
  if (faultAt(Fault::kEagain, frame_)) {
    wake_pending_ = true;  // a wake-up with nothing to dequeue, half a period early
    wake_at_ = next_due_ - 0.5 / fps_;
  }
  return true;
}

int Node::dqbuf(v4l2_buffer* b) {
  if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP) {
    errno = EINVAL;
    return -1;
  }
  if (!streaming_) {
    errno = EINVAL;
    return -1;
  }
  produce(monotonic());
  if (done_.empty()) {
    if (eio_) {
      errno = EIO;
      return -1;
    }
    errno = EAGAIN;
    return -1;
  }
  const std::size_t i = done_.front();
  done_.pop_front();
  Buffer& buf = buffers_[i];
  buf.owner = Owner::kApp;
  *b = buf.done;
  if (!log_path_.empty()) {
    if (std::FILE* f = std::fopen(log_path_.c_str(), "a")) {
      std::fprintf(f, "%u,%.6f,%u\n", b->sequence,
                   static_cast<double>(b->timestamp.tv_sec) + 1e-6 * b->timestamp.tv_usec,
                   b->index);
      std::fclose(f);
    }
  }
  return 0;
}

int Node::streamon() {
  if (buffers_.empty()) {
    errno = EINVAL;
    return -1;
  }
  if (!streaming_) {
    streaming_ = true;
    next_due_ = monotonic() + 1.0 / fps_;
  }
  return 0;
}

int Node::streamoff() {
  // Every buffer back to the application, the queues emptied, an error cleared.
  for (Buffer& b : buffers_) b.owner = Owner::kApp;
  queued_.clear();
  done_.clear();
  streaming_ = false;
  if (eio_) {
    eio_ = false;
    ++frame_;  // the frame the error took is gone
    next_due_ += 1.0 / fps_;
  }
  return 0;
}

int Node::format(v4l2_format* f) const {
  if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) {
    errno = EINVAL;
    return -1;
  }
  v4l2_pix_format& p = f->fmt.pix;
  p.width = static_cast<unsigned>(width_);
  p.height = static_cast<unsigned>(height_);
  p.pixelformat = V4L2_PIX_FMT_GREY;
  p.field = V4L2_FIELD_NONE;
  p.bytesperline = static_cast<unsigned>(width_);
  p.sizeimage = static_cast<unsigned>(size());
  return 0;
}

int Node::parm(v4l2_streamparm* p, bool set) {
  if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) {
    errno = EINVAL;
    return -1;
  }
  v4l2_fract& tpf = p->parm.capture.timeperframe;
  if (set && tpf.numerator > 0 && tpf.denominator > 0)
    fps_ = static_cast<double>(tpf.denominator) / tpf.numerator;
  p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
  tpf.numerator = 1000;
  tpf.denominator = static_cast<unsigned>(fps_ * 1000.0 + 0.5);
  return 0;
}

int Node::ioctl(unsigned long req, void* arg) {
  switch (req) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      *c = v4l2_capability{};
      std::snprintf(reinterpret_cast<char*>(c->driver), sizeof c->driver, "fake_v4l2");
      std::snprintf(reinterpret_cast<char*>(c->card), sizeof c->card, "tcmpc fake camera");
      std::snprintf(reinterpret_cast<char*>(c->bus_info), sizeof c->bus_info, "preload");
      c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* d = static_cast<v4l2_fmtdesc*>(arg);
      if (d->index != 0 || d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) break;
      d->pixelformat = V4L2_PIX_FMT_GREY;
      d->flags = 0;
      std::snprintf(reinterpret_cast<char*>(d->description), sizeof d->description, "8-bit Greyscale");
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* s = static_cast<v4l2_frmsizeenum*>(arg);
      if (s->index != 0 || s->pixel_format != V4L2_PIX_FMT_GREY) break;
      s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      s->discrete.width = static_cast<unsigned>(width_);
      s->discrete.height = static_cast<unsigned>(height_);
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* iv = static_cast<v4l2_frmivalenum*>(arg);
      if (iv->index != 0 || iv->pixel_format != V4L2_PIX_FMT_GREY ||
          iv->width != static_cast<unsigned>(width_) || iv->height != static_cast<unsigned>(height_))
        break;
      iv->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      iv->discrete.numerator = 1;
      iv->discrete.denominator = 30;
      return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT:
      return format(static_cast<v4l2_format*>(arg));
    case VIDIOC_G_PARM:
      return parm(static_cast<v4l2_streamparm*>(arg), false);
    case VIDIOC_S_PARM:
      return parm(static_cast<v4l2_streamparm*>(arg), true);
    case VIDIOC_REQBUFS:
      return reqbufs(static_cast<v4l2_requestbuffers*>(arg));
    case VIDIOC_QUERYBUF:
      return querybuf(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_QBUF:
      return qbuf(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_DQBUF:
      return dqbuf(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_STREAMON:
      return streamon();
    case VIDIOC_STREAMOFF:
      return streamoff();
    default:
      break;
  }
  errno = EINVAL;
  return -1;
}

int Node::poll(short* revents, int timeout_ms) {
  const double start = monotonic();
  const double deadline = timeout_ms < 0 ? 1e300 : start + 1e-3 * timeout_ms;
  for (;;) {
    const double now = monotonic();
    if (wake_pending_ && now >= wake_at_) {
      wake_pending_ = false;  // readable, but DQBUF will say EAGAIN
      *revents = POLLIN;
      return 1;
    }
    produce(now);
    if (!done_.empty() || eio_) {
      *revents = static_cast<short>(POLLIN | (eio_ ? POLLERR : 0));
      return 1;
    }
    if (now >= deadline) {
      *revents = 0;
      return 0;
    }
    double until = std::min(deadline, streaming_ && !queued_.empty() ? next_due_ : deadline);
    if (wake_pending_) until = std::min(until, wake_at_);
    const double wait = std::max(0.0, std::min(until - now, 0.005));
    m_.unlock();
    timespec ts{0, static_cast<long>(wait * 1e9)};
    nanosleep(&ts, nullptr);
    m_.lock();
  }
}

// Never destroyed: close() runs during the process's exit too.
Node& node() {
  static Node* n = new Node;
  return *n;
}

}  // namespace

extern "C" {

int open(const char* path, int flags, ...) {
  mode_t mode = 0;
  if (flags & (O_CREAT | O_TMPFILE)) {
    va_list ap;
    va_start(ap, flags);
    mode = static_cast<mode_t>(va_arg(ap, int));
    va_end(ap);
  }
  if (node().is(path)) {
    std::lock_guard<std::mutex> lock(node().mutex());
    return node().open();
  }
  static const auto f = real<int (*)(const char*, int, ...)>("open");
  return f(path, flags, mode);
}
int open64(const char* path, int flags, ...) {
  mode_t mode = 0;
  if (flags & (O_CREAT | O_TMPFILE)) {
    va_list ap;
    va_start(ap, flags);
    mode = static_cast<mode_t>(va_arg(ap, int));
    va_end(ap);
  }
  if (node().is(path)) {
    std::lock_guard<std::mutex> lock(node().mutex());
    return node().open();
  }
  static const auto f = real<int (*)(const char*, int, ...)>("open64");
  return f(path, flags, mode);
}
int __open_2(const char* path, int flags) { return open(path, flags); }
int __open64_2(const char* path, int flags) { return open64(path, flags); }

int close(int fd) {
  {
    std::lock_guard<std::mutex> lock(node().mutex());
    if (node().isFd(fd)) node().close();
  }
  static const auto f = real<int (*)(int)>("close");
  return f(fd);
}

int stat(const char* path, struct stat* st) {
  if (node().is(path)) {
    std::memset(st, 0, sizeof *st);
    st->st_mode = S_IFCHR | 0660;
    st->st_rdev = makedev(81, 99);
    return 0;
  }
  static const auto f = real<int (*)(const char*, struct stat*)>("stat");
  return f(path, st);
}
int stat64(const char* path, struct stat64* st) {
  if (node().is(path)) {
    std::memset(st, 0, sizeof *st);
    st->st_mode = S_IFCHR | 0660;
    st->st_rdev = makedev(81, 99);
    return 0;
  }
  static const auto f = real<int (*)(const char*, struct stat64*)>("stat64");
  return f(path, st);
}

int ioctl(int fd, unsigned long req, ...) {
  va_list ap;
  va_start(ap, req);
  void* arg = va_arg(ap, void*);
  va_end(ap);
  {
    std::lock_guard<std::mutex> lock(node().mutex());
    if (node().isFd(fd)) return node().ioctl(req, arg);
  }
  static const auto f = real<int (*)(int, unsigned long, ...)>("ioctl");
  return f(fd, req, arg);
}

void* mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) {
  {
    std::lock_guard<std::mutex> lock(node().mutex());
    if (node().isFd(fd)) return node().mmap(length, offset);
  }
  static const auto f = real<void* (*)(void*, size_t, int, int, int, off_t)>("mmap");
  return f(addr, length, prot, flags, fd, offset);
}
void* mmap64(void* addr, size_t length, int prot, int flags, int fd, off64_t offset) {
  return mmap(addr, length, prot, flags, fd, static_cast<off_t>(offset));
}

int munmap(void* addr, size_t length) {
  {
    std::lock_guard<std::mutex> lock(node().mutex());
    if (node().owns(addr)) return 0;  // the node's buffers go with REQBUFS 0 or close
  }
  static const auto f = real<int (*)(void*, size_t)>("munmap");
  return f(addr, length);
}

int poll(struct pollfd* fds, nfds_t n, int timeout_ms) {
  if (n == 1) {
    std::lock_guard<std::mutex> lock(node().mutex());
    if (node().isFd(fds[0].fd)) return node().poll(&fds[0].revents, timeout_ms);
  }
  static const auto f = real<int (*)(struct pollfd*, nfds_t, int)>("poll");
  return f(fds, n, timeout_ms);
}

}  // extern "C"
