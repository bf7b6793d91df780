// The offboard session on a hand-driven clock: rates, the arming sequence and its
// preconditions, every failsafe, and the attitude track's time alignment.
#include "tcmpc/mavlink/session.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace tcmpc::mavlink {
namespace {

constexpr double kStep = 0.001;  // s: the test clock's tick

template <class Msg>
Frame frameOf(const Msg& m, uint8_t sysid = 1, uint8_t compid = 1) {
  const std::vector<uint8_t> bytes = encode(m, 0, sysid, compid);
  Parser p;
  const std::vector<Frame> frames = p.feed(bytes.data(), bytes.size());
  EXPECT_EQ(frames.size(), 1u);
  return frames.at(0);
}

Heartbeat px4Heartbeat(uint32_t custom_mode = 3u << 16, bool armed = true) {
  Heartbeat h;
  h.type = px4::kTypeQuadrotor;
  h.autopilot = px4::kAutopilotPx4;
  h.base_mode = static_cast<uint8_t>(0x01 | (armed ? px4::kBaseModeArmed : 0));
  h.custom_mode = custom_mode;
  h.system_status = px4::kStateActive;
  return h;
}

CommandAck ack(uint16_t command, uint8_t result) {
  CommandAck a;
  a.command = command;
  a.result = result;
  return a;
}

struct Sent {
  double t;
  Outbox out;
};

/// Drives a session: polls every kStep, lets the fake autopilot speak at 1 Hz while `alive`
/// and in the mode it has, records everything sent.
struct Bench {
  SessionSettings settings{};
  OffboardSession session;
  double t{0.0};
  std::vector<Sent> sent;
  bool alive{true};
  uint32_t mode{3u << 16};  // POSCTL
  bool armed{true};
  double next_hb{0.05};
  double next_att{0.05};
  Euler attitude{};  // what the autopilot's 50 Hz ATTITUDE says

  explicit Bench(bool arm = false, bool dry = false, SessionSettings s = {})
      : settings(s), session(s, arm, dry, 0.0) {}

