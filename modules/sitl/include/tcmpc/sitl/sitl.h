// Software in the loop for `tcmpc-ibvs live --device sim://` (docs/live.md):
// a simulated PX4 that listens on UDP, follows the setpoints it receives with the
// project's quadrotor model (sim::Simulator) and reports HEARTBEAT, ATTITUDE and
// LOCAL_POSITION_NED, and a camera that renders from the same vehicle at real time. The
// live front end talks to it through the same socket, session and client as to a real
// autopilot; only the far end of the wire is simulated.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <deque>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "tcmpc/mavlink/mavlink.h"
#include "tcmpc/mavlink/session.h"
#include "tcmpc/mavlink/udp.h"
#include "tcmpc/replay/source.h"
#include "tcmpc/sim/simulator.h"

namespace tcmpc::sitl {

/// How the simulated autopilot behaves: `sim://` or `sim://?key=value&...` with keys
///   silent_after=S     stop sending anything S s after start (a dead link)
///   reject_offboard=1  refuse DO_SET_MODE OFFBOARD (COMMAND_ACK denied)
///   garbage=1          junk bytes before every datagram, every 10th frame corrupted
///   pilot_offboard=S   the "pilot" switches to OFFBOARD S s after the first setpoint
///   camera_stall=A,B   the camera delivers no frame from A to B s after start
///   camera_delay=A,B   each frame is delivered a delay after its capture, drawn uniformly
///                      from [A, B] ms per frame (seeded by sim.seed; fixed when A = B or
///                      given one value A), 0 <= A <= B <= 1000
struct Behaviour {
  double silent_after_s{std::numeric_limits<double>::infinity()};
  bool reject_offboard{false};
  bool garbage{false};
  double pilot_offboard_s{std::numeric_limits<double>::infinity()};
  double stall_from_s{std::numeric_limits<double>::infinity()};
  double stall_to_s{std::numeric_limits<double>::infinity()};
  double delay_min_s{0.0};  // camera_delay, converted to s
  double delay_max_s{0.0};
  /// Where the autopilot's log of what it received goes ("": autopilot.csv in --out), for
  /// runs whose --out cannot take it (a full disk).
  std::string autopilot_log{};
};

/// True for "sim://..." device names (inline: the command line asks before the engine loads).
inline bool isSimDevice(const std::string& device) { return device.rfind("sim://", 0) == 0; }
/// @throws std::invalid_argument (usage, exit 2) naming the key or value that is wrong.
Behaviour parseSimDevice(const std::string& device);

/// What PX4's receiver (mavlink_receiver.cpp, SET_POSITION_TARGET_LOCAL_NED) makes of a
/// velocity + yaw-rate setpoint at the vehicle's attitude: frame 1 (LOCAL_NED) is a NED
/// velocity as it stands; frame 8 (BODY_NED) is rotated by the full attitude, R(q) v with
/// R = Rz(yaw) Ry(pitch) Rx(roll). Returns (v_north, v_east, v_down m/s, yaw rate rad/s),
/// or nullopt for what PX4 would not fly as a velocity (other frames; a type_mask that is
/// not velocity + yaw rate).
std::optional<Eigen::Vector4d> px4VelocitySetpoint(const mavlink::SetPositionTargetLocalNed& sp,
                                                   const mavlink::Euler& attitude);

/// The simulated vehicle and its camera, shared by the autopilot and camera threads.
/// Time is the steady clock (s); the simulation starts at t0.
class SimWorld {
 public:
  SimWorld(sim::Simulator simulator, double t0);
  /// The velocity loop follows u (yaw frame vx, vy, vz m/s, yaw rate rad/s) from t on.
  void command(const Eigen::Vector4d& u, double t);
  /// The velocity loop follows the NED velocity v (m/s) and the yaw rate (rad/s) from t on,
  /// as PX4's does with an offboard setpoint: the yaw frame is re-taken every few ms.
  void commandNed(const Eigen::Vector4d& v_ned_yaw_rate, double t);
  /// The camera frame at t (the physics advanced to t first).
  sim::SimFrame capture(double t);
  /// The vehicle at t (advanced to t): truth of the last capture's kind.
  sim::Truth truth(double t);
  double t0() const { return t0_; }

