// The offboard link at work (docs/live.md): an OffboardSession on the steady clock, a
// UDP socket to the autopilot and one thread that sends what the session says when it is
// due (HEARTBEAT 1 Hz, setpoints at the fixed rate) and feeds it every datagram heard.
// The camera loop calls sendCommand() with each frame's command, which goes out at once.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tcmpc/mavlink/session.h"
#include "tcmpc/mavlink/udp.h"

namespace tcmpc::mavlink {

/// A setpoint as it left (for logs and tests).
struct SentSetpoint {
  double t{0.0};  // steady clock, s
  float vx{0}, vy{0}, vz{0}, yaw_rate{0};  // on the wire (px4.setpoint_frame)
  uint8_t coordinate_frame{0};             // MAV_FRAME: 1 LOCAL_NED, 8 BODY_NED
};

struct ClientStats {
  SessionCounters session{};
  ParserStats parser{};
  uint64_t send_errors{0};
  uint64_t datagrams{0};
  std::string last_send_error;
};

class OffboardClient {
 public:
  /// Seconds on std::chrono::steady_clock (CLOCK_MONOTONIC): the clock of capture times.
  static double now();

  /// @param url "udp://HOST:PORT" of the autopilot; empty with dry_run (nothing is sent).
  /// @param on_event the session's news, one line each (called on the link thread).
  /// @throws std::invalid_argument for a bad URL, LinkError when no socket can be made.
  OffboardClient(const SessionSettings& settings, const std::string& url, bool arm, bool dry_run,
                 std::function<void(const std::string&)> on_event = {});
  ~OffboardClient();  // stop(), then joins the thread
  OffboardClient(const OffboardClient&) = delete;
  OffboardClient& operator=(const OffboardClient&) = delete;

  /// Starts the link thread and waits until the autopilot is heard (or dry run).
  /// @throws LinkError (exit 4) when it is not heard within px4.connect_timeout_s.
  void start();
  /// Hands over this frame's command and sends it at once. @return the time the datagram
  /// left (steady clock, s; in a dry run, when it would have), or nullopt when the session
  /// no longer streams.
  std::optional<double> sendCommand(const Eigen::Vector4d& u);
  /// Roll and pitch at a capture time (steady clock, s) from ATTITUDE; nullopt if unknown.
  std::optional<std::array<double, 2>> attitudeAt(double t) const;
  /// Zero velocity for px4.stop_hold_s (unless the link failed), then ends the thread.
  void stop();

  /// The session's fault (kNone while healthy) and its sentence.
  SessionFault fault() const;
  std::string faultText() const;
  SessionState state() const;
  ClientStats stats() const;
  /// Every setpoint that left, in order (kept when keep_setpoints is set before start()).
  std::vector<SentSetpoint> setpoints() const;
  void keepSetpoints(bool on) { keep_ = on; }
  /// The UDP port we send from (0 before start / in a dry run).
  uint16_t localPort() const;

 private:
  void run();
  /// Sends the outbox; mutex held. Returns the time the setpoint (if any) left.
  std::optional<double> flush(const Outbox& out);
  void emitEvents();

  OffboardSession session_;
  std::optional<UdpSocket> socket_;
  std::string url_;
  bool dry_run_;
  std::function<void(const std::string&)> on_event_;
  mutable std::mutex m_;
  Parser parser_;
  std::thread thread_;
  std::atomic<bool> quit_{false};
  uint8_t seq_{0};
  uint8_t sysid_, compid_;
  ClientStats stats_{};
  bool keep_{false};
  std::vector<SentSetpoint> sent_;
};

}  // namespace tcmpc::mavlink
