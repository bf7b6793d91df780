#include "tcmpc/replay/source.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include "bag_source.h"
#include "euroc_source.h"
#include "file_list.h"
#include "ros2_source.h"
#include "grey.h"
#include "tcmpc/io/rawlog.h"

namespace tcmpc::replay {
namespace fs = std::filesystem;

namespace {

// Frames decoded ahead of the one being processed, each on its own thread (2 cores: one
// or two decoding while the pipeline runs).
constexpr size_t kDecodeAhead = 2;

/// One image file to a frame (ok false with the reason when it cannot be read).
/// More pixels than any camera frame has (8192 x 8192): a header that claims more is
/// refused before decoding, which would take seconds and a gigabyte, deaf to Ctrl-C.
constexpr uint64_t kMaxFramePixels = uint64_t{8192} * 8192;

uint32_t bigEndian(const unsigned char* p, int bytes) {
  uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

/// Width and height a JPEG's frame header (SOFn) claims, walking the segments from SOI.
std::optional<std::pair<uint64_t, uint64_t>> jpegSize(std::ifstream& in) {
  unsigned char seg[9];
  in.seekg(2);
  while (in.read(reinterpret_cast<char*>(seg), 4) && seg[0] == 0xFF) {
    const int marker = seg[1];
    const uint32_t length = bigEndian(seg + 2, 2);
    const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                     marker != 0xCC;
    if (sof) {
      if (!in.read(reinterpret_cast<char*>(seg), 5)) return std::nullopt;
      return std::make_pair(uint64_t{bigEndian(seg + 3, 2)}, uint64_t{bigEndian(seg + 1, 2)});
    }
    if (length < 2) return std::nullopt;
    in.seekg(length - 2, std::ios::cur);
  }
  return std::nullopt;
}

/// Width and height the image's header claims (PNG, JPEG, binary PGM/PPM); nullopt when
/// it is none of them or the header is unreadable (the decoder then says what is wrong).
std::optional<std::pair<uint64_t, uint64_t>> claimedSize(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  unsigned char h[24] = {};
  if (!in.read(reinterpret_cast<char*>(h), 2)) return std::nullopt;
  if (h[0] == 0xFF && h[1] == 0xD8) return jpegSize(in);
  if (h[0] == 'P' && (h[1] == '5' || h[1] == '6')) {
    uint64_t w = 0, hgt = 0;
    if (in >> w >> hgt) return std::make_pair(w, hgt);  // comments are rare in frames
    return std::nullopt;
  }
  if (!in.read(reinterpret_cast<char*>(h) + 2, 22) || h[0] != 0x89 || h[1] != 'P')
    return std::nullopt;
  return std::make_pair(uint64_t{bigEndian(h + 16, 4)}, uint64_t{bigEndian(h + 20, 4)});
}

/// True when a claimed size is more than a camera frame (overflow-safe).
bool tooLarge(const std::pair<uint64_t, uint64_t>& s) {
  return s.first > kMaxFramePixels || s.second > kMaxFramePixels ||
         s.first * s.second > kMaxFramePixels;
}

SourceFrame decodeFile(const std::string& file, SourceFrame f) {
  const auto t0 = std::chrono::steady_clock::now();
  if (const auto size = claimedSize(file); size && tooLarge(*size)) {
    f.error = "cannot decode the image " + file + " (its header claims " +
              std::to_string(size->first) + "x" + std::to_string(size->second) +
              " pixels, more than a camera frame: corrupt, or not a frame)";
    return f;
  }
  // IMREAD_UNCHANGED keeps 16-bit and alpha; toGrey applies the project's luma.
  cv::Mat m;
  try {
    m = cv::imread(file, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    // OpenCV throws (rather than returning an empty image) for a header whose size it
    // refuses to allocate (over CV_IO_MAX_IMAGE_PIXELS, 2^30): a corrupt frame too.
    f.error = "cannot decode the image " + file +
              " (its header claims a size OpenCV refuses to allocate: corrupt or too large)";
  }
  if (m.empty() && f.error.empty())
    f.error = "cannot decode the image " + file + " (corrupt, truncated or missing)";
  else if (!m.empty())
    f.ok = toGrey(m, &f.image, &f.error);
  f.decode_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  return f;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool isImageFile(const fs::path& p) {
  const std::string e = lower(p.extension().string());
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".pgm" || e == ".ppm";
}

bool isVideoFile(const fs::path& p) {
  const std::string e = lower(p.extension().string());
  return e == ".mp4" || e == ".avi" || e == ".mkv" || e == ".mov" || e == ".webm" || e == ".mpg" ||
         e == ".mpeg" || e == ".m4v";
}

/// Natural order: runs of digits compare by value ("img2" < "img10"), the rest by byte.
bool naturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i])) != 0;
    const bool db = std::isdigit(static_cast<unsigned char>(b[j])) != 0;
    if (da && db) {
      size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      // Compare by value: strip leading zeros, then length, then digits.
      size_t za = i, zb = j;
      while (za + 1 < i2 && a[za] == '0') ++za;
      while (zb + 1 < j2 && b[zb] == '0') ++zb;
      const size_t la = i2 - za, lb = j2 - zb;
      if (la != lb) return la < lb;
      const int c = a.compare(za, la, b, zb, lb);
      if (c != 0) return c < 0;
      if (i2 - i != j2 - j) return i2 - i < j2 - j;  // fewer leading zeros first
      i = i2;
      j = j2;
      continue;
    }
    if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
    ++i;
    ++j;
  }
  return a.size() - i < b.size() - j;
}