  void runUntil(double t_end) {
    while (t < t_end - 1e-12) {
      t += kStep;
      if (alive && t >= next_hb) {
        session.onFrame(frameOf(px4Heartbeat(mode, armed)), t);
        next_hb += 1.0;
      }
      if (alive && t >= next_att) {
        Attitude a;
        a.time_boot_ms = static_cast<uint32_t>(std::lround(t * 1000.0));
        a.roll = static_cast<float>(attitude.roll);
        a.pitch = static_cast<float>(attitude.pitch);
        a.yaw = static_cast<float>(attitude.yaw);
        session.onFrame(frameOf(a), t);
        next_att += 0.02;
      }
      Outbox o = session.poll(t);
      if (!o.empty()) sent.push_back({t, o});
    }
  }
  std::vector<double> times(bool (*pick)(const Outbox&)) const {
    std::vector<double> v;
    for (const auto& s : sent)
      if (pick(s.out)) v.push_back(s.t);
    return v;
  }
  std::vector<const Sent*> commands() const {
    std::vector<const Sent*> v;
    for (const auto& s : sent)
      if (s.out.command) v.push_back(&s);
    return v;
  }
};

bool isHeartbeat(const Outbox& o) { return o.heartbeat.has_value(); }
bool isSetpoint(const Outbox& o) { return o.setpoint.has_value(); }

TEST(OffboardSession, SendsHeartbeatsAtOneHertzFromTheStart) {
  Bench b;
  b.runUntil(10.0);
  const auto hb = b.times(isHeartbeat);
  ASSERT_EQ(hb.size(), 10u);  // t = 0.001, 1.0, ..., 9.0
  for (size_t i = 1; i < hb.size(); ++i) EXPECT_NEAR(hb[i] - hb[i - 1], 1.0, 1.5 * kStep);
  const Heartbeat& h = *b.sent.front().out.heartbeat;
  EXPECT_EQ(h.type, px4::kTypeOnboardController);
  EXPECT_EQ(h.autopilot, px4::kAutopilotInvalid);
  EXPECT_EQ(h.mavlink_version, 3);
}

TEST(OffboardSession, StreamsSetpointsOnlyOnceTheAutopilotIsHeardAtTheConfiguredRate) {
  Bench b;
  b.next_hb = 0.3;
  b.runUntil(5.0);
  const auto sp = b.times(isSetpoint);
  ASSERT_FALSE(sp.empty());
  EXPECT_GE(sp.front(), 0.3);
  for (size_t i = 1; i < sp.size(); ++i)
    EXPECT_LE(sp[i] - sp[i - 1], 1.0 / b.settings.setpoint_rate_hz + 1.5 * kStep);
  const double rate = (sp.size() - 1) / (sp.back() - sp.front());
  EXPECT_NEAR(rate, b.settings.setpoint_rate_hz, 0.5);
  EXPECT_EQ(b.session.state(), SessionState::kStreaming);
}

TEST(OffboardSession, SetpointsAreLocalNedVelocityAndYawRateToTheAutopilotHeard) {
  Bench b;
  b.alive = false;
  b.runUntil(0.2);
  // A second system speaks first as a ground station: it must not become the target.
  Heartbeat gcs;
  gcs.type = px4::kTypeGcs;
  gcs.autopilot = px4::kAutopilotInvalid;
  b.session.onFrame(frameOf(gcs, 255, 190), b.t);
  b.session.onFrame(frameOf(px4Heartbeat(), 7, 1), b.t);
  Attitude level;  // yaw 0: NED is the yaw frame
  level.time_boot_ms = 200;
  b.session.onFrame(frameOf(level, 7, 1), b.t);
  b.session.setCommand(Eigen::Vector4d(0.4, -0.2, 0.1, 0.05), b.t);
  const Outbox o = b.session.poll(b.t);
  ASSERT_TRUE(o.setpoint);
  const auto& s = *o.setpoint;
  EXPECT_EQ(s.coordinate_frame, 1);
  EXPECT_EQ(s.type_mask, 0x05C7);
  EXPECT_EQ(s.target_system, 7);
  EXPECT_EQ(s.target_component, 1);
  EXPECT_EQ(s.vx, 0.4f);
  EXPECT_EQ(s.vy, -0.2f);
  EXPECT_EQ(s.vz, 0.1f);
  EXPECT_EQ(s.yaw_rate, 0.05f);
  EXPECT_EQ(s.x, 0.0f);
  EXPECT_EQ(s.afx, 0.0f);
  EXPECT_EQ(s.yaw, 0.0f);
}

TEST(OffboardSession, AFreshCommandGoesOutAtOnceAndRepeatsBetweenFrames) {
  Bench b;
  b.runUntil(1.0);
  b.session.setCommand(Eigen::Vector4d(0.3, 0, 0, 0), b.t);
  const Outbox now = b.session.poll(b.t);
  ASSERT_TRUE(now.setpoint);
  EXPECT_EQ(now.setpoint->vx, 0.3f);
  b.sent.clear();
  b.runUntil(1.3);  // no new frame for 0.3 s: the timer repeats the command
  const auto sp = b.times(isSetpoint);
  EXPECT_GE(sp.size(), 8u);
  for (const auto& s : b.sent)
    if (s.out.setpoint) {
      EXPECT_EQ(s.out.setpoint->vx, 0.3f);
    }
}

TEST(OffboardSession, AStaleCommandBecomesZeroWithinTheStallLimit) {
  Bench b;
  b.runUntil(1.0);
  b.session.setCommand(Eigen::Vector4d(0.5, 0.1, 0, 0.2), 1.0);
  b.runUntil(3.0);  // the camera stalls
  double first_zero = -1;
  for (const auto& s : b.sent)
    if (s.out.setpoint && s.t > 1.0 && s.out.setpoint->vx == 0.0f && first_zero < 0)
      first_zero = s.t;
  ASSERT_GT(first_zero, 0);
  EXPECT_GT(first_zero, 1.0 + b.settings.stale_command_s - 1e-9);
  EXPECT_LE(first_zero, 1.0 + b.settings.stale_command_s + 1.0 / b.settings.setpoint_rate_hz);
  for (const auto& s : b.sent)
    if (s.out.setpoint && s.t >= first_zero) {
      EXPECT_EQ(s.out.setpoint->vx, 0.0f);
      EXPECT_EQ(s.out.setpoint->yaw_rate, 0.0f);
    }
  EXPECT_TRUE(b.session.stale());
  // Frames resume: so do the commands.
  b.session.setCommand(Eigen::Vector4d(0.2, 0, 0, 0), b.t);
  EXPECT_EQ(b.session.poll(b.t).setpoint->vx, 0.2f);
  EXPECT_FALSE(b.session.stale());
}

TEST(OffboardSession, NeverRequestsOffboardOrArmsWithoutArm) {
  Bench b(/*arm=*/false);
  b.runUntil(10.0);
  EXPECT_TRUE(b.commands().empty());
  EXPECT_EQ(b.session.state(), SessionState::kStreaming);
  // The pilot switches to OFFBOARD: the session follows, still asking nothing.
  b.mode = px4::kCustomModeOffboard;
  b.runUntil(12.0);
  EXPECT_EQ(b.session.state(), SessionState::kOffboard);
  EXPECT_TRUE(b.commands().empty());
}

TEST(OffboardSession, WithArmRequestsOffboardAfterOneSecondOfStreamingThenArms) {
  Bench b(/*arm=*/true);
  b.armed = false;
  b.runUntil(1.2);
  const auto sp = b.times(isSetpoint);
  ASSERT_FALSE(sp.empty());
  const auto cmds = b.commands();
  ASSERT_EQ(cmds.size(), 1u);
  const CommandLong& c = *cmds[0]->out.command;
  EXPECT_EQ(c.command, px4::kCmdDoSetMode);
  EXPECT_EQ(c.param1, 1.0f);
  EXPECT_EQ(c.param2, 6.0f);
  EXPECT_EQ(c.target_system, 1);
  EXPECT_GE(cmds[0]->t - sp.front(), b.settings.offboard_after_s - 1e-9);
  EXPECT_EQ(b.session.state(), SessionState::kRequestingOffboard);
  // The autopilot accepts and its heartbeat says OFFBOARD: then (and only then) ARM.
  b.session.onFrame(frameOf(ack(px4::kCmdDoSetMode, 0)), b.t);
  b.runUntil(1.9);
  EXPECT_EQ(b.commands().size(), 1u);
  b.mode = px4::kCustomModeOffboard;
  b.runUntil(2.2);  // heartbeat at 2.05
  ASSERT_EQ(b.commands().size(), 2u);
  EXPECT_EQ(b.commands()[1]->out.command->command, px4::kCmdArmDisarm);
  EXPECT_EQ(b.commands()[1]->out.command->param1, 1.0f);
  EXPECT_EQ(b.session.state(), SessionState::kArming);
  b.armed = true;
  b.runUntil(3.2);
  EXPECT_EQ(b.session.state(), SessionState::kOffboard);
  EXPECT_EQ(b.session.fault(), SessionFault::kNone);
}

TEST(OffboardSession, WithArmAndAPilotAlreadyInOffboardADisarmedVehicleIsStillArmed) {
  Bench b(/*arm=*/true);
  b.mode = px4::kCustomModeOffboard;  // the pilot switched before we asked
  b.armed = false;
  b.runUntil(1.5);
  EXPECT_NE(b.session.state(), SessionState::kOffboard);  // not flying yet: disarmed
  b.runUntil(3.2);
  bool armed_sent = false;
  for (const Sent* c : b.commands()) armed_sent |= c->out.command->command == px4::kCmdArmDisarm;
  EXPECT_TRUE(armed_sent);
  b.armed = true;
  b.runUntil(4.2);
  EXPECT_EQ(b.session.state(), SessionState::kOffboard);
}

TEST(OffboardSession, ARefusedOffboardStopsWithZeroVelocityAndAFault) {
  Bench b(/*arm=*/true);
  b.runUntil(1.2);
  ASSERT_EQ(b.session.state(), SessionState::kRequestingOffboard);
  b.session.onFrame(frameOf(ack(px4::kCmdDoSetMode, 2)), b.t);  // denied
  EXPECT_EQ(b.session.fault(), SessionFault::kModeRejected);
  EXPECT_NE(b.session.faultText().find("denied"), std::string::npos);
  EXPECT_EQ(b.session.state(), SessionState::kStopping);
  b.sent.clear();
  b.runUntil(2.5);
  EXPECT_TRUE(b.session.done());
  const auto sp = b.times(isSetpoint);
  ASSERT_FALSE(sp.empty());
  EXPECT_LE(sp.back(), 1.2 + b.settings.stop_hold_s + 1e-6);
  for (const auto& s : b.sent)
    if (s.out.setpoint) {
      EXPECT_EQ(s.out.setpoint->vx, 0.0f);
    }
}

TEST(OffboardSession, AnUnansweredRequestIsResentThenFails) {
  Bench b(/*arm=*/true);
  b.runUntil(6.0);  // the autopilot never changes mode, never answers
  const auto cmds = b.commands();
  ASSERT_EQ(cmds.size(), static_cast<size_t>(b.settings.command_attempts));
  for (size_t i = 1; i < cmds.size(); ++i)
    EXPECT_NEAR(cmds[i]->t - cmds[i - 1]->t, b.settings.command_retry_s, 1.5 * kStep);
  EXPECT_EQ(b.session.fault(), SessionFault::kNoAnswer);
  EXPECT_TRUE(b.session.done());
}

TEST(OffboardSession, ASilentAutopilotEndsTheStreamWithinTheLinkTimeout) {
  Bench b;
  b.next_att = 1e9;  // a link that carries heartbeats only
  b.runUntil(3.0);
  b.alive = false;  // last heartbeat at 2.05 (the tick after it)
  const double last = b.session.autopilot().last_heartbeat_t;
  EXPECT_NEAR(last, 2.05, 1.5 * kStep);
  b.runUntil(6.0);
  EXPECT_EQ(b.session.fault(), SessionFault::kAutopilotSilent);
  EXPECT_TRUE(b.session.done());
  const auto sp = b.times(isSetpoint);
  ASSERT_FALSE(sp.empty());
  // Heartbeats only: silent after link_timeout_s plus half a heartbeat period, then zero
  // for stop_hold_s before the stream stops.
  const double silent = last + b.settings.link_timeout_s + 0.5;
  EXPECT_LE(sp.back(), silent + b.settings.stop_hold_s + 1e-6);
  EXPECT_GE(sp.back(), silent + b.settings.stop_hold_s - 2.0 / b.settings.setpoint_rate_hz);
  const auto hb = b.times(isHeartbeat);
  EXPECT_LE(hb.back(), sp.back() + 1e-9);  // no heartbeats once the zero hold is over
}

// A link we cannot hear may still hear us: GIVEN a vehicle flying 0.8 m/s forward, WHEN
// the autopilot goes silent, THEN the last setpoints before the stream stops are zero, for
// stop_hold_s, never the last command.
TEST(OffboardSession, ASilentAutopilotGetsZeroVelocityBeforeTheStreamStops) {
  Bench b;
  b.runUntil(2.0);
  b.session.setCommand(Eigen::Vector4d(0.8, 0.0, 0.0, 0.3), b.t);
  b.runUntil(2.5);
  b.alive = false;
  for (double t_end = 2.6; t_end < 6.0; t_end += 0.1) {
    b.session.setCommand(Eigen::Vector4d(0.8, 0.0, 0.0, 0.3), b.t);  // frames keep coming
    b.runUntil(t_end);
  }
  EXPECT_EQ(b.session.fault(), SessionFault::kAutopilotSilent);
  ASSERT_TRUE(b.session.done());
  std::vector<const Sent*> sp;
  for (const auto& s : b.sent)
    if (s.out.setpoint) sp.push_back(&s);
  ASSERT_FALSE(sp.empty());
  const double end = sp.back()->t;
  int zeros = 0;
  for (const Sent* s : sp) {
    if (s->t < end - b.settings.stop_hold_s + 0.05) continue;
    const auto& p = *s->out.setpoint;
    EXPECT_EQ(p.vx, 0.0f) << "at " << s->t;
    EXPECT_EQ(p.yaw_rate, 0.0f) << "at " << s->t;
    ++zeros;
  }
  EXPECT_GE(zeros, static_cast<int>(0.8 * b.settings.stop_hold_s * b.settings.setpoint_rate_hz));
  EXPECT_NE(b.session.faultText().find("zero velocity sent"), std::string::npos);
}

TEST(OffboardSession, TelemetryKeepsTheLinkAliveBetweenHeartbeatsAndItsLossIsSeenInOneSecond) {
  SessionSettings s;
  s.link_timeout_s = 0.3;
  Bench b(false, false, s);
  Attitude a;
  // 50 Hz ATTITUDE and 1 Hz HEARTBEAT: 0.3 s is shorter than a heartbeat period, but
  // the link is alive.
  for (int k = 0; k < 150; ++k) {
    b.runUntil(0.06 + 0.02 * k);
    b.session.onFrame(frameOf(a), b.t);
  }
  EXPECT_EQ(b.session.fault(), SessionFault::kNone);
  const double last = b.t;  // everything stops
  b.alive = false;
  b.runUntil(6.0);
  EXPECT_EQ(b.session.fault(), SessionFault::kAutopilotSilent);
  const auto sp = b.times(isSetpoint);
  EXPECT_GT(sp.back(), last + s.link_timeout_s - 1.0 / s.setpoint_rate_hz - 1e-6);
  EXPECT_LE(sp.back(), last + s.link_timeout_s + 0.5 + 1e-6);
}

TEST(OffboardSession, NoAutopilotWithinTheConnectTimeoutIsAFault) {
  Bench b;
  b.alive = false;
  b.runUntil(b.settings.connect_timeout_s + 0.1);
  EXPECT_EQ(b.session.fault(), SessionFault::kNoAutopilot);
  EXPECT_TRUE(b.times(isSetpoint).empty());
}

TEST(OffboardSession, StopStreamsZeroForTheHoldThenSendsNothing) {
  Bench b;
  b.runUntil(1.0);
  b.session.setCommand(Eigen::Vector4d(0.6, 0, 0, 0), b.t);
  b.runUntil(1.5);
  b.session.stop(b.t);
  b.session.setCommand(Eigen::Vector4d(0.6, 0, 0, 0), b.t);  // ignored once stopping
  b.sent.clear();
  b.runUntil(3.0);
  const auto sp = b.times(isSetpoint);
  ASSERT_GE(sp.size(), 14u);  // 0.5 s at 30 Hz
  EXPECT_NEAR(sp.back(), 2.0, 1.0 / b.settings.setpoint_rate_hz + kStep);
  for (const auto& s : b.sent)
    if (s.out.setpoint) {
      EXPECT_EQ(s.out.setpoint->vx, 0.0f);
    }
  EXPECT_TRUE(b.session.done());
  EXPECT_EQ(b.session.fault(), SessionFault::kNone);
}

TEST(OffboardSession, APilotTakingBackControlIsNotFought) {
  Bench b(/*arm=*/true);
  b.mode = px4::kCustomModeOffboard;  // accepted at once (already armed)
  b.runUntil(1.2);
  b.runUntil(2.2);
  ASSERT_EQ(b.session.state(), SessionState::kOffboard);
  const size_t n = b.commands().size();
  b.mode = 3u << 16;  // the pilot flips to POSCTL
  b.runUntil(6.0);
  EXPECT_EQ(b.session.state(), SessionState::kStreaming);
  EXPECT_EQ(b.commands().size(), n);  // no new OFFBOARD request
}

// Heartbeats keep a fixed 1 s grid from the start whatever the poll rate: polled every
// 0.3 s, each second's heartbeat goes at the first poll of its second (not 1 s after the
// previous one, which would make 0.83 Hz).
TEST(OffboardSession, HeartbeatsKeepTheOneSecondGridWhenPolledEveryThreeTenths) {
  OffboardSession s(SessionSettings{}, /*arm=*/false, /*dry_run=*/true, 0.0);
  int heartbeats = 0;
  for (int i = 0; i <= 100; ++i) heartbeats += s.poll(0.3 * i).heartbeat.has_value();  // 30 s
  EXPECT_EQ(heartbeats, 31);  // at 0 s, then once in each of the 30 seconds that follow
}

TEST(OffboardSession, CountsTheAutopilotsHeartbeatsThatSayOffboardWhateverItsOwnState) {
  Bench b(/*arm=*/false);
  b.runUntil(3.0);  // POSCTL: three heartbeats, none OFFBOARD
  EXPECT_EQ(b.session.counters().heartbeats_offboard, 0u);
  b.mode = px4::kCustomModeOffboard;  // the pilot switches for two heartbeats...
  b.runUntil(5.0);
  b.mode = 3u << 16;  // ...and back: the session's state no longer says it
  b.runUntil(7.0);
  EXPECT_EQ(b.session.state(), SessionState::kStreaming);
  EXPECT_EQ(b.session.counters().heartbeats_offboard, 2u);
  b.mode = px4::kCustomModeOffboard;  // the heartbeat at 7.05 s, during the stop, counts
  b.session.stop(b.t);
  b.runUntil(7.5);
  EXPECT_NE(b.session.state(), SessionState::kOffboard);
  EXPECT_EQ(b.session.counters().heartbeats_offboard, 3u);
}

TEST(OffboardSession, ADryRunStreamsWithoutAnAutopilot) {
  Bench b(/*arm=*/true, /*dry=*/true);
  b.alive = false;
  b.runUntil(8.0);
  EXPECT_EQ(b.session.fault(), SessionFault::kNone);
  EXPECT_GT(b.times(isSetpoint).size(), 200u);
  EXPECT_TRUE(b.commands().empty());  // nothing to arm
}

TEST(OffboardSession, LocalNedRotatesTheCommandByTheYawOfAttitudeAtTheSendTime) {
  Bench b;
  b.attitude.yaw = 0.5 * M_PI;  // facing east: forward is +east, right is -north
  b.runUntil(1.0);
  b.session.setCommand(Eigen::Vector4d(0.4, 0.1, -0.2, 0.3), b.t);
  const Outbox o = b.session.poll(b.t);
  ASSERT_TRUE(o.setpoint);
  EXPECT_EQ(o.setpoint->coordinate_frame, px4::kFrameLocalNed);
  EXPECT_NEAR(o.setpoint->vx, -0.1f, 1e-6);
  EXPECT_NEAR(o.setpoint->vy, 0.4f, 1e-6);
  EXPECT_EQ(o.setpoint->vz, -0.2f);
  EXPECT_EQ(o.setpoint->yaw_rate, 0.3f);
}

TEST(OffboardSession, BodyNedTakesRollAndPitchOutOfTheCommand) {
  SessionSettings st;
  st.setpoint_frame = SetpointFrame::kBodyNed;
  Bench b(false, false, st);
  b.attitude = Euler{0.0, 0.2, 1.0};  // pitched 0.2 rad, yawed: yaw must not enter
  b.runUntil(1.0);
  b.session.setCommand(Eigen::Vector4d(0.5, 0.0, 0.0, 0.0), b.t);
  const Outbox o = b.session.poll(b.t);
  ASSERT_TRUE(o.setpoint);
  EXPECT_EQ(o.setpoint->coordinate_frame, px4::kFrameBodyNed);
  // Ry(0.2)^T (0.5, 0, 0): forward and down in the pitched body frame.
  EXPECT_NEAR(o.setpoint->vx, 0.5 * std::cos(0.2), 1e-6);
  EXPECT_NEAR(o.setpoint->vy, 0.0, 1e-6);
  EXPECT_NEAR(o.setpoint->vz, 0.5 * std::sin(0.2), 1e-6);
}

TEST(OffboardSession, WithoutAttitudeTheCommandIsHeldAtZeroAndSaidOnce) {
  Bench b;
  b.runUntil(1.0);
  b.session.takeEvents();
  b.next_att = 1e9;  // ATTITUDE stops (HEARTBEAT goes on): half a second is tolerated
  b.runUntil(1.7);
  b.session.setCommand(Eigen::Vector4d(0.4, 0.1, 0.0, 0.0), b.t);
  b.sent.clear();
  b.runUntil(2.0);
  ASSERT_FALSE(b.times(isSetpoint).empty());
  for (const auto& s : b.sent)
    if (s.out.setpoint) {
      EXPECT_EQ(s.out.setpoint->vx, 0.0f);
      EXPECT_EQ(s.out.setpoint->vy, 0.0f);
    }
  EXPECT_GT(b.session.counters().zero_setpoints_no_attitude, 5u);
  const auto ev = b.session.takeEvents();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NE(ev[0].find("no ATTITUDE"), std::string::npos);
}

TEST(AttitudeTrack, YawInterpolatesTheShortWayRoundAndAdvancesByItsRateAfterTheNewest) {
  AttitudeTrack track;
  Attitude a;
  a.time_boot_ms = 1000;
  a.yaw = static_cast<float>(M_PI - 0.05);
  track.add(a, 11.0);
  a.time_boot_ms = 1020;
  a.yaw = static_cast<float>(-M_PI + 0.05);  // crossed +-pi
  a.yawspeed = 5.0f;
  track.add(a, 11.02);
  const auto mid = track.attitude(11.01);
  ASSERT_TRUE(mid);
  EXPECT_NEAR(std::remainder(mid->yaw - M_PI, 2 * M_PI), 0.0, 1e-6);
  const auto ahead = track.attitude(11.03);  // 10 ms after the newest sample
  ASSERT_TRUE(ahead);
  EXPECT_NEAR(ahead->yaw, -M_PI + 0.05 + 0.05, 1e-6);
}

TEST(Px4Modes, NamesThePx4MainAndAutoModes) {
  EXPECT_EQ(px4::modeName(px4::kCustomModeOffboard), "OFFBOARD");
  EXPECT_EQ(px4::modeName(3u << 16), "POSCTL");
  EXPECT_EQ(px4::modeName((4u << 16) | (6u << 24)), "AUTO.LAND");
  EXPECT_EQ(px4::modeName(0x00990000), "mode 0x00990000");
}

TEST(AttitudeTrack, InterpolatesAtTheCaptureTimeOnTheLocalClock) {
  AttitudeTrack track;
  // Autopilot clock = local - 100 s; transport delays 3, 1, 2 ms.
  const double delays[] = {0.003, 0.001, 0.002, 0.001};
  for (int k = 0; k < 4; ++k) {
    Attitude a;
    a.time_boot_ms = static_cast<uint32_t>(1000 + 20 * k);
    a.roll = 0.1f * k;
    a.pitch = -0.05f * k;
    track.add(a, 100.0 + 1.0 + 0.02 * k + delays[k]);
  }
  // Offset from the fastest sample (1 ms): local 101.011 is autopilot 1.010.
  const auto rp = track.at(101.011);
  ASSERT_TRUE(rp);
  EXPECT_NEAR((*rp)[0], 0.05, 1e-6);
  EXPECT_NEAR((*rp)[1], -0.025, 1e-6);
  EXPECT_FALSE(track.at(101.3));  // 0.24 s after the last sample: the stream stopped
  EXPECT_FALSE(track.at(100.5));  // long before the first
}

}  // namespace
}  // namespace tcmpc::mavlink
