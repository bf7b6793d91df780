#include "tcmpc/io/rawlog.h"

#include <mrpt/core/Clock.h>
#include <mrpt/img/CImage.h>
#include <mrpt/img/TCamera.h>
#include <mrpt/io/CFileGZInputStream.h>
#include <mrpt/io/CStream.h>
#include <mrpt/obs/CObservationComment.h>
#include <mrpt/obs/CObservationIMU.h>
#include <mrpt/obs/CObservationImage.h>
#include <mrpt/obs/CObservationRobotPose.h>
#include <mrpt/obs/registerAllClasses.h>
#include <mrpt/poses/CPose3D.h>
#include <mrpt/serialization/CArchive.h>
#include <mrpt/serialization/archiveFrom_std_streams.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace fs = std::filesystem;

namespace tcmpc::io {

namespace {

constexpr const char* kConfigLabel = "config";
constexpr const char* kCommandLabel = "command";
constexpr const char* kTruthLabel = "truth";
constexpr const char* kCameraLabel = "camera";
constexpr const char* kFeaturesLabel = "features";

mrpt::Clock::time_point stampOf(double t) { return mrpt::Clock::fromDouble(t); }

/// An exception's message in one line. MRPT's read "==== MRPT exception ====\nMessage:
/// <text>\nLocation: ...\nCall stack backtrace: ...": keep <text>.
std::string messageOf(const std::exception& e) {
  std::string s = e.what();
  const auto m = s.find("Message:");
  if (m != std::string::npos) s = s.substr(m + 8);
  const auto b = s.find_first_not_of(' ');
  s = b == std::string::npos ? std::string() : s.substr(b);
  const auto nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

// The "features" line. std::to_chars/from_chars: the shortest text that reads back to the
// same double, and neither depends on the C locale (printf/strtod do: a process that
// calls setlocale(LC_ALL, "") would write "0,4").
void put(std::string& line, double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  line += ' ';
  line.append(buf, res.ptr);
}
void put(std::string& line, const char* key) {
  if (!line.empty()) line += ' ';
  line += key;
}
void putInt(std::string& line, long v) {
  line += ' ';
  line += std::to_string(v);
}

std::string featuresLine(const RawlogFrame& f) {
  std::string line;
  put(line, "frame");
  putInt(line, f.frame);
  put(line, "t");
  put(line, f.t);
  put(line, "detected");
  putInt(line, f.detected ? 1 : 0);
  put(line, "corners");
  for (const auto& c : f.pixels) {
    put(line, c.x());
    put(line, c.y());
  }
  put(line, "q_valid");
  putInt(line, f.q_valid ? 1 : 0);
  put(line, "q");
  for (int i = 0; i < 4; ++i) put(line, f.q(i));
  put(line, "truth");
  putInt(line, f.truth ? 1 : 0);
  if (f.truth) {
    for (double v :
         {f.truth->x, f.truth->y, f.truth->z, f.truth->roll, f.truth->pitch, f.truth->yaw})
      put(line, v);
  }
  if (f.attitude) {  // an optional trailing item: older readers never see it without truth
    put(line, "attitude");
    putInt(line, 1);
    put(line, (*f.attitude)[0]);
    put(line, (*f.attitude)[1]);
  }
  return line;
}

/// Parses a "features" line into r (the fields it carries). Returns "" or what is wrong.
std::string parseFeaturesLine(const std::string& line, RawlogRecord* r) {
  std::vector<std::string> tok;
  std::istringstream ss(line);
  for (std::string w; ss >> w;) tok.push_back(w);
  size_t i = 0;
  std::string err;
  auto key = [&](const char* k) {
    if (!err.empty()) return;
    if (i >= tok.size() || tok[i] != k) err = std::string("expected '") + k + "'";
    ++i;
  };
  // One token as a double or a long, read back exactly (from_chars, any locale).
  auto parse = [&](auto* v, const char* what) {
    if (!err.empty()) return;
    if (i >= tok.size()) {
      err = "line ends early";
      return;
    }
    const std::string& s = tok[i++];
    const auto res = std::from_chars(s.data(), s.data() + s.size(), *v);
    if (res.ec != std::errc() || res.ptr != s.data() + s.size())
      err = std::string("bad ") + what + " '" + s + "'";
  };
  auto num = [&](double* v) { parse(v, "number"); };
  auto integer = [&](long* v) { parse(v, "integer"); };
  auto flag = [&](bool* b) {
    long v = 0;
    integer(&v);
    if (err.empty() && v != 0 && v != 1) err = "flag must be 0 or 1";
    *b = v == 1;
  };

  long frame = 0;
  key("frame");
  integer(&frame);
  r->frame = static_cast<int>(frame);
  key("t");
  num(&r->t);
  key("detected");
  flag(&r->detected);
  key("corners");
  for (auto& c : r->pixels) {
    num(&c.x());
    num(&c.y());
  }
  key("q_valid");
  flag(&r->q_valid);
  key("q");
  for (int k = 0; k < 4; ++k) num(&r->q(k));
  key("truth");
  bool has_truth = false;
  flag(&has_truth);
  r->truth.reset();
  if (has_truth) {
    RawlogPose p;
    for (double* v : {&p.x, &p.y, &p.z, &p.roll, &p.pitch, &p.yaw}) num(v);
    r->truth = p;
  }
  r->attitude.reset();
  if (err.empty() && i < tok.size() && tok[i] == "attitude") {
    key("attitude");
    bool has_attitude = false;
    flag(&has_attitude);
    std::array<double, 2> rp{};
    num(&rp[0]);
    num(&rp[1]);
    if (has_attitude && err.empty()) r->attitude = rp;
  }
  if (err.empty() && i != tok.size()) err = "extra text after the truth";
  return err;
}

}  // namespace

std::string imagesDirFor(const std::string& rawlog_path) {
  const fs::path p(rawlog_path);
  return (p.parent_path() / (p.stem().string() + "_Images")).string();
}

// ---------------------------------------------------------------------------------------
// Writer

RawlogWriter::RawlogWriter(const std::string& path, const std::string& images_dir,
                           const features::CameraIntrinsics& intrinsics)
    : path_(path), images_dir_(images_dir), intrinsics_(intrinsics) {
  if (!images_dir_.empty()) {
    std::error_code ec;
    fs::create_directories(images_dir_, ec);
    if (ec || !fs::is_directory(images_dir_))
      throw std::runtime_error("rawlog images folder " + images_dir_ + ": cannot create it (" +
                               (ec ? ec.message() : std::string("not a folder")) + ")");
  }
  errno = 0;
  out_.open(path_, std::ios::binary | std::ios::trunc);
  if (!out_)
    throw std::runtime_error("rawlog " + path_ + ": cannot open for writing (" +
                             (errno ? std::strerror(errno) : "unknown error") + ")");
}

RawlogWriter::~RawlogWriter() {
  if (!closed_) out_.close();  // errors are close()'s to report
}

void RawlogWriter::fail(const std::string& message) {
  if (error_.empty()) error_ = message;
}

void RawlogWriter::append(const std::string& bytes) {
  if (!error_.empty()) return;  // writing stopped at the first error
  errno = 0;
  out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out_.flush();  // the frame reaches the OS now: a crash loses at most the next one
  if (!out_)
    fail("rawlog " + path_ + ": write failed (" + (errno ? std::strerror(errno) : "unknown error") +
         ")");
}

void RawlogWriter::writeConfig(const std::string& yaml_text) {
  if (closed_) throw std::logic_error("RawlogWriter::writeConfig after close()");
  if (wrote_anything_)
    throw std::logic_error("RawlogWriter::writeConfig: the config must be the first object");
  wrote_anything_ = true;
  mrpt::obs::CObservationComment c;
  c.sensorLabel = kConfigLabel;
  c.timestamp = stampOf(0.0);
  c.text = yaml_text;
  std::ostringstream buf;
  auto ar = mrpt::serialization::archiveFrom<std::ostream>(buf);
  ar << c;
  append(buf.str());
}

void RawlogWriter::write(const RawlogFrame& f) {
  if (closed_) throw std::logic_error("RawlogWriter::write after close()");
  const bool store_image = f.image != nullptr && !images_dir_.empty();
  if (store_image && (static_cast<int>(f.image->getWidth()) != intrinsics_.width ||
                      static_cast<int>(f.image->getHeight()) != intrinsics_.height))
    throw std::invalid_argument(
        "RawlogWriter::write: image " + std::to_string(f.image->getWidth()) + "x" +
        std::to_string(f.image->getHeight()) + " differs from the camera's " +
        std::to_string(intrinsics_.width) + "x" + std::to_string(intrinsics_.height));
  wrote_anything_ = true;
  if (!error_.empty()) return;

  const auto stamp = stampOf(f.t);
  std::ostringstream buf;
  auto ar = mrpt::serialization::archiveFrom<std::ostream>(buf);

  mrpt::obs::CObservationIMU imu;
  imu.sensorLabel = kCommandLabel;
  imu.timestamp = stamp;
  imu.set(mrpt::obs::IMU_X_VEL, f.u(0));
  imu.set(mrpt::obs::IMU_Y_VEL, f.u(1));
  imu.set(mrpt::obs::IMU_Z_VEL, f.u(2));
  imu.set(mrpt::obs::IMU_YAW_VEL, f.u(3));
  ar << imu;

  if (f.truth) {
    mrpt::obs::CObservationRobotPose pose;
    pose.sensorLabel = kTruthLabel;
    pose.timestamp = stamp;
    // CPose3D takes (x, y, z, yaw, pitch, roll).
    pose.pose.mean = mrpt::poses::CPose3D(f.truth->x, f.truth->y, f.truth->z, f.truth->yaw,
                                          f.truth->pitch, f.truth->roll);
    ar << pose;
  }

  if (store_image) {
    char name[32];
    std::snprintf(name, sizeof name, "img_%06d.png", f.frame);
    const std::string file = (fs::path(images_dir_) / name).string();
    const auto w = static_cast<unsigned>(f.image->getWidth());
    const auto h = static_cast<unsigned>(f.image->getHeight());
    mrpt::img::CImage png(w, h, mrpt::img::CH_GRAY);
    for (unsigned y = 0; y < h; ++y) std::memcpy(png.ptrLine<uint8_t>(y), (*f.image)[y], w);
    if (!png.saveToFile(file)) {
      fail("rawlog image " + file + ": write failed");
      return;
    }
    mrpt::obs::CObservationImage cam;
    cam.sensorLabel = kCameraLabel;
    cam.timestamp = stamp;
    cam.cameraParams.ncols = w;
    cam.cameraParams.nrows = h;
    cam.cameraParams.setIntrinsicParamsFromValues(intrinsics_.px, intrinsics_.py, intrinsics_.u0,
                                                  intrinsics_.v0);
    cam.cameraParams.distortion = mrpt::img::DistortionModel::none;
    cam.cameraParams.dist.fill(0.0);
    // Serialised as the file name only; relative to the images folder, which a reader sets
    // as mrpt::img::CImage::setImagesPathBase (a process-wide setting, so not set here).
    cam.image.setExternalStorage(name);
    ar << cam;
  }

  mrpt::obs::CObservationComment features;
  features.sensorLabel = kFeaturesLabel;
  features.timestamp = stamp;
  features.text = featuresLine(f);
  ar << features;

  append(buf.str());
}

void RawlogWriter::close() {
  if (closed_) return;
  closed_ = true;
  errno = 0;
  out_.flush();
  if (!out_)
    fail("rawlog " + path_ + ": write failed (" + (errno ? std::strerror(errno) : "unknown error") +
         ")");
  out_.close();
  if (out_.fail()) fail("rawlog " + path_ + ": close failed");
  if (!error_.empty()) throw std::runtime_error(error_);
}

// ---------------------------------------------------------------------------------------
// Reader

namespace {

/// Counts the bytes read, so that a read that fails can tell "clean end of file" (nothing
/// of the object read) from "object cut short".
class CountingInput : public mrpt::io::CStream {
 public:
  explicit CountingInput(mrpt::io::CFileGZInputStream& in) : in_(in) {}
  size_t Read(void* buffer, size_t count) override {
    const size_t n = in_.Read(buffer, count);
    count_ += n;
    return n;
  }
  size_t Write(const void*, size_t) override { return 0; }
  uint64_t Seek(int64_t, CStream::TSeekOrigin) override {
    throw std::logic_error("CountingInput cannot seek");
  }
  uint64_t getTotalBytesCount() const override { return in_.getTotalBytesCount(); }
  uint64_t getPosition() const override { return count_; }
  uint64_t count() const { return count_; }