/// Timestamps for a list of image files: timestamps.txt in `dir` (one per line, s), else
/// the frame rate, else an error that says how to give them.
std::vector<double> timestampsFor(const fs::path& dir, size_t n, double fps,
                                  const std::string& what) {
  const fs::path file = dir / "timestamps.txt";
  std::vector<double> t;
  if (fs::exists(file)) {
    std::ifstream in(file);
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
      ++line_no;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      std::istringstream is(line);
      double v = 0.0;
      if (!(is >> v) || !std::isfinite(v))
        throw InputError(file.string() + ":" + std::to_string(line_no) + ": '" + line +
                         "' is not a time in seconds");
      if (!t.empty() && !(v > t.back()))
        throw InputError(file.string() + ":" + std::to_string(line_no) + ": times must increase (" +
                         std::to_string(v) + " after " + std::to_string(t.back()) + ")");
      t.push_back(v);
    }
    if (t.size() != n)
      throw InputError(file.string() + ": " + std::to_string(t.size()) + " times for " +
                       std::to_string(n) + " images");
    const double t0 = t.front();
    for (double& v : t) v -= t0;
    return t;
  }
  if (!(fps > 0.0))
    throw InputError(what +
                     ": no timestamps: give --fps F, or put timestamps.txt (one time "
                     "per image, s) beside the images");
  t.resize(n);
  for (size_t i = 0; i < n; ++i) t[i] = static_cast<double>(i) / fps;
  return t;
}

/// A list of image files read one by one (a folder or a pattern).
class FileListSource : public FrameSource {
 public:
  FileListSource(std::vector<fs::path> files, std::vector<double> t, std::string description,
                 std::optional<features::CameraIntrinsics> intrinsics = std::nullopt,
                 std::string cut = "")
      : files_(std::move(files)),
        t_(std::move(t)),
        description_(std::move(description)),
        intrinsics_(std::move(intrinsics)),
        cut_(std::move(cut)),
        truncated_(!cut_.empty()) {}

  bool truncated() const override { return truncated_; }
  std::optional<SourceFrame> next() override {
    // Decoding (2-3 ms for a 640x480 PNG) is most of a replay's time: the next frames
    // decode on their own threads while this one is processed.
    while (launched_ < files_.size() && ahead_.size() < kDecodeAhead) {
      const size_t i = launched_++;
      ahead_.push_back(std::async(std::launch::async, [this, i] { return decode(i); }));
    }
    if (ahead_.empty()) {
      if (cut_.empty()) return std::nullopt;
      SourceFrame f;  // the entry that was cut short: one skipped frame saying so
      f.index = static_cast<int>(files_.size());
      f.t = t_.empty() ? 0.0 : t_.back();
      f.name = "after " + std::to_string(files_.size()) + " frames";
      f.error = cut_;
      cut_.clear();
      return f;
    }
    SourceFrame f = ahead_.front().get();
    ahead_.pop_front();
    return f;
  }
  std::string describe() const override { return description_; }
  std::optional<features::CameraIntrinsics> intrinsics() const override { return intrinsics_; }

