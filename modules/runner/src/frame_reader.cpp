#include "tcmpc/runner/frame_reader.h"

#include <chrono>
#include <iostream>
#include <utility>

namespace tcmpc::runner {

FrameReader::FrameReader(replay::FrameSource& source, Policy policy, bool threaded,
                         std::size_t depth)
    : source_(source), policy_(policy), threaded_(threaded), depth_(depth < 1 ? 1 : depth) {
  if (threaded_) thread_ = std::thread([this] { run(); });
}

FrameReader::~FrameReader() {
  {
    std::lock_guard<std::mutex> lock(m_);
    quit_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

ReadFrame FrameReader::classify(replay::SourceFrame f) {
  ReadFrame r;
  r.status = f.ok ? ReadStatus::kOk : f.timeout ? ReadStatus::kTimeout : ReadStatus::kCorrupt;
  r.frame = std::move(f);
  return r;
}

ReadFrame FrameReader::next(double timeout_s) {
  if (!threaded_) {
    if (done_) return {};
    std::optional<replay::SourceFrame> f = source_.next();  // throws through
    if (!f) {
      done_ = true;
      return {};
    }
    return classify(std::move(*f));
  }
  std::unique_lock<std::mutex> lock(m_);
  const auto ready = [this] { return !queue_.empty() || done_; };
  if (timeout_s == std::numeric_limits<double>::infinity()) {
    cv_.wait(lock, ready);
  } else if (!cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), ready)) {
    ReadFrame r;
    r.status = ReadStatus::kTimeout;
    return r;
  }
  if (queue_.empty()) {  // done: the fault once, then the plain end
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
    return {};
  }
  replay::SourceFrame f = std::move(queue_.front());
  queue_.pop_front();
  cv_.notify_all();
  return classify(std::move(f));
}

int FrameReader::dropped() const {
  std::lock_guard<std::mutex> lock(m_);
  return dropped_;
}

void FrameReader::run() {
  try {
    for (;;) {
      if (policy_ == Policy::kQueue) {
        std::unique_lock<std::mutex> lock(m_);
        cv_.wait(lock, [this] { return queue_.size() < depth_ || quit_; });
        if (quit_) break;
      } else {
        std::lock_guard<std::mutex> lock(m_);
        if (quit_) break;
      }
      std::optional<replay::SourceFrame> f = source_.next();
      std::lock_guard<std::mutex> lock(m_);
      if (!f) break;
      if (policy_ == Policy::kNewest && !queue_.empty()) {
        const replay::SourceFrame& old = queue_.front();
        dropped_ += old.ok;
        f->dropped_before += old.dropped_before;  // the driver's gaps stay counted
        if (!old.ok && !old.timeout && !old.error.empty())  // said, though replaced
          std::cerr << "warning: " << old.name << ": skipped (" << old.error << ")\n";
        queue_.clear();
      }
      queue_.push_back(std::move(*f));
      cv_.notify_all();
    }
  } catch (...) {
    std::lock_guard<std::mutex> lock(m_);
    error_ = std::current_exception();
  }
  std::lock_guard<std::mutex> lock(m_);
  done_ = true;
  cv_.notify_all();
}

}  // namespace tcmpc::runner