 private:
  void advance(double t);  // mutex held
  std::mutex m_;
  sim::Simulator sim_;
  double t0_;
  double t_{0.0};  // simulated time reached, s since t0
  Eigen::Vector4d u_{Eigen::Vector4d::Zero()};
  bool ned_{false};  // u_ is (v_ned, yaw rate), not a yaw-frame command
  sim::Truth last_truth_{};
};

/// A setpoint the simulated autopilot received.
struct ReceivedSetpoint {
  double t{0.0};  // steady clock, s
  mavlink::SetPositionTargetLocalNed sp{};
  bool followed{false};  // in OFFBOARD and armed: it became the vehicle's command
  mavlink::Euler attitude{};  // the vehicle's when it arrived, rad
  std::optional<Eigen::Vector4d> flown;  // px4VelocitySetpoint(): NED m/s, rad/s
};

/// A PX4 stand-in on UDP: binds `listen`, answers whoever speaks to it.
/// Modes: starts in POSCTL, armed (hovering at the scenario's start). OFFBOARD only on
/// DO_SET_MODE while setpoints are streaming (within 0.5 s), or when the "pilot" switches;
/// in OFFBOARD and armed the latest setpoint (frame 1 or 8, mask 0x05C7, read as PX4's
/// receiver does: px4VelocitySetpoint()) flies the vehicle;
/// without one for 1 s (PX4 COM_OF_LOSS_T) it falls back to POSCTL and holds.
class FakeAutopilot {
 public:
  /// @param world may be null (protocol only: nothing flies).
  /// @throws mavlink::LinkError when the address cannot be bound.
  FakeAutopilot(SimWorld* world, const mavlink::UdpEndpoint& listen, const Behaviour& b,
                uint64_t seed = 1);
  ~FakeAutopilot();
  FakeAutopilot(const FakeAutopilot&) = delete;
  FakeAutopilot& operator=(const FakeAutopilot&) = delete;

  void start();
  void stop();
  uint16_t port() const { return port_; }

  std::vector<ReceivedSetpoint> setpoints() const;
  std::vector<mavlink::CommandLong> commands() const;  // in arrival order
  std::vector<double> heartbeatTimes() const;          // the peer's HEARTBEATs, steady s
  std::vector<double> commandTimes() const;
  bool offboard() const;
  mavlink::ParserStats parserStats() const;

 private:
  void run();
  template <class Msg>
  void sendMsg(const Msg& m);
  void handle(const mavlink::Frame& f, double t);

  SimWorld* world_;
  Behaviour b_;
  mavlink::UdpSocket socket_;
  uint16_t port_{0};
  std::thread thread_;
  std::atomic<bool> quit_{false};
  mutable std::mutex m_;
  mavlink::Parser parser_;
  std::mt19937_64 rng_;
  double t_start_{0.0};
  double boot_offset_s_{12.345};  // the autopilot booted this long before we started
  uint8_t seq_{0};
  uint64_t frames_out_{0};
  bool heard_{false};
  double next_hb_{0.0};
  uint32_t custom_mode_{3u << 16};
  bool armed_{true};
  double last_setpoint_t_{-1e300};
  double first_setpoint_t_{-1.0};
  Eigen::Vector4d u_{Eigen::Vector4d::Zero()};
  std::vector<ReceivedSetpoint> setpoints_;
  std::vector<mavlink::CommandLong> commands_;
  std::vector<double> command_times_;
  std::vector<double> heartbeats_;
};

/// The simulated camera: one rendered frame per period at real time, from the world.
/// next() renders, so it must run on the thread that built the world's simulator (its
/// OpenGL context is that thread's). During a camera_stall it returns, once a period, a
/// frame that is not ok ("no frame ..."), as a V4L2 source does on its timeout.
/// With camera_delay each frame is rendered at its capture time t and delivered at
/// t + delay, stamped t (as a V4L2 driver stamps the capture); frames are delivered in
/// capture order (a driver's queue), so one behind a slower frame waits for it.
class SimCamera : public replay::FrameSource {
 public:
  SimCamera(SimWorld& world, double period_s, const Behaviour& b, int width, int height,
            uint64_t seed = 1);
  std::optional<replay::SourceFrame> next() override;
  std::string describe() const override;

 private:
  struct InFlight {
    double deliver_s;
    replay::SourceFrame frame;
  };
  /// The frame captured at `due` (rendered now), or the stall's timeout frame.
  replay::SourceFrame captureAt(double due);
  double drawDelay();

  SimWorld& world_;
  double period_;
  Behaviour b_;
  int width_, height_;
  int index_{0};
  double next_t_;
  std::mt19937_64 rng_;
  std::deque<InFlight> in_flight_;  // captured, not yet delivered (camera_delay)
};

}  // namespace tcmpc::sitl
