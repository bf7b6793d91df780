#include "tcmpc/io/rawlog.h"

#include <mrpt/core/Clock.h>
#include <mrpt/img/CImage.h>
#include <mrpt/img/TCamera.h>
#include <mrpt/io/CFileGZInputStream.h>
#include <mrpt/io/CStream.h>
#include <mrpt/obs/CObservationComment.h>
#include <mrpt/obs/CObservationIMU.h>
#include <mrpt/obs/CActionCollection.h>
#include <mrpt/obs/CObservationImage.h>
#include <mrpt/obs/CObservationStereoImages.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/obs/CObservationRobotPose.h>
#include <mrpt/obs/registerAllClasses.h>
#include <mrpt/poses/CPose3D.h>
#include <mrpt/serialization/CArchive.h>
#include <mrpt/serialization/archiveFrom_std_streams.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <vector>

#include "tcmpc/common/luma.h"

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
    errno = 0;
    if (!png.saveToFile(file)) {
      fail("rawlog image " + file + ": write failed" +
           (errno ? " (" + std::string(std::strerror(errno)) + ")" : std::string()));
      return;
    }
    mrpt::obs::CObservationImage cam;
    cam.sensorLabel = kCameraLabel;
    cam.timestamp = stamp;
    cam.cameraParams.ncols = w;
    cam.cameraParams.nrows = h;
    cam.cameraParams.setIntrinsicParamsFromValues(intrinsics_.px, intrinsics_.py, intrinsics_.u0,
                                                  intrinsics_.v0);
    // The lens model of the corners, in MRPT's terms (ViSP's kdu has none: it stays in the
    // config comment).
    cam.cameraParams.distortion = mrpt::img::DistortionModel::none;
    cam.cameraParams.dist.fill(0.0);
    const features::CameraIntrinsics& k = intrinsics_;
    if (k.distortion == features::LensModel::kPlumbBob) {
      cam.cameraParams.distortion = mrpt::img::DistortionModel::plumb_bob;
      cam.cameraParams.dist = {k.k1, k.k2, k.p1, k.p2, k.k3, 0.0, 0.0, 0.0};
    } else if (k.distortion == features::LensModel::kEquidistant) {
      cam.cameraParams.distortion = mrpt::img::DistortionModel::kannala_brandt;
      cam.cameraParams.dist = {k.k1, k.k2, 0.0, 0.0, k.k3, k.k4, 0.0, 0.0};
    }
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
  RawlogReadOptions options;
  mrpt::io::CFileGZInputStream file;
  std::unique_ptr<CountingInput> in;
  mrpt::obs::CObservation::Ptr pending;          // read, not yet used
  std::deque<mrpt::obs::CObservation::Ptr> queue;  // the rest of a CSensoryFrame
  bool at_end{false};
  bool ours{false};  // our config or a features line was seen: frames end with the latter
  long objects{0};   // objects read so far
  int frames{0};     // frames returned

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

  /// Queues what one object holds: an observation, or a CSensoryFrame's observations
  /// (a CActionCollection, the odometry of the other format, holds none we read).
  void take(const mrpt::serialization::CSerializable::Ptr& obj) {
    if (auto o = std::dynamic_pointer_cast<mrpt::obs::CObservation>(obj)) {
      queue.push_back(o);
    } else if (auto sf = std::dynamic_pointer_cast<mrpt::obs::CSensoryFrame>(obj)) {
      for (const auto& o : *sf)
        if (o) queue.push_back(o);
    }
  }

  /// The next observation, in file order, through pending, a sensory frame's queue and the
  /// file.
  Got nextObservation(mrpt::obs::CObservation::Ptr* o) {
    if (pending) {
      *o = std::move(pending);
      pending.reset();
      return Got::kObject;
    }
    while (queue.empty()) {
      mrpt::serialization::CSerializable::Ptr obj;
      const Got got = read(&obj);
      if (got != Got::kObject) return got;
      take(obj);
    }
    *o = queue.front();
    queue.pop_front();
    return Got::kObject;
  }

  /// An external image's file: absolute as stored, else under the images folder, else
  /// beside the rawlog (the two places MRPT's tools look).
  std::string externalFile(const std::string& stored) const {
    const fs::path name = stored;
    if (name.is_absolute()) return name.lexically_normal().string();
    fs::path full = fs::path(images_dir) / name;
    std::error_code ec;
    if (!fs::exists(full, ec)) {
      const fs::path beside = fs::path(path).parent_path() / name;
      if (fs::exists(beside, ec)) full = beside;
    }
    return fs::absolute(full).lexically_normal().string();
  }

  void readImage(const mrpt::img::CImage& img, const mrpt::img::TCamera& k, RawlogRecord* rec);
  bool readImageObservation(const mrpt::obs::CObservation& o, RawlogRecord* rec);
};