 private:
  SourceFrame decode(size_t i) const {
    SourceFrame f;
    f.index = static_cast<int>(i);
    f.t = t_[i];
    f.name = files_[i].filename().string();
    return decodeFile(files_[i].string(), std::move(f));
  }

  std::vector<fs::path> files_;
  std::vector<double> t_;
  std::string description_;
  std::optional<features::CameraIntrinsics> intrinsics_;
  std::string cut_;
  bool truncated_;
  size_t launched_{0};
  std::deque<std::future<SourceFrame>> ahead_;
};

std::unique_ptr<FrameSource> openFolder(const fs::path& dir, const SourceOptions& o) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && isImageFile(e.path())) files.push_back(e.path());
  if (ec) throw InputError(dir.string() + ": cannot list the folder (" + ec.message() + ")");
  if (files.empty())
    throw InputError(dir.string() + ": no images (png, jpg, jpeg, pgm, ppm) in this folder");
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return naturalLess(a.filename().string(), b.filename().string());
  });
  const bool stamped = fs::exists(dir / "timestamps.txt");
  std::vector<double> t = timestampsFor(dir, files.size(), o.fps, dir.string());
  const std::string d = "folder " + dir.string() + " (" + std::to_string(files.size()) +
                        " images, " + (stamped ? "timestamps.txt" : "--fps") + ")";
  return std::make_unique<FileListSource>(std::move(files), std::move(t), d);
}

bool isPattern(const std::string& path) {
  const auto p = path.find('%');
  return p != std::string::npos && path.find('d', p) != std::string::npos;
}

// The widest %d a pattern may ask for: snprintf pads to any width it is given, and a
// width of a billion makes each of the 10000 probes below write a gigabyte.
constexpr int kMaxPatternWidth = 32;

/// `pattern` (one %d of at most kMaxPatternWidth digits, checked by openPattern) with i.
std::string expand(const std::string& pattern, int i) {
  std::vector<char> buf(pattern.size() + kMaxPatternWidth + 16);  // the digits of any int fit
  std::snprintf(buf.data(), buf.size(), pattern.c_str(), i);
  return buf.data();
}

/// The width of the pattern's %d (`digits`, between % and d, a leading 0 the zero-pad
/// flag) must be at most kMaxPatternWidth. @throws std::invalid_argument naming the pattern.
void checkPatternWidth(const std::string& pattern, const std::string& digits) {
  const size_t first = digits.find_first_not_of('0');
  if (first == std::string::npos) return;  // "%d" or "%0d": no width
  const std::string width = digits.substr(first);
  if (width.size() <= 2 && std::stoi(width) <= kMaxPatternWidth) return;
  throw std::invalid_argument(pattern + ": the pattern's %" + digits +
                              "d pads the number to " + width + " digits: the width must be at "
                              "most " + std::to_string(kMaxPatternWidth) +
                              " (e.g. img-%06d.png)");
}

std::unique_ptr<FrameSource> openPattern(const std::string& pattern, const SourceOptions& o) {
  // Only one %d-style conversion, nothing else printf would read.
  const auto p = pattern.find('%');
  if (pattern.find('%', p + 1) != std::string::npos)
    throw InputError(pattern + ": a pattern has one %d (e.g. img-%04d.png)");
  const size_t q = pattern.find_first_not_of("0123456789", p + 1);
  if (q == std::string::npos || pattern[q] != 'd')
    throw InputError(pattern + ": a pattern has one %d (e.g. img-%04d.png)");
  checkPatternWidth(pattern, pattern.substr(p + 1, q - p - 1));
  // The first index is the first that exists in 0..9999 (vpVideoReader's convention is
  // the same idea); the sequence runs until a number is missing.
  int first = -1;
  for (int i = 0; i < 10000 && first < 0; ++i)
    if (fs::exists(expand(pattern, i))) first = i;
  if (first < 0) throw InputError(pattern + ": no file matches the pattern (indices 0..9999)");
  std::vector<fs::path> files;
  for (int i = first; fs::exists(expand(pattern, i)); ++i) files.emplace_back(expand(pattern, i));
  const fs::path dir = fs::path(pattern).parent_path();
  std::vector<double> t = timestampsFor(dir.empty() ? "." : dir, files.size(), o.fps, pattern);
  const std::string d = "pattern " + pattern + " (" + std::to_string(files.size()) +
                        " images from index " + std::to_string(first) + ")";
  return std::make_unique<FileListSource>(std::move(files), std::move(t), d);
}

