#include "tcmpc/mavlink/session.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace tcmpc::mavlink {

namespace px4 {

std::string modeName(uint32_t custom_mode) {
  const uint32_t main = (custom_mode >> 16) & 0xFF;
  const uint32_t sub = (custom_mode >> 24) & 0xFF;
  switch (main) {
    case 1:
      return "MANUAL";
    case 2:
      return "ALTCTL";
    case 3:
      return "POSCTL";
    case 4: {
      static const char* const kAuto[] = {
          "AUTO",     "AUTO.READY", "AUTO.TAKEOFF",  "AUTO.LOITER", "AUTO.MISSION",
          "AUTO.RTL", "AUTO.LAND",  "AUTO.RESERVED", "AUTO.FOLLOW", "AUTO.PRECLAND"};
      return sub < sizeof kAuto / sizeof kAuto[0] ? kAuto[sub] : "AUTO";
    }
    case 5:
      return "ACRO";
    case 6:
      return "OFFBOARD";
    case 7:
      return "STABILIZED";
    default: {
      char buf[32];
      std::snprintf(buf, sizeof buf, "mode 0x%08x", custom_mode);
      return buf;
    }
  }
}

std::string resultName(uint8_t result) {
  switch (result) {
    case 0:
      return "accepted";
    case 1:
      return "temporarily rejected";
    case 2:
      return "denied";
    case 3:
      return "unsupported";
    case 4:
      return "failed";
    case 5:
      return "in progress";
    case 6:
      return "cancelled";
    default:
      return "result " + std::to_string(result);
  }
}

}  // namespace px4

Eigen::Vector3d wireVelocity(SetpointFrame frame, const Eigen::Vector3d& v, const Euler& att) {
  if (frame == SetpointFrame::kLocalNed) {
    const double c = std::cos(att.yaw), s = std::sin(att.yaw);
    return {c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z()};
  }
  // PX4: v_ned = Rz(yaw) Ry(pitch) Rx(roll) v_wire; wanted v_ned = Rz(yaw) v.
  const double cp = std::cos(att.pitch), sp = std::sin(att.pitch);
  const double cr = std::cos(att.roll), sr = std::sin(att.roll);
  // Ry(pitch)^T v
  const Eigen::Vector3d w(cp * v.x() - sp * v.z(), v.y(), sp * v.x() + cp * v.z());
  // Rx(roll)^T w
  return {w.x(), cr * w.y() + sr * w.z(), -sr * w.y() + cr * w.z()};
}

namespace {
constexpr double kHeartbeatPeriod = 1.0;  // s: MAVLink's 1 Hz
bool isOffboard(uint32_t custom_mode) { return ((custom_mode >> 16) & 0xFF) == 6; }
}  // namespace

OffboardSession::OffboardSession(const SessionSettings& settings, bool arm, bool dry_run, double t0)
    : settings_(settings), arm_(arm), dry_run_(dry_run), t0_(t0) {
  next_heartbeat_ = t0;
  if (dry_run_) {
    events_.push_back("dry run: nothing is sent; setpoints are computed and logged");
    enter(SessionState::kStreaming, t0);
  }
}

void OffboardSession::enter(SessionState s, double t) {
  state_ = s;
  if (s == SessionState::kStreaming && stream_start_ == 0.0) {
    stream_start_ = t;
    next_setpoint_ = t;
  }
}

bool OffboardSession::streaming() const {
  return state_ != SessionState::kConnecting && state_ != SessionState::kStopped;
}

uint32_t OffboardSession::bootMs(double t) const {
  return static_cast<uint32_t>(std::max(0.0, std::floor((t - t0_) * 1000.0)));
}

void OffboardSession::fail(SessionFault f, const std::string& text, bool hold_zero, double t) {
  if (fault_ != SessionFault::kNone) return;  // the first fault is the one reported
  fault_ = f;
  fault_text_ = text;
  events_.push_back("fault: " + text);
  if (hold_zero && streaming()) {
    stop(t);
  } else {
    state_ = SessionState::kStopped;
  }
}

