// The PX4 offboard session (docs/live.md, MAVLink common.xml): what to send
// and when, as a pure state machine on an injected clock. The client (client.h) owns the
// socket and the thread; this class only decides, so every timing rule is testable with a
// hand-driven clock.
//
//   connecting --first autopilot HEARTBEAT--> streaming --(with --arm, after
//   offboard_after_s of setpoints) DO_SET_MODE--> requesting OFFBOARD --HEARTBEAT says
//   OFFBOARD--> arming --HEARTBEAT armed--> offboard
//   any --stop()--> stopping (zero velocity for stop_hold_s) --> stopped
//   any --autopilot silent > link_timeout_s (silent())--> failed (nothing more is sent)
//   requesting/arming --COMMAND_ACK refused, or no answer--> stopping --> failed
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"
#include "tcmpc/mavlink/mavlink.h"

namespace tcmpc::mavlink {

/// PX4 and MAVLink constants the session uses (MAVLink common.xml).
namespace px4 {
constexpr uint16_t kCmdDoSetMode = 176;             ///< MAV_CMD_DO_SET_MODE
constexpr uint16_t kCmdArmDisarm = 400;             ///< MAV_CMD_COMPONENT_ARM_DISARM
constexpr float kModeFlagCustom = 1.0f;             ///< DO_SET_MODE param1: custom mode enabled
constexpr float kMainModeOffboard = 6.0f;           ///< DO_SET_MODE param2: PX4 main mode OFFBOARD
constexpr uint32_t kCustomModeOffboard = 6u << 16;  ///< HEARTBEAT custom_mode of OFFBOARD
constexpr uint8_t kBaseModeArmed = 0x80;            ///< MAV_MODE_FLAG_SAFETY_ARMED
constexpr uint8_t kFrameLocalNed = 1;               ///< MAV_FRAME_LOCAL_NED
constexpr uint8_t kFrameBodyNed = 8;                ///< MAV_FRAME_BODY_NED
constexpr uint16_t kMaskVelocityYawRate = 0x05C7;   ///< use vx, vy, vz and yaw_rate only
constexpr uint8_t kAutopilotInvalid = 8;            ///< MAV_AUTOPILOT_INVALID (not a flight stack)
constexpr uint8_t kAutopilotPx4 = 12;               ///< MAV_AUTOPILOT_PX4
constexpr uint8_t kTypeQuadrotor = 2;               ///< MAV_TYPE_QUADROTOR
constexpr uint8_t kTypeGcs = 6;                     ///< MAV_TYPE_GCS
constexpr uint8_t kTypeOnboardController = 18;      ///< MAV_TYPE_ONBOARD_CONTROLLER
constexpr uint8_t kStateActive = 4;                 ///< MAV_STATE_ACTIVE
constexpr uint8_t kResultAccepted = 0;              ///< MAV_RESULT_ACCEPTED
constexpr uint8_t kResultInProgress = 5;            ///< MAV_RESULT_IN_PROGRESS

/// PX4's name of a HEARTBEAT custom_mode ("OFFBOARD", "POSCTL", "AUTO.LAND", ...), or
/// "mode 0x...." when it is not one of PX4's.
std::string modeName(uint32_t custom_mode);
/// MAV_RESULT as text ("accepted", "temporarily rejected", "denied", ...).
std::string resultName(uint8_t result);
}  // namespace px4

/// Which MAVLink frame the velocity setpoints are written in (docs/px4.md). PX4's receiver
/// reads frame 1 (LOCAL_NED) as a NED velocity and rotates frame 8 (BODY_NED) by the full
/// attitude, v_ned = R(q) v; the controller plans in the yaw-only frame, so both settings
/// pre-rotate the command to make the NED velocity PX4 flies equal Rz(yaw) u.
enum class SetpointFrame {
  kLocalNed,  ///< frame 1: u rotated into NED by the yaw of ATTITUDE at the send time
  kBodyNed,   ///< frame 8: roll and pitch taken out, (Ry(pitch) Rx(roll))^T u
};
}  // namespace tcmpc::mavlink

