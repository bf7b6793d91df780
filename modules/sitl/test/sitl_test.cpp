// The offboard client against the simulated autopilot over UDP loopback, at real time:
// the protocol rules the issue asks for (rates, when OFFBOARD is asked, every failsafe),
// seen from the autopilot's side of the wire. Bounds are protocol limits with margins for
// a loaded 2-core machine, not speed targets.
#include "tcmpc/sitl/sitl.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <thread>

#include "tcmpc/mavlink/client.h"

namespace tcmpc::sitl {
namespace {

using mavlink::OffboardClient;
using mavlink::SessionFault;
using mavlink::SessionSettings;
using mavlink::SessionState;

double now() { return OffboardClient::now(); }

// udp://127.0.0.1:0 is not a valid --px4 URL (port 0); the test binds an ephemeral port.
mavlink::UdpEndpoint ephemeral() {
  mavlink::UdpEndpoint e = mavlink::parseUdpUrl("udp://127.0.0.1:1");
  e.port = 0;
  e.addr.sin_port = 0;
  return e;
}

struct Fixture {
  FakeAutopilot autopilot;
  OffboardClient client;
  Fixture(const Behaviour& b, bool arm, SessionSettings s = {})
      : autopilot(nullptr, ephemeral(), b),
        client(s, "udp://127.0.0.1:" + std::to_string(autopilot.port()), arm, false) {
    autopilot.start();
    client.keepSetpoints(true);
  }
  /// Commands at 30 Hz for `seconds` (value: a slow ramp), as the camera loop would.
  void fly(double seconds, double start_value = 0.1) {
    const double t_end = now() + seconds;
    int k = 0;
    while (now() < t_end && client.fault() == SessionFault::kNone) {
      client.sendCommand(Eigen::Vector4d(start_value + 0.001 * k, 0.05, -0.02, 0.01));
      ++k;
      std::this_thread::sleep_for(std::chrono::milliseconds(33));
    }
  }
};

TEST(SimulatedAutopilot, HearsHeartbeatsAtOneHertzAndSetpointsAboveTwentyHertz) {
  Fixture f(Behaviour{}, /*arm=*/false);
  f.client.start();
  f.fly(1.0);
  std::this_thread::sleep_for(std::chrono::milliseconds(2600));  // timer only: no frames
  f.client.stop();
  f.autopilot.stop();
  const auto hb = f.autopilot.heartbeatTimes();
  ASSERT_GE(hb.size(), 3u);
  for (size_t i = 1; i < hb.size(); ++i) {
    EXPECT_GT(hb[i] - hb[i - 1], 0.8);
    EXPECT_LT(hb[i] - hb[i - 1], 1.2);
  }
  const auto sp = f.autopilot.setpoints();
  ASSERT_GT(sp.size(), 50u);
  const double span = sp.back().t - sp.front().t;
  EXPECT_GE((sp.size() - 1) / span, 20.0);
  double max_gap = 0.0;
  for (size_t i = 1; i < sp.size(); ++i) max_gap = std::max(max_gap, sp[i].t - sp[i - 1].t);
  EXPECT_LT(max_gap, 0.25);  // PX4 needs > 2 Hz; we stream at 30
  for (const auto& s : sp) {
    EXPECT_EQ(s.sp.coordinate_frame, 1);  // px4.setpoint_frame: local_ned
    EXPECT_EQ(s.sp.type_mask, 0x05C7);
  }
  EXPECT_TRUE(f.autopilot.commands().empty());  // no --arm: never OFFBOARD, never ARM
  EXPECT_FALSE(f.autopilot.offboard());
}

TEST(SimulatedAutopilot, WithArmOffboardIsRequestedOnlyAfterOneSecondOfSetpoints) {
  Fixture f(Behaviour{}, /*arm=*/true);
  f.client.start();
  f.fly(2.8);
  EXPECT_EQ(f.client.state(), SessionState::kOffboard) << f.client.faultText();
  f.client.stop();
  f.autopilot.stop();
  const auto sp = f.autopilot.setpoints();
  const auto cmds = f.autopilot.commands();
  const auto times = f.autopilot.commandTimes();
  ASSERT_FALSE(sp.empty());
  ASSERT_FALSE(cmds.empty());
  EXPECT_EQ(cmds[0].command, mavlink::px4::kCmdDoSetMode);
  EXPECT_EQ(cmds[0].param2, 6.0f);
  EXPECT_GE(times[0] - sp.front().t, 1.0 - 0.01);
  EXPECT_TRUE(f.autopilot.offboard());
  // Setpoints after the switch were followed.
  int followed = 0;
  for (const auto& s : sp) followed += s.followed;
  EXPECT_GT(followed, 10);
}

TEST(SimulatedAutopilot, ASilentAutopilotStopsTheStreamWithinItsTimeout) {
  Behaviour b;
  b.silent_after_s = 1.5;
  Fixture f(b, false);
  f.client.start();
  f.fly(4.0);
  EXPECT_EQ(f.client.fault(), SessionFault::kAutopilotSilent);
  const auto hb_last = f.autopilot.setpoints().back().t;
  f.client.stop();
  f.autopilot.stop();
  // It stops talking at 1.5 s; 1 to 1.5 s later (plus scheduling margin) we send zero for
  // px4.stop_hold_s, then stop.
  EXPECT_LT(hb_last - f.autopilot.heartbeatTimes().front(), 1.5 + 1.5 + 0.5 + 0.3);
  EXPECT_EQ(f.autopilot.setpoints().back().sp.vx, 0.0f);
  EXPECT_GT(hb_last - f.autopilot.heartbeatTimes().front(), 1.5 + 1.0 - 0.1);
  EXPECT_NE(f.client.faultText().find("no HEARTBEAT"), std::string::npos);
}

TEST(SimulatedAutopilot, ARefusedOffboardIsAFaultWithTheAutopilotsAnswer) {
  Behaviour b;
  b.reject_offboard = true;
  Fixture f(b, true);
  f.client.start();
  f.fly(2.0);
  EXPECT_EQ(f.client.fault(), SessionFault::kModeRejected);
  EXPECT_NE(f.client.faultText().find("denied"), std::string::npos);
  f.client.stop();
}

TEST(SimulatedAutopilot, GarbageOnTheLinkIsSkippedAndTheSessionStaysUp) {
  Behaviour b;
  b.garbage = true;
  Fixture f(b, true);
  f.client.start();
  f.fly(2.8);
  const auto st = f.client.stats();
  EXPECT_EQ(f.client.fault(), SessionFault::kNone);
  EXPECT_EQ(f.client.state(), SessionState::kOffboard);
  EXPECT_GT(st.parser.crc_errors, 0u);
  EXPECT_GT(st.parser.bytes_discarded, 0u);
  // 2.8 s of 50 Hz ATTITUDE and 30 Hz LOCAL_POSITION_NED: about 220 frames, none lost to
  // a stray start byte taken for a frame (each datagram has one before its frame).
  EXPECT_GT(st.parser.frames_ok, 180u);
  EXPECT_EQ(st.parser.v1_frames, 0u);
  f.client.stop();
}

TEST(SimulatedAutopilot, ZeroVelocityWithinHalfASecondOfACameraStallAndAfterStop) {
  Fixture f(Behaviour{}, false);
  f.client.start();
  f.fly(1.0, 0.3);
  const double last_frame = now();
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // the camera stalls
  f.fly(0.5, 0.4);
  const double stop_t = now();
  f.client.stop();
  f.autopilot.stop();
  const auto sp = f.autopilot.setpoints();
  double first_zero = -1.0;
  for (const auto& s : sp)
    if (s.t > last_frame && s.sp.vx == 0.0f && first_zero < 0.0) first_zero = s.t;
  ASSERT_GT(first_zero, 0.0);
  EXPECT_LT(first_zero - last_frame, 0.5 + 0.1);
  // After stop(): only zero, for about stop_hold_s.
  double last_t = 0.0;
  int after = 0;
  for (const auto& s : sp) {
    if (s.t <= stop_t + 0.005) continue;
    ++after;
    last_t = s.t;
    EXPECT_EQ(s.sp.vx, 0.0f);
    EXPECT_EQ(s.sp.vy, 0.0f);
    EXPECT_EQ(s.sp.vz, 0.0f);
    EXPECT_EQ(s.sp.yaw_rate, 0.0f);
  }
  EXPECT_GE(after, 10);
  EXPECT_GT(last_t - stop_t, 0.4);
}

TEST(SimulatedAutopilot, NoAutopilotAtTheAddressIsALinkErrorAfterTheConnectTimeout) {
  SessionSettings s;
  s.connect_timeout_s = 0.5;
  OffboardClient client(s, "udp://127.0.0.1:9", false, false);  // discard port: nobody
  const double t0 = now();
  EXPECT_THROW(client.start(), mavlink::LinkError);
  EXPECT_GE(now() - t0, 0.5);
  EXPECT_EQ(client.fault(), SessionFault::kNoAutopilot);
}

/// The session's setpoint for u at a vehicle holding `att` (its autopilot's HEARTBEAT and
/// ATTITUDE heard on a hand-driven clock).
mavlink::SetPositionTargetLocalNed sessionSetpoint(mavlink::SetpointFrame frame,
                                                   const Eigen::Vector4d& u,
                                                   const mavlink::Euler& att) {
  SessionSettings s;
  s.setpoint_frame = frame;
  mavlink::OffboardSession session(s, false, false, 0.0);
  mavlink::Parser parser;
  const auto hear = [&](const auto& msg, double t) {
    const auto bytes = mavlink::encode(msg, 0, 1, 1);
    for (const auto& f : parser.feed(bytes.data(), bytes.size())) session.onFrame(f, t);
  };
  mavlink::Heartbeat hb;
  hb.type = mavlink::px4::kTypeQuadrotor;
  hb.autopilot = mavlink::px4::kAutopilotPx4;
  hear(hb, 0.1);
  for (int k = 0; k < 5; ++k) {
    mavlink::Attitude a;
    a.time_boot_ms = static_cast<uint32_t>(100 + 20 * k);
    a.roll = static_cast<float>(att.roll);
    a.pitch = static_cast<float>(att.pitch);
    a.yaw = static_cast<float>(att.yaw);
    hear(a, 0.1 + 0.02 * k);
  }
  session.setCommand(u, 0.19);
  const mavlink::Outbox o = session.poll(0.19);
  EXPECT_TRUE(o.setpoint);
  return o.setpoint.value_or(mavlink::SetPositionTargetLocalNed{});
}

TEST(Px4Receiver, AtFifteenRollTenPitchThirtyYawBothFramesFlyTheRotatedYawFrameCommand) {
  constexpr double kDeg = M_PI / 180.0;
  const mavlink::Euler att{15 * kDeg, 10 * kDeg, 30 * kDeg};
  const Eigen::Vector4d u(0.6, -0.3, 0.2, 0.25);  // forward, right, down m/s; rad/s
  const Eigen::Vector3d want = Eigen::AngleAxisd(att.yaw, Eigen::Vector3d::UnitZ()) * u.head<3>();
  for (const auto frame : {mavlink::SetpointFrame::kLocalNed, mavlink::SetpointFrame::kBodyNed}) {
    const auto sp = sessionSetpoint(frame, u, att);
    EXPECT_EQ(sp.coordinate_frame, frame == mavlink::SetpointFrame::kLocalNed ? 1 : 8);
    const auto flown = px4VelocitySetpoint(sp, att);
    ASSERT_TRUE(flown);
    EXPECT_LT((flown->head<3>() - want).cwiseAbs().maxCoeff(), 1e-4)
        << common::enumName(frame) << ": flown " << flown->head<3>().transpose() << ", planned "
        << want.transpose();
    EXPECT_NEAR((*flown)[3], u[3], 1e-7);
  }
  // The yaw-frame command sent as BODY_NED without taking the tilt out is flown wrong:
  // the error the two settings remove.
  mavlink::SetPositionTargetLocalNed raw;
  raw.coordinate_frame = mavlink::px4::kFrameBodyNed;
  raw.type_mask = mavlink::px4::kMaskVelocityYawRate;
  raw.vx = 0.6f;
  raw.vy = -0.3f;
  raw.vz = 0.2f;
  EXPECT_GT((px4VelocitySetpoint(raw, att)->head<3>() - want).norm(), 0.1);
}

TEST(Px4Receiver, FlownAsPx4DoesFrameOneAsNedAndOtherFramesOrMasksDropped) {
  const mavlink::Euler att{0.3, -0.2, 2.0};
  mavlink::SetPositionTargetLocalNed sp;
  sp.type_mask = mavlink::px4::kMaskVelocityYawRate;
  sp.vx = 1.0f;
  sp.vy = -0.5f;
  sp.vz = 0.25f;
  sp.yaw_rate = 0.1f;
  sp.coordinate_frame = 1;
  const auto ned = px4VelocitySetpoint(sp, att);
  ASSERT_TRUE(ned);
  EXPECT_EQ(*ned, Eigen::Vector4d(1.0, -0.5, 0.25, 0.1f));  // the attitude does not enter
  sp.coordinate_frame = 9;  // BODY_OFFSET_NED: current PX4 drops it
  EXPECT_FALSE(px4VelocitySetpoint(sp, att));
  sp.coordinate_frame = 8;
  sp.type_mask = 0x0DF8;  // position only
  EXPECT_FALSE(px4VelocitySetpoint(sp, att));
}

TEST(SimDevice, ParsesItsBehaviourKeysAndRejectsUnknownOnes) {
  const Behaviour b = parseSimDevice("sim://?silent_after=3&reject_offboard=1&camera_stall=2,2.5");
  EXPECT_EQ(b.silent_after_s, 3.0);
  EXPECT_TRUE(b.reject_offboard);
  EXPECT_FALSE(b.garbage);
  EXPECT_EQ(b.stall_from_s, 2.0);
  EXPECT_EQ(b.stall_to_s, 2.5);
  EXPECT_TRUE(std::isinf(parseSimDevice("sim://").silent_after_s));
  EXPECT_THROW(parseSimDevice("sim://?silence=3"), std::invalid_argument);
  EXPECT_THROW(parseSimDevice("sim://?silent_after=-1"), std::invalid_argument);
  EXPECT_THROW(parseSimDevice("sim://?camera_stall=3,2"), std::invalid_argument);
  EXPECT_FALSE(isSimDevice("/dev/video0"));
}

TEST(SimDevice, CameraDelayIsMinMaxInMillisecondsAndOneValueIsFixed) {
  const Behaviour b = parseSimDevice("sim://?camera_delay=20,80");
  EXPECT_DOUBLE_EQ(b.delay_min_s, 0.020);
  EXPECT_DOUBLE_EQ(b.delay_max_s, 0.080);
  const Behaviour fixed = parseSimDevice("sim://?camera_delay=50");
  EXPECT_DOUBLE_EQ(fixed.delay_min_s, 0.050);
  EXPECT_DOUBLE_EQ(fixed.delay_max_s, 0.050);
  EXPECT_EQ(parseSimDevice("sim://").delay_max_s, 0.0);
  EXPECT_THROW(parseSimDevice("sim://?camera_delay=80,20"), std::invalid_argument);
  EXPECT_THROW(parseSimDevice("sim://?camera_delay=-5,20"), std::invalid_argument);
  EXPECT_THROW(parseSimDevice("sim://?camera_delay=20,x"), std::invalid_argument);
  EXPECT_THROW(parseSimDevice("sim://?camera_delay="), std::invalid_argument);
}

// The geometric simulator renders no image, so its frames come back not ok, but with the
// camera's timing: GIVEN camera_delay=40,40 at 30 Hz, THEN each frame is stamped with a
// capture instant on the camera's period grid, in order, and handed over no earlier than
// 40 ms after it (a sleep never ends early, so this holds on a loaded machine too).
TEST(SimCameraDelay, AFrameIsStampedWithItsCaptureAndDeliveredTheDelayAfterIt) {
  constexpr double kTs = 1.0 / 30.0;
  sim::SimSettings s;
  s.camera_mode = sim::CameraMode::kGeometric;
  const features::CameraMount mount =
      features::makeMount(features::MountKind::kForward, Eigen::Vector3d(0.1, 0, 0));
  SimWorld world(sim::Simulator(s, features::TargetSettings{}, features::CameraIntrinsics{},
                                mount, kTs),
                 now());
  SimCamera camera(world, kTs, parseSimDevice("sim://?camera_delay=40,40"), 640, 480, 7);
  double last = -1.0;
  for (int k = 0; k < 8; ++k) {
    const std::optional<replay::SourceFrame> f = camera.next();
    const double handed = now();
    ASSERT_TRUE(f);
    const double periods = (f->capture_s - world.t0()) / kTs;
    EXPECT_NEAR(periods, std::round(periods), 1e-6) << "frame " << k;
    EXPECT_GT(f->capture_s, last) << "frame " << k;
    EXPECT_GE(handed - f->capture_s, 0.040) << "frame " << k;
    last = f->capture_s;
  }
}

}  // namespace
}  // namespace tcmpc::sitl
