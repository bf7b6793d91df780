// A course of gates (sim.course) flown end to end in-process with the geometric camera
// (seconds): config/sim_course.yaml's three gates, each acquired, servoed on and flown
// through in the course's order, with the tag and with the gate's opening as the target.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc {
namespace {

runner::RunSummary flyCourse(const std::string& target) {
  const config::AppConfig cfg =
      config::loadConfig(std::string(TCMPC_SOURCE_DIR) + "/config/sim_course.yaml",
                         {"sim.camera_mode=geometric", "target.kind=" + target});
  runner::RunOptions opt;
  opt.record_timing = false;
  return runner::runSimulation(cfg, opt);
}

class CourseTarget : public ::testing::TestWithParam<std::string> {};

TEST_P(CourseTarget, GivenTheThreeGateCourseWhenFlownThenEveryGateIsCrossedInsideInOrder) {
  const runner::RunSummary s = flyCourse(GetParam());
  const runner::CourseSummary& c = s.course;
  ASSERT_TRUE(c.used);
  ASSERT_EQ(c.gates, 3);
  ASSERT_EQ(c.crossed.size(), 3u);
  ASSERT_EQ(c.time_s.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(c.crossed[static_cast<size_t>(i)]) << "gate " << i;
  EXPECT_EQ(c.gates_crossed, 3);
  // In order: each gate's plane passed after the one before it.
  EXPECT_LT(c.time_s[0], c.time_s[1]);
  EXPECT_LT(c.time_s[1], c.time_s[2]);
  ASSERT_TRUE(c.lap_time_s.has_value());
  EXPECT_EQ(*c.lap_time_s, c.time_s[2]);
  EXPECT_EQ(s.gate_crossed, std::optional<bool>(true));
  EXPECT_TRUE(s.phase_times.done.has_value());  // hovering after the last gate
}

INSTANTIATE_TEST_SUITE_P(BothTargets, CourseTarget, ::testing::Values("apriltag", "gate"));

}  // namespace
}  // namespace tcmpc