/// A video through OpenCV; timestamps from the container (position in ms), or its frame
/// rate, or --fps.
class VideoSource : public FrameSource {
 public:
  VideoSource(const std::string& path, const SourceOptions& o) : path_(path) {
    if (!cap_.open(path) || !cap_.isOpened())
      throw InputError(path + ": OpenCV cannot open the video (not a video, or no codec)");
    fps_ = o.fps > 0.0 ? o.fps : cap_.get(cv::CAP_PROP_FPS);
    if (!(fps_ > 0.0) || !std::isfinite(fps_))
      throw InputError(path + ": the video gives no frame rate: give --fps F");
  }
  std::optional<SourceFrame> next() override {
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat m;
    if (!cap_.read(m) || m.empty()) return std::nullopt;
    SourceFrame f;
    f.decode_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    f.index = i_;
    f.t = i_ / fps_;
    f.name = "frame " + std::to_string(i_);
    ++i_;
    if (!toGrey(m, &f.image, &f.error)) return f;
    f.ok = true;
    return f;
  }
  std::string describe() const override {
    return "video " + path_ + " (" + std::to_string(fps_) + " frames/s)";
  }

 private:
  std::string path_;
  cv::VideoCapture cap_;
  double fps_{0.0};
  int i_{0};
};

/// The image sensor to replay: the one asked for, else the only one; InputError listing
/// them otherwise.
std::string chooseSensor(const std::string& path, const std::string& want) {
  std::vector<io::RawlogImageSensor> sensors;
  try {
    sensors = io::rawlogImageSensors(path);
  } catch (const std::exception& e) {
    throw InputError(e.what());
  }
  if (sensors.empty())
    throw InputError(path +
                     ": no frame with an image (no CObservationImage or CObservationStereoImages;"
                     " record with simulate --save-images)");
  std::string list;
  for (const auto& s : sensors)
    list += (list.empty() ? "" : "; ") + (s.label.empty() ? "(no label)" : "'" + s.label + "'") +
            " (" + s.kind + ", " + std::to_string(s.count) + ")";
  if (want.empty()) {
    if (sensors.size() == 1) return sensors.front().label;
    throw InputError(path + ": " + std::to_string(sensors.size()) +
                     " image sensors, choose one with --sensor-label: " + list);
  }
  for (const auto& s : sensors)
    if (s.label == want) return want;
  throw InputError(path + ": no image sensor '" + want + "'; image sensors: " + list);
}

/// A rawlog frame's cameraParams with their distortion: MRPT's plumb_bob (k1 k2 p1 p2 k3;
/// k4..k6 must be 0) and kannala_brandt (k1 k2 . . k3 k4: equidistant k1..k4).
std::optional<features::CameraIntrinsics> withLens(const io::RawlogRecord& r) {
  if (!r.intrinsics) return std::nullopt;
  features::CameraIntrinsics k = *r.intrinsics;
  const auto& d = r.dist;
  if (std::all_of(d.begin(), d.end(), [](double v) { return v == 0.0; })) return k;
  if (r.distortion == "plumb_bob") {
    if (d[5] != 0.0 || d[6] != 0.0 || d[7] != 0.0)
      throw InputError("the rawlog's cameraParams use the rational model (k4..k6 not 0), which "
                       "is not applied: give --camera");
    k.distortion = features::LensModel::kPlumbBob;
    k.k1 = d[0], k.k2 = d[1], k.p1 = d[2], k.p2 = d[3], k.k3 = d[4];
  } else if (r.distortion == "kannala_brandt") {
    k.distortion = features::LensModel::kEquidistant;
    k.k1 = d[0], k.k2 = d[1], k.k3 = d[4], k.k4 = d[5];
  }
  return k;
}

