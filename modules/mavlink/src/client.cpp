#include "tcmpc/mavlink/client.h"

#include <algorithm>
#include <cmath>

namespace tcmpc::mavlink {

double OffboardClient::now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

OffboardClient::OffboardClient(const SessionSettings& settings, const std::string& url, bool arm,
                               bool dry_run, std::function<void(const std::string&)> on_event)
    : session_(settings, arm, dry_run, now()),
      url_(url),
      dry_run_(dry_run),
      on_event_(std::move(on_event)),
      sysid_(static_cast<uint8_t>(settings.sysid)),
      compid_(static_cast<uint8_t>(settings.compid)) {
  if (!dry_run_)
    socket_.emplace(
        UdpSocket::toPeer(parseUdpUrl(url), static_cast<uint16_t>(settings.local_port)));
}

OffboardClient::~OffboardClient() {
  try {
    stop();
  } catch (...) {
  }
}

void OffboardClient::start() {
  thread_ = std::thread([this] { run(); });
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(m_);
      if (session_.fault() != SessionFault::kNone)
        throw LinkError(url_ + ": " + session_.faultText());
      if (session_.state() != SessionState::kConnecting) return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

std::optional<double> OffboardClient::sendCommand(const Eigen::Vector4d& u) {
  std::lock_guard<std::mutex> lock(m_);
  const double t = now();
  session_.setCommand(u, t);
  return flush(session_.poll(t));
}

std::optional<double> OffboardClient::flush(const Outbox& out) {
  std::array<uint8_t, kMaxFrameLen> buf{};
  const auto put = [&](std::size_t n) {
    if (dry_run_ || !socket_) return;
    ++stats_.datagrams;
    if (!socket_->send(buf.data(), n)) {
      ++stats_.send_errors;
      stats_.last_send_error = socket_->lastError();
    }
  };
  if (out.heartbeat) put(encode(*out.heartbeat, seq_++, sysid_, compid_, buf));
  if (out.command) put(encode(*out.command, seq_++, sysid_, compid_, buf));
  if (!out.setpoint) return std::nullopt;
  put(encode(*out.setpoint, seq_++, sysid_, compid_, buf));
  const double t = now();
  if (keep_)
    sent_.push_back(SentSetpoint{t, out.setpoint->vx, out.setpoint->vy, out.setpoint->vz,
                                 out.setpoint->yaw_rate, out.setpoint->coordinate_frame});
  return t;
}

void OffboardClient::emitEvents() {
  std::vector<std::string> events;
  {
    std::lock_guard<std::mutex> lock(m_);
    events = session_.takeEvents();
  }
  if (on_event_)
    for (const auto& e : events) on_event_(e);
}

void OffboardClient::run() {
  std::array<uint8_t, 2048> buf{};
  while (!quit_.load()) {
    double due;
    bool done;
    {
      std::lock_guard<std::mutex> lock(m_);
      const double t = now();
      flush(session_.poll(t));
      due = session_.nextDue(t);
      done = session_.done();
    }
    emitEvents();
    if (done) break;
    // Wake for what is due, but at least every 20 ms (stop(), quit).
    const int wait_ms = static_cast<int>(std::clamp(std::ceil((due - now()) * 1000.0), 0.0, 20.0));
    if (!socket_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(wait_ms));
      continue;
    }
    // Drain what has arrived, then wait.
    std::size_t n = socket_->receive(buf.data(), buf.size(), wait_ms);
    while (n > 0) {
      const double t = now();
      {
        std::lock_guard<std::mutex> lock(m_);
        for (const Frame& f : parser_.feed(buf.data(), n)) session_.onFrame(f, t);
      }
      n = socket_->receive(buf.data(), buf.size(), 0);
    }
  }
}

std::optional<std::array<double, 2>> OffboardClient::attitudeAt(double t) const {
  std::lock_guard<std::mutex> lock(m_);
  return session_.attitudeTrack().at(t);
}

void OffboardClient::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(m_);
    session_.stop(now());
  }
  // The link thread streams the zero for stop_hold_s and ends when the session is done;
  // quit_ is the backstop.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(m_);
      if (session_.done()) break;
    }
    if (std::chrono::steady_clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  quit_.store(true);
  thread_.join();
  emitEvents();
}

SessionFault OffboardClient::fault() const {
  std::lock_guard<std::mutex> lock(m_);
  return session_.fault();
}

std::string OffboardClient::faultText() const {
  std::lock_guard<std::mutex> lock(m_);
  return session_.faultText();
}

SessionState OffboardClient::state() const {
  std::lock_guard<std::mutex> lock(m_);
  return session_.state();
}

ClientStats OffboardClient::stats() const {
  std::lock_guard<std::mutex> lock(m_);
  ClientStats s = stats_;
  s.session = session_.counters();
  s.parser = parser_.stats();
  return s;
}

std::vector<SentSetpoint> OffboardClient::setpoints() const {
  std::lock_guard<std::mutex> lock(m_);
  return sent_;
}

uint16_t OffboardClient::localPort() const { return socket_ ? socket_->localPort() : 0; }

}  // namespace tcmpc::mavlink