namespace tcmpc::common {
template <>
struct EnumTable<mavlink::SetpointFrame> {
  using F = mavlink::SetpointFrame;
  static constexpr std::array<EnumEntry<F>, 2> entries{
      {{F::kLocalNed, "local_ned"}, {F::kBodyNed, "body_ned"}}};
};
}  // namespace tcmpc::common

namespace tcmpc::mavlink {

/// The vehicle's attitude (rad, Z-Y-X Euler: yaw, pitch, roll; NED/FRD).
struct Euler {
  double roll{0.0}, pitch{0.0}, yaw{0.0};
};

/// The velocity written on the wire for the yaw-frame command v (forward, right, down;
/// m/s) so that PX4's receiver turns it into the NED velocity Rz(yaw) v.
/// kLocalNed: Rz(yaw) v; kBodyNed: Rx(roll)^T Ry(pitch)^T v (R(q) of it is Rz(yaw) v).
Eigen::Vector3d wireVelocity(SetpointFrame frame, const Eigen::Vector3d& v, const Euler& att);

/// Config section `px4`: the offboard link's timing and identity.
struct SessionSettings {
  SetpointFrame setpoint_frame{SetpointFrame::kLocalNed};  // local_ned | body_ned
  double setpoint_rate_hz{30.0};  // setpoints per second from the timer, [20, 250] Hz
  double offboard_after_s{1.0};   // --arm: setpoints streamed before OFFBOARD is asked, s
  double link_timeout_s{1.0};     // autopilot silence that ends the run, s (see silent())
  double connect_timeout_s{5.0};  // wait for the autopilot's first HEARTBEAT, s
  double stale_command_s{0.5};    // no new command for this long: zero velocity, s
  double stop_hold_s{0.5};        // zero velocity streamed on stop, s
  double command_retry_s{1.0};    // COMMAND_LONG resent when unanswered after this, s
  int command_attempts{3};        // COMMAND_LONG sends before giving up
  int sysid{255};                 // our system id
  int compid{190};                // our component id
  int local_port{0};              // UDP port we send from and listen on (0: any free one)

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"setpoint_frame", "", Rule::any()}, s.setpoint_frame);
    v({"setpoint_rate_hz", "Hz", Rule::range(20, 250)}, s.setpoint_rate_hz);
    v({"offboard_after_s", "s", Rule::range(1, 10)}, s.offboard_after_s);
    v({"link_timeout_s", "s", Rule::range(0.2, 10)}, s.link_timeout_s);
    v({"connect_timeout_s", "s", Rule::range(0.5, 120)}, s.connect_timeout_s);
    v({"stale_command_s", "s", Rule::range(0.05, 5)}, s.stale_command_s);
    v({"stop_hold_s", "s", Rule::range(0, 5)}, s.stop_hold_s);
    v({"command_retry_s", "s", Rule::range(0.1, 10)}, s.command_retry_s);
    v({"command_attempts", "", Rule::range(1, 20)}, s.command_attempts);
    v({"sysid", "", Rule::range(1, 255)}, s.sysid);
    v({"compid", "", Rule::range(0, 255)}, s.compid);
    v({"local_port", "", Rule::range(0, 65535)}, s.local_port);
  }
};

enum class SessionState {
  kConnecting,          ///< waiting for the autopilot's first HEARTBEAT (our own go out)
  kStreaming,           ///< setpoints at the fixed rate; the pilot may switch to OFFBOARD
  kRequestingOffboard,  ///< --arm: DO_SET_MODE sent, waiting for HEARTBEAT to say OFFBOARD
  kArming,              ///< --arm: OFFBOARD confirmed, ARM sent, waiting for armed
  kOffboard,            ///< OFFBOARD confirmed (and armed): our setpoints fly the vehicle
  kStopping,            ///< zero velocity until stop_hold_s after stop()
  kStopped,             ///< done; nothing more is sent
};