/// An MRPT rawlog: ours (simulate --save-images, live) or any other program's: the images of
/// one sensor (inline or external files), their timestamps and cameraParams, and our
/// attitude records when present.
class RawlogSource : public FrameSource {
 public:
  RawlogSource(const std::string& path, const SourceOptions& o) : path_(path) {
    io::RawlogReadOptions ro;
    ro.sensor_label = chooseSensor(path, o.sensor_label);
    ro.stereo_right = o.stereo_right;
    label_ = ro.sensor_label;
    try {
      reader_ = std::make_unique<io::RawlogReader>(path, ro);
    } catch (const std::exception& e) {
      throw InputError(e.what());
    }
    // The first frame with an image is read now: its camera parameters are the
    // sequence's calibration, which the caller needs before the first frame.
    pending_ = readWithImage();
    if (!pending_)
      throw InputError(path + ": no frame with an image (record with simulate --save-images)");
    intrinsics_ = withLens(*pending_);
    kind_ = pending_->sensor_kind;
    flown_ = pending_->features_line;
  }
  bool truncated() const override { return reader_->truncated(); }
  std::optional<SourceFrame> next() override {
    // The records are read in order here; their images decode ahead on their own threads.
    while (!ended_ && ahead_.size() < kDecodeAhead) {
      std::optional<io::RawlogRecord> rec;
      if (pending_) {
        rec = std::move(pending_);
        pending_.reset();
      } else {
        rec = readWithImage();
      }
      if (!rec) {
        ended_ = true;
        if (reader_->truncated()) {  // one skipped frame saying so
          SourceFrame f;
          f.index = i_++;
          f.t = last_t_;
          f.name = "after frame " + std::to_string(f.index - 1);
          f.error = path_ + " is cut short (the file ends inside an object): the rest is lost";
          ahead_.push_back(ready(std::move(f)));
        }
        break;
      }
      ahead_.push_back(decodeAhead(std::move(*rec)));
    }
    if (ahead_.empty()) return std::nullopt;
    SourceFrame f = ahead_.front().get();
    ahead_.pop_front();
    return f;
  }

 private:
  /// The frame of a record: its file decoding on its own thread, or its inline image.
  std::future<SourceFrame> decodeAhead(io::RawlogRecord rec) {
    SourceFrame f = frameOf(rec);
    if (!rec.image_error.empty()) {
      f.error = rec.image_error;
      return ready(std::move(f));
    }
    if (rec.image) {
      const auto t0 = std::chrono::steady_clock::now();
      f.image = *rec.image;
      f.ok = true;
      f.decode_us =
          std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
      return ready(std::move(f));
    }
    return std::async(std::launch::async, [file = rec.image_file, f]() mutable {
      return decodeFile(file, std::move(f));
    });
  }
  static std::future<SourceFrame> ready(SourceFrame f) {
    std::promise<SourceFrame> p;
    p.set_value(std::move(f));
    return p.get_future();
  }

  /// Everything of the frame but its pixels.
  SourceFrame frameOf(const io::RawlogRecord& r) {
    if (!t0_) t0_ = r.t;
    SourceFrame f;
    f.index = i_++;
    f.t = last_t_ = r.t - *t0_;
    f.name = r.image_file.empty() ? "frame " + std::to_string(f.index) + " (" + label_ + ")"
                                  : fs::path(r.image_file).filename().string();
    if (r.features_line) f.u_flown = r.u;  // our own recording: the command that was flown
    if (r.truth) {
      // The pose logged with the frame (simulate: the vehicle's at the capture when there is
      // no camera latency).
      f.have_attitude = true;
      f.roll = r.truth->roll;
      f.pitch = r.truth->pitch;
    } else if (r.attitude) {  // live: the autopilot's ATTITUDE at the capture
      f.have_attitude = true;
      f.roll = (*r.attitude)[0];
      f.pitch = (*r.attitude)[1];
    }
    return f;
  }

