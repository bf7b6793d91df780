// ROS 1 bags through Debian's rosbag_storage (no roscore, no catkin workspace): one
// rosbag::View over the image topic, iterated one message per next(), so a bag of any
// length is streamed chunk by chunk, never loaded whole.
#include "bag_source.h"

#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "image_msg.h"
#include "tcmpc/common/luma.h"

namespace tcmpc::replay {
namespace {

constexpr const char* kImage = "sensor_msgs/Image";
constexpr const char* kCompressed = "sensor_msgs/CompressedImage";
constexpr const char* kCameraInfo = "sensor_msgs/CameraInfo";

struct TopicInfo {
  std::string type;    // the first connection's datatype
  std::uint32_t n{0};  // messages on the topic, all connections
};
using Topics = std::map<std::string, TopicInfo>;  // sorted by name: stable messages

bool isImageType(const std::string& type) { return type == kImage || type == kCompressed; }

Topics listTopics(const rosbag::Bag& bag) {
  Topics topics;
  rosbag::View all(bag);
  for (const rosbag::ConnectionInfo* c : all.getConnections())
    topics.emplace(c->topic, TopicInfo{c->datatype, 0});
  for (auto& [name, info] : topics) info.n = rosbag::View(bag, rosbag::TopicQuery(name)).size();
  return topics;
}

/// "/a (sensor_msgs/Image, 2 messages); /b (...)" for the topics that pass `keep`.
template <class Keep>
std::string listing(const Topics& topics, Keep keep) {
  std::string s;
  for (const auto& [name, info] : topics) {
    if (!keep(info)) continue;
    if (!s.empty()) s += "; ";
    s += name + " (" + info.type + ", " + std::to_string(info.n) +
         (info.n == 1 ? " message)" : " messages)");
  }
  return s;
}

std::string imageListing(const Topics& topics) {
  return listing(topics, [](const TopicInfo& i) { return isImageType(i.type); });
}

/// The image topic to replay, or InputError naming the choices.
std::string chooseTopic(const std::string& path, const Topics& topics, const std::string& want) {
  std::vector<std::string> images;
  for (const auto& [name, info] : topics)
    if (isImageType(info.type)) images.push_back(name);
  if (images.empty()) {
    if (topics.empty()) throw InputError(path + ": the bag has no messages (no topics)");
    throw InputError(path + ": no image topic (" + kImage + " or " + kCompressed +
                     "); the bag has: " + listing(topics, [](const TopicInfo&) { return true; }));
  }
  if (want.empty()) {
    if (images.size() == 1) return images.front();
    throw InputError(path + ": " + std::to_string(images.size()) +
                     " image topics, choose one with --topic: " + imageListing(topics));
  }
  const auto it = topics.find(want);
  if (it == topics.end())
    throw InputError(path + ": no topic " + want + "; image topics: " + imageListing(topics));
  if (!isImageType(it->second.type))
    throw InputError(path + ": topic " + want + " is " + it->second.type +
                     ", not an image; image topics: " + imageListing(topics));
  return want;
}

/// The CameraInfo topic beside `image_topic`: `/cam/image_raw` and
/// `/cam/image_raw/compressed` (image_transport) go with `/cam/camera_info`; else the bag's
/// only CameraInfo topic; else none ("").
std::string cameraInfoTopic(const Topics& topics, std::string image_topic) {
  const std::string suffix = "/compressed";
  if (image_topic.size() > suffix.size() &&
      image_topic.compare(image_topic.size() - suffix.size(), suffix.size(), suffix) == 0)
    image_topic.resize(image_topic.size() - suffix.size());
  const std::size_t slash = image_topic.rfind('/');
  const std::string beside =
      (slash == std::string::npos ? std::string() : image_topic.substr(0, slash)) + "/camera_info";
  const auto it = topics.find(beside);
  if (it != topics.end() && it->second.type == kCameraInfo) return beside;
  std::string only;
  for (const auto& [name, info] : topics) {
    if (info.type != kCameraInfo) continue;
    if (!only.empty()) return "";  // several and none beside the images: no guess
    only = name;
  }
  return only;
}

/// K of the first CameraInfo on `topic` as the pinhole intrinsics; none when the topic has
/// no readable message or K is zero (an uncalibrated camera publishes K = 0).
/// The distortion D is not applied and not exposed (nor R, P, binning, ROI): frames are
/// replayed as recorded; the replay front end will undistort the detected corners later.
std::optional<features::CameraIntrinsics> readIntrinsics(const rosbag::Bag& bag,
                                                         const std::string& topic) {
  if (topic.empty()) return std::nullopt;
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  for (const rosbag::MessageInstance& m : view) {
    const sensor_msgs::CameraInfo::ConstPtr ci = m.instantiate<sensor_msgs::CameraInfo>();
    if (!ci) continue;
    if (ci->K[0] <= 0.0 || ci->K[4] <= 0.0 || ci->width == 0 || ci->height == 0)
      return std::nullopt;
    features::CameraIntrinsics k;
    k.px = ci->K[0];  // K = [fx 0 cx; 0 fy cy; 0 0 1], row-major
    k.u0 = ci->K[2];
    k.py = ci->K[4];
    k.v0 = ci->K[5];
    k.width = static_cast<int>(ci->width);
    k.height = static_cast<int>(ci->height);
    return k;
  }
  return std::nullopt;
}

/// "1700000000.033333333": a ROS time as the bag has it, to the nanosecond.
std::string stampText(const ros::Time& t) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%u.%09u", t.sec, t.nsec);
  return buf;
}

class BagSource : public FrameSource {
 public:
  BagSource(const std::string& path, const SourceOptions& options) : path_(path) {
    bag_.open(path, rosbag::bagmode::Read);
    const Topics topics = listTopics(bag_);
    topic_ = chooseTopic(path, topics, options.topic);
    const TopicInfo& info = topics.at(topic_);
    type_ = info.type;
    count_ = info.n;
    const std::string info_topic = cameraInfoTopic(topics, topic_);
    try {
      intrinsics_ = readIntrinsics(bag_, info_topic);
    } catch (const std::exception&) {
      intrinsics_.reset();  // an unreadable CameraInfo costs the intrinsics, not the replay
    }
    view_ = std::make_unique<rosbag::View>(bag_, rosbag::TopicQuery(topic_));
    it_ = view_->begin();
    end_ = view_->end();
  }