void OffboardSession::onFrame(const Frame& f, double t) {
  if (f.sysid == settings_.sysid && f.compid == settings_.compid) return;  // our own echo
  if (ap_.heard && f.sysid == ap_.sysid) ap_.last_message_t = t;
  if (const auto a = decodeAttitude(f)) {
    if (ap_.heard && f.sysid == ap_.sysid) attitude_.add(*a, t);
    return;
  }
  if (const auto hb = decodeHeartbeat(f)) {
    onHeartbeat(f, *hb, t);
    return;
  }
  if (const auto ack = decodeCommandAck(f)) onCommandAck(f, *ack, t);
}

void OffboardSession::onHeartbeat(const Frame& f, const Heartbeat& hb, double t) {
  // The flight stack: not a ground station, not another companion, not "no autopilot".
  if (hb.autopilot == px4::kAutopilotInvalid || hb.type == px4::kTypeGcs ||
      hb.type == px4::kTypeOnboardController)
    return;
  if (ap_.heard && (f.sysid != ap_.sysid || f.compid != ap_.compid)) return;
  const bool first = !ap_.heard;
  const bool was_offboard = isOffboard(ap_.custom_mode);
  const bool was_armed = ap_.armed;
  ap_.heard = true;
  ap_.sysid = f.sysid;
  ap_.compid = f.compid;
  ap_.autopilot = hb.autopilot;
  ap_.type = hb.type;
  ap_.custom_mode = hb.custom_mode;
  ap_.armed = (hb.base_mode & px4::kBaseModeArmed) != 0;
  ap_.last_heartbeat_t = t;
  ap_.last_message_t = t;
  ++ap_.heartbeats;
  if (first) {
    events_.push_back("autopilot heard: system " + std::to_string(f.sysid) + ", component " +
                      std::to_string(f.compid) +
                      (hb.autopilot == px4::kAutopilotPx4 ? ", PX4" : ", not PX4") + ", " +
                      px4::modeName(hb.custom_mode) + (ap_.armed ? ", armed" : ", disarmed"));
    if (state_ == SessionState::kConnecting) enter(SessionState::kStreaming, t);
  }
  const bool offboard = isOffboard(hb.custom_mode);
  if (offboard) ++counters_.heartbeats_offboard;
  if (!first && offboard != was_offboard)
    events_.push_back(offboard
                          ? "autopilot in OFFBOARD: our setpoints fly the vehicle"
                          : "autopilot left OFFBOARD (now " + px4::modeName(hb.custom_mode) +
                                "): the pilot or a failsafe has control");
  if (!first && ap_.armed != was_armed) events_.push_back(ap_.armed ? "armed" : "disarmed");
  if (state_ == SessionState::kStreaming && offboard && (!pilot_took_over_ || !arm_)) {
    if (!arm_ || ap_.armed) enter(SessionState::kOffboard, t);
  } else if (state_ == SessionState::kRequestingOffboard && offboard) {
    if (ap_.armed) {
      pending_cmd_ = 0;
      enter(SessionState::kOffboard, t);
    } else {
      pending_cmd_ = 0;
      enter(SessionState::kArming, t);  // poll() sends ARM
    }
  } else if (state_ == SessionState::kArming && offboard && ap_.armed) {
    pending_cmd_ = 0;
    enter(SessionState::kOffboard, t);
  } else if (state_ == SessionState::kOffboard && !offboard) {
    // Never fight a pilot's (or a failsafe's) mode change: keep streaming, ask nothing.
    pilot_took_over_ = true;
    enter(SessionState::kStreaming, t);
  }
}

void OffboardSession::onCommandAck(const Frame& f, const CommandAck& ack, double t) {
  if (!ap_.heard || f.sysid != ap_.sysid) return;
  if (ack.command != pending_cmd_ || pending_cmd_ == 0) return;
  if (ack.result == px4::kResultAccepted || ack.result == px4::kResultInProgress) {
    // Accepted: HEARTBEAT confirms the mode; stop resending, keep the deadline.
    events_.push_back(std::string(ack.command == px4::kCmdDoSetMode ? "OFFBOARD" : "ARM") +
                      " request " + px4::resultName(ack.result));
    // No more resends; the HEARTBEAT (1 Hz) gets a few periods to confirm.
    attempts_ = settings_.command_attempts;
    retry_at_ = std::max(retry_at_, t + 2.5 * kHeartbeatPeriod);
    return;
  }
  if (ack.command == px4::kCmdDoSetMode) {
    fail(SessionFault::kModeRejected,
         "the autopilot refused OFFBOARD (COMMAND_ACK " + px4::resultName(ack.result) +
             "): check that it has a position estimate and that the setpoint stream reaches it",
         true, t);
  } else {
    fail(SessionFault::kArmRejected,
         "the autopilot refused to arm (COMMAND_ACK " + px4::resultName(ack.result) +
             "): its preflight checks failed; see its console or QGroundControl",
         true, t);
  }
}