namespace {

/// A grey copy of an 8-bit inline CImage (MRPT keeps colour as BGR). "" or what is wrong.
std::string greyOf(const mrpt::img::CImage& img, vpImage<unsigned char>* out) {
  if (img.getPixelDepth() != mrpt::img::PixelDepth::D8U)
    return "the inline image is not 8 bits per channel";
  const auto w = static_cast<unsigned>(img.getWidth());
  const auto h = static_cast<unsigned>(img.getHeight());
  const int channels = static_cast<int>(img.getChannelCount());
  if (w == 0 || h == 0) return "the inline image is empty";
  if (channels != 1 && channels != 3 && channels != 4)
    return "the inline image has " + std::to_string(channels) + " channels";
  out->resize(h, w);
  for (unsigned y = 0; y < h; ++y) {
    const uint8_t* row = img.ptrLine<uint8_t>(y);
    unsigned char* q = (*out)[y];
    if (channels == 1) {
      std::memcpy(q, row, w);
      continue;
    }
    for (unsigned x = 0; x < w; ++x, row += channels) q[x] = common::luma601(row[2], row[1], row[0]);
  }
  return "";
}

std::string distortionName(mrpt::img::DistortionModel m) {
  switch (m) {
    case mrpt::img::DistortionModel::plumb_bob: return "plumb_bob";
    case mrpt::img::DistortionModel::kannala_brandt: return "kannala_brandt";
    default: return "none";
  }
}

}  // namespace

void RawlogReader::Impl::readImage(const mrpt::img::CImage& img, const mrpt::img::TCamera& k,
                                   RawlogRecord* rec) {
  if (img.isExternallyStored()) {
    rec->image_file = externalFile(img.getExternalStorageFile());
  } else if (options.pixels) {
    auto grey = std::make_shared<vpImage<unsigned char>>();
    rec->image_error = greyOf(img, grey.get());
    if (rec->image_error.empty()) rec->image = std::move(grey);
  }
  features::CameraIntrinsics in;
  in.px = k.fx();
  in.py = k.fy();
  in.u0 = k.cx();
  in.v0 = k.cy();
  in.width = static_cast<int>(k.ncols);
  in.height = static_cast<int>(k.nrows);
  rec->intrinsics = in;
  rec->distortion = distortionName(k.distortion);
  rec->dist = k.dist;
  if (rec->distortion == "none") rec->dist.fill(0.0);
}

/// Fills rec from an image observation of the chosen sensor; false for anything else.
bool RawlogReader::Impl::readImageObservation(const mrpt::obs::CObservation& o,
                                              RawlogRecord* rec) {
  if (!options.sensor_label.empty() && o.sensorLabel != options.sensor_label) return false;
  if (const auto* cam = dynamic_cast<const mrpt::obs::CObservationImage*>(&o)) {
    readImage(cam->image, cam->cameraParams, rec);
  } else if (const auto* st = dynamic_cast<const mrpt::obs::CObservationStereoImages*>(&o)) {
    if (!options.stereo_right) {
      readImage(st->imageLeft, st->leftCamera, rec);
    } else if (st->hasImageRight) {
      readImage(st->imageRight, st->rightCamera, rec);
    } else {
      readImage(st->imageLeft, st->rightCamera, rec);
      rec->image_file.clear();
      rec->image.reset();
      rec->image_error = "the stereo observation has no right image";
    }
  } else {
    return false;
  }
  rec->sensor_label = o.sensorLabel;
  const std::string cls = o.GetRuntimeClass()->className;  // "mrpt::obs::CObservationImage"
  rec->sensor_kind = cls.substr(cls.rfind(':') == std::string::npos ? 0 : cls.rfind(':') + 1);
  rec->t = mrpt::Clock::toDouble(o.timestamp);
  return true;
}

RawlogReader::RawlogReader(const std::string& path, const std::string& images_dir)
    : RawlogReader(path, RawlogReadOptions{images_dir}) {}