  std::optional<SourceFrame> next() override {
    if (it_ == end_) return std::nullopt;
    SourceFrame f;
    f.index = index_++;
    ros::Time stamp;
    const auto start = std::chrono::steady_clock::now();
    try {
      const rosbag::MessageInstance& m = *it_;
      stamp = m.getTime();  // the receive time, unless the header has a stamp
      decode(m, &f, &stamp);
    } catch (const std::exception& ex) {  // rosbag, ROS serialisation, bad_alloc
      f.ok = false;
      f.error = std::string("cannot read the message (") + ex.what() + ")";
    }
    // Reading (and decompressing) the message, deserialising it and converting it to grey.
    f.decode_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
    if (!t0_) t0_ = stamp;
    f.t = (stamp - *t0_).toSec();
    f.name = topic_ + " @ " + stampText(stamp);
    try {
      ++it_;
    } catch (const std::exception& ex) {
      throw InputError(path_ + ": cannot go on after " + f.name + " (" + ex.what() + ")");
    }
    if (f.ok) checkSize(f);
    return f;
  }

  std::optional<features::CameraIntrinsics> intrinsics() const override { return intrinsics_; }

  std::string describe() const override {
    return "ROS bag " + path_ + ", topic " + topic_ + " (" + type_ + ", " + std::to_string(count_) +
           " frames" + (intrinsics_ ? ", camera_info" : "") + ")";
  }

 private:
  void decode(const rosbag::MessageInstance& m, SourceFrame* f, ros::Time* stamp) {
    if (type_ == kImage) {
      const sensor_msgs::Image::ConstPtr msg = m.instantiate<sensor_msgs::Image>();
      if (!msg) return noMessage(f);
      if (!msg->header.stamp.isZero()) *stamp = msg->header.stamp;
      f->ok = rawToGrey(RawImageView{msg->width, msg->height, msg->encoding, msg->is_bigendian != 0,
                                     msg->step, msg->data.data(), msg->data.size()},
                        &f->image, &f->error);
    } else {
      const sensor_msgs::CompressedImage::ConstPtr msg =
          m.instantiate<sensor_msgs::CompressedImage>();
      if (!msg) return noMessage(f);
      if (!msg->header.stamp.isZero()) *stamp = msg->header.stamp;
      f->ok = compressedToGrey(msg->format, msg->data.data(), msg->data.size(), &f->image, &f->error);
    }
  }

  void noMessage(SourceFrame* f) const {
    f->ok = false;
    f->error = "the message's definition (md5) is not this build's " + type_;
  }

  /// A sequence is one camera: a frame of another size ends it (the calibration, the ROI
  /// and the features would all be wrong).
  void checkSize(const SourceFrame& f) {
    const unsigned w = f.image.getWidth(), h = f.image.getHeight();
    if (w_ == 0) {
      w_ = w, h_ = h;
    } else if (w != w_ || h != h_) {
      throw InputError(path_ + ": " + f.name + " (frame " + std::to_string(f.index) + ") is " +
                       std::to_string(w) + "x" + std::to_string(h) + ", the first frame " +
                       std::to_string(w_) + "x" + std::to_string(h_) +
                       ": one sequence, one camera");
    }
  }

  std::string path_;
  std::string topic_;
  std::string type_;
  std::uint32_t count_{0};
  std::optional<features::CameraIntrinsics> intrinsics_;
  // Declaration order is destruction order reversed: the iterators, then the view, then
  // the bag they read.
  rosbag::Bag bag_;
  std::unique_ptr<rosbag::View> view_;
  rosbag::View::iterator it_;
  rosbag::View::iterator end_;
  int index_{0};
  std::optional<ros::Time> t0_;
  unsigned w_{0}, h_{0};
};

}  // namespace

std::unique_ptr<FrameSource> openBag(const std::string& path, const SourceOptions& options) {
  try {
    return std::make_unique<BagSource>(path, options);
  } catch (const InputError&) {
    throw;
  } catch (const rosbag::BagUnindexedException&) {
    throw InputError(path +
                     ": the bag has no index (its recording was not closed): "
                     "`rosbag reindex` it first");
  } catch (const std::exception& ex) {  // rosbag::BagException and whatever a bad file causes
    throw InputError(path + ": not a readable ROS 1 bag (truncated, corrupt or another format: " +
                     ex.what() + ")");
  }
}

}  // namespace tcmpc::replay