bool OffboardSession::silent(double t) const {
  // Nothing at all for link_timeout_s, and no HEARTBEAT for half a period more: a link
  // that carries telemetry (ATTITUDE at 50-100 Hz) is declared dead 1 to 1.5 s after its
  // last message; one that carries only the 1 Hz HEARTBEAT is not faulted by its jitter.
  return t - ap_.last_message_t > settings_.link_timeout_s &&
         t - ap_.last_heartbeat_t > settings_.link_timeout_s + 0.5 * kHeartbeatPeriod;
}

void OffboardSession::setCommand(const Eigen::Vector4d& u, double t) {
  if (state_ == SessionState::kStopping || state_ == SessionState::kStopped) return;
  u_ = u;
  u_t_ = t;
  fresh_ = true;
  if (stale_ && stall_announced_) events_.push_back("commands resumed");
  stale_ = false;
  stall_announced_ = false;
}

void OffboardSession::stop(double t) {
  if (state_ == SessionState::kStopped) return;
  if (!streaming()) {
    state_ = SessionState::kStopped;
    return;
  }
  u_.setZero();
  fresh_ = true;  // the zero goes out at once
  stop_until_ = t + settings_.stop_hold_s;
  state_ = SessionState::kStopping;
}

void OffboardSession::sendCommand(uint16_t command, float p1, float p2, double t, Outbox* out) {
  CommandLong c;
  c.command = command;
  c.param1 = p1;
  c.param2 = p2;
  c.target_system = ap_.sysid;
  c.target_component = ap_.compid;
  c.confirmation = static_cast<uint8_t>(std::min(attempts_, 255));
  out->command = c;
  ++attempts_;
  ++counters_.commands_sent;
  retry_at_ = t + settings_.command_retry_s;
}

SetPositionTargetLocalNed OffboardSession::setpoint(double t) {
  SetPositionTargetLocalNed s;
  s.time_boot_ms = bootMs(t);
  s.coordinate_frame = settings_.setpoint_frame == SetpointFrame::kLocalNed ? px4::kFrameLocalNed
                                                                           : px4::kFrameBodyNed;
  s.type_mask = px4::kMaskVelocityYawRate;
  s.target_system = ap_.sysid;
  s.target_component = ap_.compid;
  const bool stale_now = state_ != SessionState::kStopping && t - u_t_ > settings_.stale_command_s;
  if (stale_now && !stale_) {
    stale_ = true;
    stall_announced_ = u_t_ > -1e299;  // not before the first command
    if (stall_announced_)
      events_.push_back("no new command for " +
                        std::to_string(settings_.stale_command_s).substr(0, 4) +
                        " s (camera stall or lost frames): zero velocity until they resume");
  }
  ++counters_.setpoints_sent;
  if (stale_now) {
    if (stall_announced_) ++counters_.zero_setpoints_stale;  // (not the zeros before the first)
    return s;
  }
  // A dry run has no autopilot: level at yaw 0 (nothing leaves).
  // The yaw changes slowly (and is advanced by its rate): half a second of ATTITUDE lost
  // (a loaded link) still rotates the command right.
  constexpr double kAttitudeMaxAge = 0.5;  // s
  const std::optional<Euler> att =
      dry_run_ ? std::optional<Euler>(Euler{}) : attitude_.attitude(t, kAttitudeMaxAge);
  if (!att) {
    // Without the vehicle's attitude the command's direction is unknown: zero is safe.
    if (!u_.isZero()) ++counters_.zero_setpoints_no_attitude;
    if (!no_attitude_announced_ && !u_.isZero())
      events_.push_back("no ATTITUDE from the autopilot around now: zero velocity until it comes");
    no_attitude_announced_ = !u_.isZero() || no_attitude_announced_;
    return s;
  }
  if (no_attitude_announced_) events_.push_back("ATTITUDE back: commands resumed");
  no_attitude_announced_ = false;
  const Eigen::Vector3d v = wireVelocity(settings_.setpoint_frame, u_.head<3>(), *att);
  s.vx = static_cast<float>(v.x());
  s.vy = static_cast<float>(v.y());
  s.vz = static_cast<float>(v.z());
  s.yaw_rate = static_cast<float>(u_[3]);
  return s;
}