enum class SessionFault {
  kNone,
  kNoAutopilot,      ///< no HEARTBEAT within connect_timeout_s
  kAutopilotSilent,  ///< HEARTBEAT stopped for more than link_timeout_s
  kModeRejected,     ///< COMMAND_ACK refused DO_SET_MODE (OFFBOARD)
  kArmRejected,      ///< COMMAND_ACK refused arming
  kNoAnswer,         ///< a command stayed unanswered after command_attempts sends
};

/// The vehicle's attitude at a local time (a camera frame's capture, a setpoint's send),
/// from the autopilot's ATTITUDE stream. The autopilot stamps its
/// messages with its boot clock; the offset to the local clock is the smallest
/// (receive time - stamp) seen, the sample that crossed the link fastest.
class AttitudeTrack {
 public:
  /// @param max_gap_s a capture time further than this from the nearest sample has no
  ///   attitude (the stream stopped), s.
  explicit AttitudeTrack(double max_gap_s = 0.1) : max_gap_s_(max_gap_s) {}
  void add(const Attitude& a, double t_receive);
  /// Roll and pitch (rad) at local time t, linearly interpolated; nullopt without samples
  /// around t.
  std::optional<std::array<double, 2>> at(double t) const;
  /// Roll, pitch and yaw (rad) at local time t: interpolated between samples (yaw the short
  /// way round), after the newest one yaw advanced by its yaw rate; nullopt as at().
  std::optional<Euler> attitude(double t) const { return attitude(t, max_gap_s_); }
  /// The same with another limit on the distance to the nearest sample, s.
  std::optional<Euler> attitude(double t, double max_gap_s) const;
  std::size_t size() const { return n_; }

 private:
  static constexpr std::size_t kCapacity = 256;  // ~2.5 s at PX4's 100 Hz ATTITUDE
  struct Sample {
    double t_ap;  // autopilot clock, s
    double roll, pitch, yaw, yawspeed;
  };
  std::array<Sample, kCapacity> ring_{};
  std::size_t next_{0}, n_{0};
  double offset_{0.0};  // local = autopilot + offset
  bool have_offset_{false};
  double max_gap_s_;
};

/// What poll() says to send now (each at most once per call).
struct Outbox {
  std::optional<Heartbeat> heartbeat;
  std::optional<SetPositionTargetLocalNed> setpoint;
  std::optional<CommandLong> command;
  bool empty() const { return !heartbeat && !setpoint && !command; }
};

/// The autopilot as heard.
struct AutopilotStatus {
  bool heard{false};
  uint8_t sysid{1}, compid{1};  // whom the setpoints target (1/1 until heard)
  uint8_t autopilot{0}, type{0};
  uint32_t custom_mode{0};
  bool armed{false};
  double last_heartbeat_t{0.0};  // s, session clock
  double last_message_t{0.0};    // any message of the autopilot's system, s
  uint64_t heartbeats{0};
};

struct SessionCounters {
  uint64_t heartbeats_sent{0};
  uint64_t setpoints_sent{0};
  uint64_t zero_setpoints_stale{0};  // zero velocity sent because the command went stale
  uint64_t zero_setpoints_no_attitude{0};  // zero: no ATTITUDE to rotate the command by
  uint64_t commands_sent{0};
  uint64_t heartbeats_offboard{0};  // the autopilot's HEARTBEATs that said OFFBOARD
};

class OffboardSession {
 public:
  /// @param arm request OFFBOARD and arm (--arm); false: the pilot switches modes.
  /// @param dry_run no autopilot is expected (--dry-run): streaming starts at once, the
  ///   link timeouts and the arming sequence are off; the outbox is still produced.
  /// @param t0 session clock at start, s.
  OffboardSession(const SessionSettings& settings, bool arm, bool dry_run, double t0);

