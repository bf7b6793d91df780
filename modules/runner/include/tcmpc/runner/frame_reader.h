// The one reader between a frame source and the frame loop: a thread that reads ahead
// under one of two policies (every frame in order for a recording, only the newest for a
// camera), one error channel, a dropped-frame count and a status on every frame.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>

#include "tcmpc/replay/source.h"

namespace tcmpc::runner {

/// What a read gave.
enum class ReadStatus {
  kOk,       ///< a decoded image
  kCorrupt,  ///< a frame that could not be decoded (frame.error says why): skip it
  kTimeout,  ///< no frame within the wait (a camera between frames, or stalled)
  kEnd,      ///< the sequence is over
};

struct ReadFrame {
  ReadStatus status{ReadStatus::kEnd};
  replay::SourceFrame frame{};  // kOk and kCorrupt (and kTimeout from a source that says so)
};

class FrameReader {
 public:
  enum class Policy {
    kQueue,   ///< a recording: read up to `depth` frames ahead, deliver every one in order
    kNewest,  ///< a camera: keep only the newest frame; one replaced unread is dropped
  };

  /// @param threaded false: next() reads the source on the caller's thread (a source that
  ///   must stay on the thread that made it: the simulated camera's OpenGL context).
  /// @param depth frames read ahead (kQueue), >= 1.
  FrameReader(replay::FrameSource& source, Policy policy, bool threaded = true,
              std::size_t depth = 4);
  /// Stops the thread; it returns within one read of the source (a camera's read returns
  /// within its own timeout).
  ~FrameReader();
  FrameReader(const FrameReader&) = delete;
  FrameReader& operator=(const FrameReader&) = delete;

  /// The next frame, waiting at most timeout_s for one (kTimeout after that).
  /// @throws what the source threw (e.g. replay::InputError), once the frames read before
  ///   the fault have been delivered; later calls return kEnd.
  ReadFrame next(double timeout_s = std::numeric_limits<double>::infinity());

  /// Frames the kNewest policy replaced before they were read (ok frames only).
  int dropped() const;

 private:
  void run();
  static ReadFrame classify(replay::SourceFrame f);

  replay::FrameSource& source_;
  const Policy policy_;
  const bool threaded_;
  const std::size_t depth_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::deque<replay::SourceFrame> queue_;
  bool done_{false};  // the source ended (or threw)
  bool quit_{false};
  std::exception_ptr error_;
  int dropped_{0};
  std::thread thread_;  // last: starts once every member above exists
};

}  // namespace tcmpc::runner