bool OffboardSession::linkFailed(double t) {
  // The autopilot's heartbeat: first heard, then kept (once faulted, the zero hold runs).
  if (dry_run_ || fault_ != SessionFault::kNone) return false;
  if (state_ == SessionState::kConnecting && t - t0_ > settings_.connect_timeout_s) {
    fail(SessionFault::kNoAutopilot,
         "no HEARTBEAT from the autopilot within " +
             std::to_string(settings_.connect_timeout_s).substr(0, 4) +
             " s: is it running, and is this the port it sends to?",
         false, t);
    return true;
  }
  if (ap_.heard && silent(t)) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "the autopilot went silent: nothing heard for %.2f s, no HEARTBEAT for "
                  "%.2f s (limit %.2f s); zero velocity sent, then setpoints stopped: PX4's "
                  "offboard-loss failsafe takes over",
                  t - ap_.last_message_t, t - ap_.last_heartbeat_t, settings_.link_timeout_s);
    // A link we cannot hear may still hear us: zero velocity for stop_hold_s comes first.
    fail(SessionFault::kAutopilotSilent, buf, true, t);
    return true;
  }
  return false;
}

void OffboardSession::requestOffboardAndArm(double t, Outbox* out) {
  // --arm: OFFBOARD after offboard_after_s of streaming, then ARM; resend when unanswered.
  if (!arm_ || dry_run_ || pilot_took_over_) return;
  if (state_ == SessionState::kStreaming && t - stream_start_ >= settings_.offboard_after_s) {
    enter(SessionState::kRequestingOffboard, t);
    pending_cmd_ = px4::kCmdDoSetMode;
    attempts_ = 0;
    events_.push_back("requesting OFFBOARD after " +
                      std::to_string(t - stream_start_).substr(0, 4) + " s of setpoints");
    sendCommand(px4::kCmdDoSetMode, px4::kModeFlagCustom, px4::kMainModeOffboard, t, out);
  } else if (state_ == SessionState::kArming && pending_cmd_ != px4::kCmdArmDisarm) {
    pending_cmd_ = px4::kCmdArmDisarm;
    attempts_ = 0;
    events_.push_back("OFFBOARD confirmed; arming");
    sendCommand(px4::kCmdArmDisarm, 1.0f, 0.0f, t, out);
  } else if (pending_cmd_ != 0 && t >= retry_at_) {
    if (attempts_ >= settings_.command_attempts) {
      const bool mode = pending_cmd_ == px4::kCmdDoSetMode;
      fail(SessionFault::kNoAnswer,
           std::string("the autopilot did not ") + (mode ? "switch to OFFBOARD" : "arm") +
               " after " + std::to_string(settings_.command_attempts) + " requests (mode " +
               px4::modeName(ap_.custom_mode) + ")",
           true, t);
      return;
    }
    sendCommand(pending_cmd_, pending_cmd_ == px4::kCmdDoSetMode ? px4::kModeFlagCustom : 1.0f,
                pending_cmd_ == px4::kCmdDoSetMode ? px4::kMainModeOffboard : 0.0f, t, out);
  }
}

Outbox OffboardSession::poll(double t) {
  Outbox out;
  if (state_ == SessionState::kStopped) return out;

  if (linkFailed(t)) return out;

  if (t >= next_heartbeat_) {
    Heartbeat h;
    h.type = px4::kTypeOnboardController;
    h.autopilot = px4::kAutopilotInvalid;
    h.system_status = px4::kStateActive;
    out.heartbeat = h;
    ++counters_.heartbeats_sent;
    // Fixed cadence from t0, so a late poll does not drift the rate.
    next_heartbeat_ += kHeartbeatPeriod *
                       std::max(1.0, std::floor((t - next_heartbeat_) / kHeartbeatPeriod) + 1.0);
  }
  if (!streaming()) return out;

  if (fresh_ || t >= next_setpoint_) {
    const double period = 1.0 / settings_.setpoint_rate_hz;
    // A fresh command restarts the period; the timer keeps its cadence (a late poll does
    // not lower the rate) unless it fell a whole period behind.
    next_setpoint_ = fresh_ || t >= next_setpoint_ + period ? t + period : next_setpoint_ + period;
    out.setpoint = setpoint(t);
    fresh_ = false;
  }

  if (state_ == SessionState::kStopping) {
    if (t >= stop_until_) state_ = SessionState::kStopped;
    return out;
  }

  requestOffboardAndArm(t, &out);
  return out;
}