 public:
  std::optional<features::CameraIntrinsics> intrinsics() const override { return intrinsics_; }
  std::string describe() const override {
    return "MRPT rawlog " + path_ + ", sensor '" + label_ + "' (" + kind_ + ")";
  }
  /// Our own recordings carry the commands flown with each frame; other programs' do not.
  bool flownCommands() const override { return flown_; }

 private:
  std::optional<io::RawlogRecord> readWithImage() {
    io::RawlogRecord r;
    for (;;) {
      try {
        if (!reader_->next(&r)) return std::nullopt;
      } catch (const std::exception& e) {
        throw InputError(e.what());
      }
      // Frames of ours without a stored image carry none.
      if (!r.image_file.empty() || r.image || !r.image_error.empty()) return r;
      ++without_image_;
    }
  }

  std::string path_;
  std::string label_;
  std::string kind_;
  bool flown_{false};  // the first frame closes with our features comment
  std::unique_ptr<io::RawlogReader> reader_;
  std::optional<io::RawlogRecord> pending_;
  bool ended_{false};
  std::deque<std::future<SourceFrame>> ahead_;
  std::optional<double> t0_;
  double last_t_{0.0};
  std::optional<features::CameraIntrinsics> intrinsics_;
  int i_{0};
  int without_image_{0};
};

/// Checks every frame against the first's size: a sequence whose frames change size is
/// not one camera (the calibration, the ROI, the features would all be wrong).
class SizeChecked : public FrameSource {
 public:
  explicit SizeChecked(std::unique_ptr<FrameSource> inner) : inner_(std::move(inner)) {}
  std::optional<SourceFrame> next() override {
    std::optional<SourceFrame> f = inner_->next();
    if (!f || !f->ok) return f;
    const unsigned w = f->image.getWidth(), h = f->image.getHeight();
    if (!w_) {
      w_ = w;
      h_ = h;
    } else if (w != w_ || h != h_) {
      throw InputError(f->name + " (frame " + std::to_string(f->index) + ") is " +
                       std::to_string(w) + "x" + std::to_string(h) + ", the first frame " +
                       std::to_string(w_) + "x" + std::to_string(h_) +
                       ": one sequence, one camera");
    }
    return f;
  }
  std::optional<features::CameraIntrinsics> intrinsics() const override {
    return inner_->intrinsics();
  }
  std::string describe() const override { return inner_->describe(); }
  bool flownCommands() const override { return inner_->flownCommands(); }
  bool truncated() const override { return inner_->truncated(); }

 private:
  std::unique_ptr<FrameSource> inner_;
  unsigned w_{0}, h_{0};
};

std::unique_ptr<FrameSource> openUnchecked(const std::string& path, const SourceOptions& o) {
  if (path.empty()) throw InputError("--input: must name a folder, pattern, video, rawlog or bag");
  if (isPattern(path) && !fs::exists(path)) return openPattern(path, o);
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw InputError(path + ": no such file or folder");
  if (isRos2Bag(path)) return openRos2Bag(path, o);
  if (isEuroc(path)) return openEuroc(path, o);
  if (fs::is_directory(st)) return openFolder(path, o);
  const std::string e = lower(fs::path(path).extension().string());
  if (e == ".bag") return openBag(path, o);
  if (e == ".rawlog" || e == ".gz") return std::make_unique<RawlogSource>(path, o);
  if (isVideoFile(path)) return std::make_unique<VideoSource>(path, o);
  if (isImageFile(path))
    throw InputError(path +
                     ": one image is not a sequence: give its folder or a pattern "
                     "(img-%04d.png)");
  throw InputError(path +
                   ": not a folder, an image pattern, a video (mp4, avi, mkv, ...), an "
                   "MRPT .rawlog or a ROS .bag");
}

}  // namespace

std::unique_ptr<FrameSource> openFileList(std::vector<fs::path> files, std::vector<double> t,
                                          std::string description,
                                          std::optional<features::CameraIntrinsics> intrinsics,
                                          std::string cut) {
  return std::make_unique<FileListSource>(std::move(files), std::move(t), std::move(description),
                                          std::move(intrinsics), std::move(cut));
}

std::unique_ptr<FrameSource> openSource(const std::string& path, const SourceOptions& options) {
  return std::make_unique<SizeChecked>(openUnchecked(path, options));
}

}  // namespace tcmpc::replay