 private:
  mrpt::io::CFileGZInputStream& in_;
  uint64_t count_{0};
};

}  // namespace

struct RawlogReader::Impl {
  std::string path;
  std::string images_dir;
  mrpt::io::CFileGZInputStream file;
  std::unique_ptr<CountingInput> in;
  mrpt::serialization::CSerializable::Ptr pending;  // read, not yet used
  bool at_end{false};
  long objects{0};  // objects read so far

  enum class Got { kObject, kEnd, kCut, kDamaged };
  std::string damage;  // why the last read was kDamaged

  /// Reads the next object into *obj: kEnd at the end of the file (nothing read), kCut
  /// when the file ends inside the object, kDamaged when it cannot be read otherwise.
  Got read(mrpt::serialization::CSerializable::Ptr* obj) {
    const uint64_t start = in->count();
    try {
      auto ar = mrpt::serialization::archiveFrom(*in);
      *obj = ar.ReadObject();
      ++objects;
      return Got::kObject;
    } catch (const std::exception& e) {
      uint8_t probe = 0;
      if (in->Read(&probe, 1) == 0) return in->count() == start ? Got::kEnd : Got::kCut;
      damage = "object " + std::to_string(objects + 1) + " at byte " + std::to_string(start) +
               ": " + messageOf(e);
      return Got::kDamaged;
    }
  }
};

RawlogReader::RawlogReader(const std::string& path, const std::string& images_dir)
    : impl_(std::make_unique<Impl>()) {
  // The classes register themselves when libmrpt-obs loads, but a program that reaches
  // it only through ReadObject does not load it (--as-needed) and every read fails with
  // "class ... is not registered". Calling this references the library.
  mrpt::obs::registerAllClasses_mrpt_obs();
  impl_->path = path;
  impl_->images_dir = images_dir.empty() ? imagesDirFor(path) : images_dir;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw std::runtime_error("rawlog " + path + ": " +
                             (fs::exists(path, ec) ? "not a regular file" : "no such file"));
  std::string why;
  if (!impl_->file.open(path, why))
    throw std::runtime_error("rawlog " + path + ": cannot open (" + why + ")");
  impl_->in = std::make_unique<CountingInput>(impl_->file);

  // The first object decides whether this is a rawlog at all.
  mrpt::serialization::CSerializable::Ptr first;
  const Impl::Got got = impl_->read(&first);
  if (got == Impl::Got::kDamaged)
    throw std::runtime_error("rawlog " + path + ": not an MRPT rawlog (" + impl_->damage + ")");
  if (got == Impl::Got::kEnd) {
    impl_->at_end = true;  // an empty file: an empty rawlog
    return;
  }
  if (got == Impl::Got::kCut)
    throw std::runtime_error("rawlog " + path +
                             ": not an MRPT rawlog (its first object is incomplete)");
  if (!std::dynamic_pointer_cast<mrpt::obs::CObservation>(first))
    throw std::runtime_error("rawlog " + path +
                             ": not an observations-only rawlog (first object: " +
                             (first ? first->GetRuntimeClass()->className : "null") + ")");
  // CObservationComment does not serialise its sensorLabel: the config is the comment
  // that comes first, every later comment is a frame's features line.
  if (const auto c = std::dynamic_pointer_cast<mrpt::obs::CObservationComment>(first))
    config_ = c->text;
  else
    impl_->pending = first;
}

RawlogReader::~RawlogReader() = default;

bool RawlogReader::next(RawlogRecord* r) {
  Impl& m = *impl_;
  RawlogRecord rec;
  bool have_command = false;
  bool partial = false;  // some object of this frame read
  while (!m.at_end) {
    mrpt::serialization::CSerializable::Ptr obj = std::move(m.pending);
    m.pending.reset();
    if (!obj) {
      const auto got = m.read(&obj);
      if (got == Impl::Got::kDamaged)
        throw std::runtime_error("rawlog " + m.path + ": damaged " + m.damage);
      if (got != Impl::Got::kObject) {
        m.at_end = true;
        truncated_ = got == Impl::Got::kCut || partial;
        break;
      }
    }
    const auto o = std::dynamic_pointer_cast<mrpt::obs::CObservation>(obj);
    if (!o) continue;  // not ours
    const std::string& label = o->sensorLabel;
    if (auto c = std::dynamic_pointer_cast<mrpt::obs::CObservationComment>(o)) {
      // A comment after the first object: a features line, closing its frame (its
      // sensorLabel is not stored, see the constructor).
      const std::string err = parseFeaturesLine(c->text, &rec);
      if (!err.empty())
        throw std::runtime_error("rawlog " + m.path + ": object " + std::to_string(m.objects) +
                                 ": bad features line (" + err + "): " + c->text);
      if (!have_command)
        throw std::runtime_error("rawlog " + m.path + ": frame " + std::to_string(rec.frame) +
                                 " has no command");
      *r = std::move(rec);
      return true;
    }
    if (label == kCommandLabel) {
      if (auto imu = std::dynamic_pointer_cast<mrpt::obs::CObservationIMU>(o)) {
        using namespace mrpt::obs;
        int k = 0;
        for (auto idx : {IMU_X_VEL, IMU_Y_VEL, IMU_Z_VEL, IMU_YAW_VEL})
          rec.u(k++) = imu->has(idx) ? imu->get(idx) : 0.0;
        have_command = true;
        partial = true;
      }
    } else if (label == kCameraLabel) {
      if (auto cam = std::dynamic_pointer_cast<mrpt::obs::CObservationImage>(o)) {
        if (cam->image.isExternallyStored()) {
          const fs::path name = cam->image.getExternalStorageFile();
          const fs::path full = name.is_absolute() ? name : fs::path(m.images_dir) / name;
          rec.image_file = fs::absolute(full).lexically_normal().string();
        }
        const auto& k = cam->cameraParams;
        features::CameraIntrinsics in;
        in.px = k.fx();
        in.py = k.fy();
        in.u0 = k.cx();
        in.v0 = k.cy();
        in.width = static_cast<int>(k.ncols);
        in.height = static_cast<int>(k.nrows);
        rec.intrinsics = in;
        partial = true;
      }
    } else if (label == kTruthLabel) {
      partial = true;  // the exact truth comes with the features line
    }
  }
  return false;
}

}  // namespace tcmpc::io