double OffboardSession::nextDue(double t) const {
  if (state_ == SessionState::kStopped) return std::numeric_limits<double>::infinity();
  double due = next_heartbeat_;
  if (streaming()) due = std::min(due, fresh_ ? t : next_setpoint_);
  if (state_ == SessionState::kStopping) due = std::min(due, stop_until_);
  if (pending_cmd_ != 0) due = std::min(due, retry_at_);
  if (!dry_run_) {
    if (state_ == SessionState::kConnecting) due = std::min(due, t0_ + settings_.connect_timeout_s);
    if (ap_.heard)
      due = std::min(
          due, std::max(ap_.last_message_t + settings_.link_timeout_s,
                        ap_.last_heartbeat_t + settings_.link_timeout_s + 0.5 * kHeartbeatPeriod) +
                   1e-3);
  }
  if (arm_ && state_ == SessionState::kStreaming && !pilot_took_over_)
    due = std::min(due, stream_start_ + settings_.offboard_after_s);
  return std::max(due, t);
}

std::vector<std::string> OffboardSession::takeEvents() {
  std::vector<std::string> e;
  e.swap(events_);
  return e;
}

void AttitudeTrack::add(const Attitude& a, double t_receive) {
  const double t_ap = a.time_boot_ms * 1e-3;
  const double offset = t_receive - t_ap;
  if (!have_offset_ || offset < offset_) offset_ = offset;
  have_offset_ = true;
  if (n_ > 0) {
    const Sample& last = ring_[(next_ + kCapacity - 1) % kCapacity];
    if (t_ap < last.t_ap) {  // the autopilot rebooted: start over
      n_ = 0;
      offset_ = offset;
    }
  }
  ring_[next_] = Sample{t_ap, a.roll, a.pitch, a.yaw, a.yawspeed};
  next_ = (next_ + 1) % kCapacity;
  n_ = std::min(n_ + 1, kCapacity);
}

std::optional<std::array<double, 2>> AttitudeTrack::at(double t) const {
  const std::optional<Euler> e = attitude(t);
  if (!e) return std::nullopt;
  return std::array<double, 2>{e->roll, e->pitch};
}

std::optional<Euler> AttitudeTrack::attitude(double t, double max_gap_s) const {
  if (n_ == 0) return std::nullopt;
  const double t_ap = t - offset_;
  // Newest first: the capture is recent.
  const Sample* after = nullptr;
  for (std::size_t k = 0; k < n_; ++k) {
    const Sample& s = ring_[(next_ + kCapacity - 1 - k) % kCapacity];
    if (s.t_ap <= t_ap) {
      if (!after) {
        const double ahead = t_ap - s.t_ap;
        if (ahead > max_gap_s) return std::nullopt;  // the stream stopped
        return Euler{s.roll, s.pitch, s.yaw + s.yawspeed * ahead};
      }
      const double span = after->t_ap - s.t_ap;
      if (span > max_gap_s) return std::nullopt;
      const double w = span > 0.0 ? (t_ap - s.t_ap) / span : 0.0;
      const double dyaw = std::remainder(after->yaw - s.yaw, 2.0 * M_PI);
      return Euler{s.roll + w * (after->roll - s.roll), s.pitch + w * (after->pitch - s.pitch),
                   s.yaw + w * dyaw};
    }
    after = &s;
  }
  // Older than every sample: only if close to the oldest.
  if (after && after->t_ap - t_ap <= max_gap_s)
    return Euler{after->roll, after->pitch, after->yaw};
  return std::nullopt;
}

}  // namespace tcmpc::mavlink
