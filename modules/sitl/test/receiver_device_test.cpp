// What PX4's receiver flies for the session's setpoints, the sim:// device string, and a
// client with no autopilot at its address: no simulated autopilot or camera, so this
// program links neither the simulator nor the renderer (sitl_test flies those).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/mavlink/client.h"
#include "tcmpc/mavlink/session.h"
#include "tcmpc/sitl/sitl.h"

namespace tcmpc::sitl {
namespace {

using mavlink::OffboardClient;
using mavlink::SessionFault;
using mavlink::SessionSettings;

double now() { return OffboardClient::now(); }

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

}  // namespace
}  // namespace tcmpc::sitl
