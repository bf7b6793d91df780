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