RawlogReader::RawlogReader(const std::string& path, const RawlogReadOptions& options)
    : impl_(std::make_unique<Impl>()) {
  // The classes register themselves when libmrpt-obs loads, but a program that reaches
  // it only through ReadObject does not load it (--as-needed) and every read fails with
  // "class ... is not registered". Calling this references the library.
  mrpt::obs::registerAllClasses_mrpt_obs();
  impl_->path = path;
  impl_->options = options;
  impl_->images_dir = options.images_dir.empty() ? imagesDirFor(path) : options.images_dir;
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
  if (!std::dynamic_pointer_cast<mrpt::obs::CObservation>(first) &&
      !std::dynamic_pointer_cast<mrpt::obs::CSensoryFrame>(first) &&
      !std::dynamic_pointer_cast<mrpt::obs::CActionCollection>(first))
    throw std::runtime_error("rawlog " + path + ": not an MRPT rawlog (first object: " +
                             (first ? first->GetRuntimeClass()->className : "null") +
                             ", not an observation, CSensoryFrame or CActionCollection)");
  // CObservationComment does not serialise its sensorLabel: ours is the config when it
  // comes first, every later comment of ours is a frame's features line.
  if (const auto c = std::dynamic_pointer_cast<mrpt::obs::CObservationComment>(first)) {
    config_ = c->text;  // (frames are ours once a features line is seen)
  } else {
    impl_->take(first);
  }
}

RawlogReader::~RawlogReader() = default;

namespace {
/// Our features lines start with "frame "; another program's comments are not ours to read.
bool isFeaturesLine(const std::string& text) { return text.rfind("frame ", 0) == 0; }
}  // namespace

bool RawlogReader::next(RawlogRecord* r) {
  Impl& m = *impl_;
  RawlogRecord rec;
  rec.frame = m.frames;
  bool have_command = false, have_image = false;
  bool partial = false;  // some object of this frame read
  const auto done = [&]() {
    ++m.frames;
    *r = std::move(rec);
    return true;
  };
  while (!m.at_end) {
    mrpt::obs::CObservation::Ptr o;
    const auto got = m.nextObservation(&o);
    if (got == Impl::Got::kDamaged)
      throw std::runtime_error("rawlog " + m.path + ": damaged " + m.damage);
    if (got != Impl::Got::kObject) {
      m.at_end = true;
      truncated_ = got == Impl::Got::kCut || (m.ours && partial);
      // Another program's frame is its image observation: complete once read.
      if (have_image && !m.ours) return done();
      break;
    }
    const std::string& label = o->sensorLabel;
    if (auto c = std::dynamic_pointer_cast<mrpt::obs::CObservationComment>(o)) {
      if (!isFeaturesLine(c->text)) continue;
      // A features line, closing its frame (its sensorLabel is not stored).
      m.ours = true;
      const std::string err = parseFeaturesLine(c->text, &rec);
      if (!err.empty())
        throw std::runtime_error("rawlog " + m.path + ": object " + std::to_string(m.objects) +
                                 ": bad features line (" + err + "): " + c->text);
      if (!have_command)
        throw std::runtime_error("rawlog " + m.path + ": frame " + std::to_string(rec.frame) +
                                 " has no command");
      rec.features_line = true;
      return done();
    }
    if (label == kCommandLabel && std::dynamic_pointer_cast<mrpt::obs::CObservationIMU>(o)) {
      if (have_command || have_image) {  // the next frame starts
        m.pending = o;
        return done();
      }
      const auto imu = std::dynamic_pointer_cast<mrpt::obs::CObservationIMU>(o);
      using namespace mrpt::obs;
      int k = 0;
      for (auto idx : {IMU_X_VEL, IMU_Y_VEL, IMU_Z_VEL, IMU_YAW_VEL})
        rec.u(k++) = imu->has(idx) ? imu->get(idx) : 0.0;
      have_command = partial = true;
      continue;
    }
    if (label == kTruthLabel && std::dynamic_pointer_cast<mrpt::obs::CObservationRobotPose>(o)) {
      partial = true;  // the exact truth comes with the features line
      continue;
    }
    if (have_image && (m.options.sensor_label.empty() || label == m.options.sensor_label) &&
        (std::dynamic_pointer_cast<mrpt::obs::CObservationImage>(o) ||
         std::dynamic_pointer_cast<mrpt::obs::CObservationStereoImages>(o))) {
      m.pending = o;  // the next frame's image: this one is complete
      return done();
    }
    if (m.readImageObservation(*o, &rec)) have_image = partial = true;
  }
  return false;
}

std::vector<RawlogImageSensor> rawlogImageSensors(const std::string& path) {
  RawlogReadOptions o;
  o.pixels = false;
  RawlogReader reader(path, o);
  std::vector<RawlogImageSensor> out;
  RawlogRecord r;
  while (reader.next(&r)) {
    if (!r.intrinsics) continue;  // a frame of ours without its image
    auto it = std::find_if(out.begin(), out.end(),
                           [&](const RawlogImageSensor& s) { return s.label == r.sensor_label; });
    if (it == out.end())
      it = out.insert(out.end(), RawlogImageSensor{r.sensor_label, r.sensor_kind, 0});
    ++it->count;
  }
  return out;
}

}  // namespace tcmpc::io