  /// A frame from the link (any system): HEARTBEAT and COMMAND_ACK of the autopilot.
  void onFrame(const Frame& f, double t);
  /// The latest velocity command (yaw frame: forward, right, down m/s, yaw rate rad/s), as
  /// limited; each setpoint carries it rotated for px4.setpoint_frame (wireVelocity()).
  /// The next poll() sends it at once, then repeats it at the fixed rate.
  void setCommand(const Eigen::Vector4d& u, double t);
  /// Everything due at t. Advances the state (timeouts, retries, the arming sequence).
  Outbox poll(double t);
  /// The earliest time after t at which poll() has something to do, s.
  double nextDue(double t) const;
  /// Zero velocity for stop_hold_s, then kStopped (immediately when already failed).
  void stop(double t);

  SessionState state() const { return state_; }
  SessionFault fault() const { return fault_; }
  /// One sentence for the operator when fault() is set.
  const std::string& faultText() const { return fault_text_; }
  bool done() const { return state_ == SessionState::kStopped; }
  /// True while setpoints go out (connecting, failed and stopped send none).
  bool streaming() const;
  /// True when the command being sent is zero because no new one came for stale_command_s.
  bool stale() const { return stale_; }
  const AutopilotStatus& autopilot() const { return ap_; }
  /// The autopilot's ATTITUDE stream as heard (fed by onFrame()).
  const AttitudeTrack& attitudeTrack() const { return attitude_; }
  const SessionCounters& counters() const { return counters_; }
  /// The operator's news since the last call, one line each ("OFFBOARD confirmed", ...).
  std::vector<std::string> takeEvents();

 private:
  void enter(SessionState s, double t);
  /// The autopilot is silent: nothing heard for link_timeout_s and no HEARTBEAT for
  /// link_timeout_s plus half a heartbeat period.
  bool silent(double t) const;
  void fail(SessionFault f, const std::string& text, bool hold_zero, double t);
  // onFrame's two messages that move the state machine.
  void onHeartbeat(const Frame& f, const Heartbeat& hb, double t);
  void onCommandAck(const Frame& f, const CommandAck& ack, double t);
  // poll()'s steps: the link's faults (true: failed now), and --arm's requests.
  bool linkFailed(double t);
  void requestOffboardAndArm(double t, Outbox* out);
  void sendCommand(uint16_t command, float p1, float p2, double t, Outbox* out);
  SetPositionTargetLocalNed setpoint(double t);
  uint32_t bootMs(double t) const;

  SessionSettings settings_;
  bool arm_;
  bool dry_run_;
  double t0_;
  SessionState state_{SessionState::kConnecting};
  SessionFault fault_{SessionFault::kNone};
  std::string fault_text_;
  AutopilotStatus ap_{};
  AttitudeTrack attitude_{};
  bool no_attitude_announced_{false};
  SessionCounters counters_{};
  Eigen::Vector4d u_{Eigen::Vector4d::Zero()};
  double u_t_{-1e300};  // when u_ was set
  bool fresh_{false};
  bool stale_{false};
  bool stall_announced_{false};
  double next_heartbeat_{0.0};
  double next_setpoint_{0.0};
  double stream_start_{0.0};
  double stop_until_{0.0};
  bool pilot_took_over_{false};
  // The command awaiting an answer (DO_SET_MODE or ARM), its sends and next resend time.
  uint16_t pending_cmd_{0};
  int attempts_{0};
  double retry_at_{0.0};
  bool failed_after_stop_{false};  // the stop was forced by a fault
  std::vector<std::string> events_;
};

}  // namespace tcmpc::mavlink

namespace tcmpc::common {
template <>
struct EnumTable<mavlink::SessionState> {
  using S = mavlink::SessionState;
  static constexpr std::array<EnumEntry<S>, 7> entries{
      {{S::kConnecting, "connecting"},
       {S::kStreaming, "streaming"},
       {S::kRequestingOffboard, "requesting OFFBOARD"},
       {S::kArming, "arming"},
       {S::kOffboard, "offboard"},
       {S::kStopping, "stopping"},
       {S::kStopped, "stopped"}}};
};
}  // namespace tcmpc::common
