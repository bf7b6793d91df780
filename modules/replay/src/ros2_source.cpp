// ROS 2 bags: a rosbag2 folder (metadata.yaml and its storage files) or one .mcap / .db3
// file; CDR-encoded sensor_msgs/msg/Image, CompressedImage and CameraInfo decoded here
// (classic CDR as ROS 2's rmw writes it: a 4-byte encapsulation header, then each value
// aligned to its size, from after that header).
#include "ros2_source.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <future>
#include <map>

#include "image_msg.h"
#include "ros2_storage.h"

namespace tcmpc::replay {
namespace {
namespace fs = std::filesystem;

constexpr const char* kImage = "sensor_msgs/msg/Image";
constexpr const char* kCompressed = "sensor_msgs/msg/CompressedImage";
constexpr const char* kCameraInfo = "sensor_msgs/msg/CameraInfo";
constexpr std::size_t kAhead = 2;  // compressed frames decoding on their own threads

/// Classic CDR, little- or big-endian as its header says; every read bounds-checked (past
/// the end: ok() false, zeros).
class Cdr {
 public:
  Cdr(const std::uint8_t* p, std::size_t n) {
    if (n < 4 || p[0] != 0 || p[1] > 1) {
      ok_ = false;
      return;
    }
    little_ = p[1] == 1;
    p_ = p + 4;
    n_ = n - 4;
  }
  template <class T>
  T num() {
    align(sizeof(T));
    if (!ok_ || n_ - i_ < sizeof(T)) return fail<T>();
    std::uint8_t b[sizeof(T)];
    std::memcpy(b, p_ + i_, sizeof(T));
    if (!little_) std::reverse(b, b + sizeof(T));
    i_ += sizeof(T);
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
  std::string str() {
    const auto len = num<std::uint32_t>();  // with its terminating NUL
    if (!ok_ || len > n_ - i_) return fail<std::string>();
    std::string s(reinterpret_cast<const char*>(p_ + i_), len > 0 ? len - 1 : 0);
    i_ += len;
    return s;
  }
  /// A uint8[] sequence, not copied.
  std::pair<const std::uint8_t*, std::size_t> bytes() {
    const auto len = num<std::uint32_t>();
    if (!ok_ || len > n_ - i_) return fail<std::pair<const std::uint8_t*, std::size_t>>();
    const std::uint8_t* at = p_ + i_;
    i_ += len;
    return {at, len};
  }
  bool ok() const { return ok_; }

 private:
  void align(std::size_t k) {
    const std::size_t a = (i_ + k - 1) / k * k;
    if (a > n_) ok_ = false;
    i_ = std::min(a, n_);
  }
  template <class T>
  T fail() {
    ok_ = false;
    return T{};
  }
  const std::uint8_t* p_{nullptr};
  std::size_t n_{0};
  std::size_t i_{0};
  bool little_{true};
  bool ok_{true};
};

/// std_msgs/msg/Header's stamp, ns (frame_id read past).
std::int64_t headerStamp(Cdr* c) {
  const auto sec = c->num<std::int32_t>();
  const auto nsec = c->num<std::uint32_t>();
  c->str();
  return static_cast<std::int64_t>(sec) * 1000000000 + nsec;
}

struct Lens {
  features::CameraIntrinsics k;
  std::string model;       // CameraInfo distortion_model
  std::vector<double> d;   // its coefficients
  std::string applied;     // the lens model applied to the corners, for describe()
};

/// CameraInfo's distortion as the corners' lens model: plumb_bob (and rational_polynomial
/// whose denominator k4..k6 is zero) as k1 k2 p1 p2 k3, equidistant as k1..k4; all-zero
/// coefficients or an empty d: none. Another model leaves none and says so in l->applied.
void applyDistortion(Lens* l) {
  const auto& d = l->d;
  const auto at = [&](size_t i) { return i < d.size() ? d[i] : 0.0; };
  l->applied = "none";
  if (std::all_of(d.begin(), d.end(), [](double v) { return v == 0.0; })) return;
  features::CameraIntrinsics& k = l->k;
  const bool rational_plain = l->model == "rational_polynomial" && at(5) == 0.0 &&
                              at(6) == 0.0 && at(7) == 0.0;
  if ((l->model == "plumb_bob" && d.size() <= 5) || rational_plain) {
    k.distortion = features::LensModel::kPlumbBob;
    k.k1 = at(0), k.k2 = at(1), k.p1 = at(2), k.p2 = at(3), k.k3 = at(4);
    l->applied = "plumb_bob";
  } else if (l->model == "equidistant" && d.size() == 4) {
    k.distortion = features::LensModel::kEquidistant;
    k.k1 = at(0), k.k2 = at(1), k.k3 = at(2), k.k4 = at(3);
    l->applied = "equidistant";
  } else {
    l->applied = "'" + l->model + "' with " + std::to_string(d.size()) +
                 " coefficients NOT applied (give --camera)";
  }
}

/// The first CameraInfo's K, size and distortion; none when K or the size is zero.
std::optional<Lens> cameraInfo(const std::uint8_t* p, std::size_t n) {
  Cdr c(p, n);
  headerStamp(&c);
  Lens l;
  const auto h = c.num<std::uint32_t>(), w = c.num<std::uint32_t>();
  l.model = c.str();
  const auto nd = c.num<std::uint32_t>();
  if (!c.ok() || nd > 64) return std::nullopt;
  for (std::uint32_t i = 0; i < nd; ++i) l.d.push_back(c.num<double>());
  double K[9];
  for (double& v : K) v = c.num<double>();
  if (!c.ok() || K[0] <= 0.0 || K[4] <= 0.0 || w == 0 || h == 0) return std::nullopt;
  l.k.px = K[0];  // K = [fx 0 cx; 0 fy cy; 0 0 1], row-major
  l.k.u0 = K[2];
  l.k.py = K[4];
  l.k.v0 = K[5];
  l.k.width = static_cast<int>(w);
  l.k.height = static_cast<int>(h);
  applyDistortion(&l);
  return l;
}

/// "1700000000.033333333"
std::string stampText(std::int64_t ns) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%lld.%09lld", static_cast<long long>(ns / 1000000000),
                static_cast<long long>(ns % 1000000000));
  return buf;
}

/// The storage files of a bag: a folder's metadata.yaml list (or its .mcap / .db3 files,
/// in name order, when it has none), or the one file.
std::vector<fs::path> storageFiles(const fs::path& path) {
  if (!fs::is_directory(path)) return {path};
  const fs::path meta = path / "metadata.yaml";
  std::vector<fs::path> files;
  if (fs::exists(meta)) {
    try {
      const YAML::Node info = YAML::LoadFile(meta.string())["rosbag2_bagfile_information"];
      if (!info) throw InputError(meta.string() + ": no rosbag2_bagfile_information");
      for (const auto& f : info["relative_file_paths"]) files.push_back(path / f.as<std::string>());
    } catch (const YAML::Exception& e) {
      throw InputError(meta.string() + ": not a rosbag2 metadata file (" + e.what() + ")");
    }
    if (files.empty()) throw InputError(meta.string() + ": relative_file_paths lists no file");
    return files;
  }
  for (const auto& e : fs::directory_iterator(path)) {
    const std::string x = e.path().extension().string();
    if (x == ".mcap" || x == ".db3") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::unique_ptr<Ros2Storage> openStorage(const fs::path& file) {
  if (!fs::exists(file)) throw InputError(file.string() + ": no such file (listed by the bag)");
  if (file.extension() == ".db3") return openDb3(file.string());
  return openMcap(file.string());
}

bool isImageType(const std::string& t) { return t == kImage || t == kCompressed; }

std::string listing(const std::vector<Ros2Topic>& topics, bool images_only) {
  std::string s;
  for (const auto& t : topics) {
    if (images_only && !isImageType(t.type)) continue;
    s += (s.empty() ? "" : "; ") + t.name + " (" + t.type + ", " + std::to_string(t.count) +
         (t.count == 1 ? " message)" : " messages)");
  }
  return s;
}

/// The image topic to replay, or InputError naming the choices (as for ROS 1 bags).
const Ros2Topic& chooseTopic(const std::string& path, const std::vector<Ros2Topic>& topics,
                             const std::string& want) {
  std::vector<const Ros2Topic*> images;
  for (const auto& t : topics)
    if (isImageType(t.type)) images.push_back(&t);
  if (images.empty()) {
    if (topics.empty()) throw InputError(path + ": the bag has no topics");
    throw InputError(path + ": no image topic (" + kImage + " or " + kCompressed +
                     "); the bag has: " + listing(topics, false));
  }
  if (want.empty()) {
    if (images.size() == 1) return *images.front();
    throw InputError(path + ": " + std::to_string(images.size()) +
                     " image topics, choose one with --topic: " + listing(topics, true));
  }
  for (const auto& t : topics) {
    if (t.name != want) continue;
    if (!isImageType(t.type))
      throw InputError(path + ": topic " + want + " is " + t.type +
                       ", not an image; image topics: " + listing(topics, true));
    return t;
  }
  throw InputError(path + ": no topic " + want + "; image topics: " + listing(topics, true));
}

/// `/cam/image_raw` (and `/cam/image_raw/compressed`) go with `/cam/camera_info`; else the
/// only CameraInfo topic; else none.
std::string cameraInfoTopic(const std::vector<Ros2Topic>& topics, std::string image) {
  const std::string suffix = "/compressed";
  if (image.size() > suffix.size() && image.rfind(suffix) == image.size() - suffix.size())
    image.resize(image.size() - suffix.size());
  const auto slash = image.rfind('/');
  const std::string beside =
      (slash == std::string::npos ? std::string() : image.substr(0, slash)) + "/camera_info";
  std::string only;
  int n = 0;
  for (const auto& t : topics) {
    if (t.type != kCameraInfo) continue;
    if (t.name == beside) return beside;
    only = t.name;
    ++n;
  }
  return n == 1 ? only : "";
}

class Ros2Source : public FrameSource {
 public:
  Ros2Source(const std::string& path, const SourceOptions& o) : path_(path) {
    for (const fs::path& f : storageFiles(path)) storages_.push_back(openStorage(f));
    if (storages_.empty()) throw InputError(path + ": no .mcap or .db3 file in the folder");
    mergeTopics();
    const Ros2Topic& t = chooseTopic(path, topics_, o.topic);
    topic_ = t.name;
    type_ = t.type;
    count_ = t.count;
    readCameraInfo(cameraInfoTopic(topics_, topic_));
    storages_.front()->select(topic_);
  }

  std::optional<SourceFrame> next() override {
    while (!ended_ && ahead_.size() < kAhead) {
      std::optional<std::future<SourceFrame>> f = readOne();
      if (!f) break;
      ahead_.push_back(std::move(*f));
    }
    if (ahead_.empty()) return std::nullopt;
    SourceFrame f = ahead_.front().get();
    ahead_.pop_front();
    return f;
  }

  bool truncated() const override { return truncated_; }
  std::optional<features::CameraIntrinsics> intrinsics() const override {
    if (!lens_) return std::nullopt;
    return lens_->k;
  }

  std::string describe() const override {
    std::string kinds;
    for (const auto& s : storages_)
      if (kinds.find(s->describe()) == std::string::npos)
        kinds += (kinds.empty() ? "" : ", ") + s->describe();
    return "ROS 2 bag " + path_ + " (" + kinds + "), topic " + topic_ + " (" + type_ + ", " +
           std::to_string(count_) + " frames" +
           (lens_ ? ", camera_info, distortion " + lens_->applied : "") + ")";
  }

 private:
  void mergeTopics() {
    std::map<std::string, Ros2Topic> all;
    for (const auto& s : storages_)
      for (const auto& t : s->topics()) {
        auto [it, fresh] = all.emplace(t.name, t);
        if (!fresh) it->second.count += t.count;
      }
    for (auto& [name, t] : all) topics_.push_back(std::move(t));
  }

  void readCameraInfo(const std::string& topic) {
    if (topic.empty()) return;
    for (const auto& s : storages_) {
      s->select(topic);
      Ros2Message m;
      std::string why;
      if (s->next(&m, &why) == Ros2Storage::Next::kMessage) {
        lens_ = cameraInfo(m.data, m.size);  // an unreadable one: no intrinsics
        return;
      }
    }
  }

  /// The next message's frame (its decoding under way), std::nullopt at the end.
  std::optional<std::future<SourceFrame>> readOne() {
    Ros2Message m;
    std::string why;
    for (;;) {
      const auto got = storages_[file_]->next(&m, &why);
      if (got == Ros2Storage::Next::kMessage) break;
      if (got == Ros2Storage::Next::kCut) {
        ended_ = true;  // one frame saying so, then the end
        truncated_ = true;
        SourceFrame f;
        f.index = index_++;
        f.t = last_t_;
        f.name = topic_ + " after " + std::to_string(index_ - 1) + " frames";
        f.error = "the bag is cut short: " + why + "; the frames after it are lost";
        return ready(std::move(f));
      }
      if (++file_ >= storages_.size()) {
        ended_ = true;
        return std::nullopt;
      }
      storages_[file_]->select(topic_);
    }
    return decode(m);
  }

  std::future<SourceFrame> decode(const Ros2Message& m) {
    const auto start = std::chrono::steady_clock::now();
    SourceFrame f;
    f.index = index_++;
    Cdr c(m.data, m.size);
    std::int64_t stamp = headerStamp(&c);
    if (stamp == 0) stamp = static_cast<std::int64_t>(m.log_time_ns);
    if (!t0_) t0_ = stamp;
    f.t = last_t_ = static_cast<double>(stamp - *t0_) * 1e-9;
    f.name = topic_ + " @ " + stampText(stamp);
    if (type_ == kImage) {
      RawImageView v;
      v.height = c.num<std::uint32_t>();
      v.width = c.num<std::uint32_t>();
      v.encoding = c.str();
      v.big_endian = c.num<std::uint8_t>() != 0;
      v.step = c.num<std::uint32_t>();
      std::tie(v.data, v.size) = c.bytes();
      if (!c.ok())
        f.error = "a malformed " + type_ + " message (" + std::to_string(m.size) + " bytes)";
      else
        f.ok = rawToGrey(v, &f.image, &f.error);
      f.decode_us = us(start);
      return ready(std::move(f));
    }
    const std::string format = c.str();
    const auto [data, size] = c.bytes();
    if (!c.ok()) {
      f.error = "a malformed " + type_ + " message (" + std::to_string(m.size) + " bytes)";
      return ready(std::move(f));
    }
    std::vector<std::uint8_t> bytes(data, data + size);  // the storage's are not kept
    return std::async(std::launch::async,
                      [f = std::move(f), format, bytes = std::move(bytes), start]() mutable {
                        f.ok = compressedToGrey(format, bytes.data(), bytes.size(), &f.image,
                                                &f.error);
                        f.decode_us = us(start);
                        return std::move(f);
                      });
  }

  static double us(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
        .count();
  }
  static std::future<SourceFrame> ready(SourceFrame f) {
    std::promise<SourceFrame> p;
    p.set_value(std::move(f));
    return p.get_future();
  }

  std::string path_;
  std::vector<std::unique_ptr<Ros2Storage>> storages_;
  std::vector<Ros2Topic> topics_;
  std::string topic_, type_;
  std::uint64_t count_{0};
  std::optional<Lens> lens_;
  std::size_t file_{0};
  bool ended_{false};
  bool truncated_{false};
  int index_{0};
  double last_t_{0.0};
  std::optional<std::int64_t> t0_;
  std::deque<std::future<SourceFrame>> ahead_;
};

}  // namespace

bool isRos2Bag(const std::string& path) {
  const fs::path p(path);
  const std::string x = p.extension().string();
  if (x == ".mcap" || x == ".db3") return true;
  return fs::is_directory(p) && fs::exists(p / "metadata.yaml");
}

std::unique_ptr<FrameSource> openRos2Bag(const std::string& path, const SourceOptions& options) {
  return std::make_unique<Ros2Source>(path, options);
}

}  // namespace tcmpc::replay
