// ROS 2 bag storage (internal to the replay module): the messages of one topic, in the
// order they were recorded, from an MCAP file or a rosbag2 sqlite3 (.db3) file. The
// messages stay CDR-encoded; ros2_source.cpp decodes them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tcmpc::replay {

struct Ros2Topic {
  std::string name;        // "/cam/image_raw"
  std::string type;        // "sensor_msgs/msg/Image"
  std::string encoding;    // "cdr"
  std::uint64_t count{0};  // messages
};

/// One message, its bytes valid until the next call to next() or select().
struct Ros2Message {
  const std::uint8_t* data{nullptr};
  std::size_t size{0};
  std::uint64_t log_time_ns{0};  // when the recorder received it
};

class Ros2Storage {
 public:
  enum class Next { kMessage, kEnd, kCut };
  virtual ~Ros2Storage() = default;
  /// Every topic with its type and count, sorted by name.
  virtual const std::vector<Ros2Topic>& topics() const = 0;
  /// Starts (again) at the first message of `topic`.
  virtual void select(const std::string& topic) = 0;
  /// The next message of the selected topic: kMessage (*m set), kEnd, or kCut when the
  /// file ends (or is damaged) before its end; *why says where, and the reading stops.
  virtual Next next(Ros2Message* m, std::string* why) = 0;
  /// "MCAP, zstd chunks, indexed" (for describe()).
  virtual std::string describe() const = 0;
};

/// An MCAP file (the published specification, major version 0): chunks uncompressed, zstd
/// or lz4; its summary (channels, statistics, chunk indexes) when it has one, a linear
/// scan of the data section when it has not (an unfinished recording, or none written).
/// @throws InputError naming the path when it is not MCAP or cannot be read at all.
std::unique_ptr<Ros2Storage> openMcap(const std::string& path);

/// A rosbag2 sqlite3 file (topics and messages tables).
/// @throws InputError naming the path when it is not such a database.
std::unique_ptr<Ros2Storage> openDb3(const std::string& path);

}  // namespace tcmpc::replay
