#include "tcmpc/config/config.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

namespace tcmpc::config {
namespace {

std::vector<std::string> errorsOf(const std::string& file, const std::vector<std::string>& set) {
  try {
    loadConfig(file, set);
  } catch (const ConfigError& e) {
    return e.messages();
  }
  return {};
}

std::string writeTemp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

TEST(Config, DefaultsAreValid) { EXPECT_NO_THROW(loadConfig("", {})); }

TEST(Config, MissingFileIsNamed) {
  const auto e = errorsOf("no-such.yaml", {});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("no-such.yaml"), std::string::npos);
}

TEST(Config, UnknownKeyFromSetIsNamed) {
  const auto e = errorsOf("", {"no.such.key=1"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0], "unknown key 'no.such.key'");
  const auto f = errorsOf("", {"sim.no_such=1"});
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0], "unknown key 'sim.no_such'");
}

TEST(Config, RuleViolationNamesKeyValueAndRule) {
  const auto e = errorsOf("", {"sim.dt=-1"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0], "sim.dt = -1: must be in [1e-05, 0.05]");
}

TEST(Config, WrongTypeIsNamed) {
  const auto e = errorsOf("", {"control.mpc.horizon=ten"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0], "control.mpc.horizon = 'ten': must be an integer");
  const auto f = errorsOf("", {"control.mpc.q=[1, 2]"});
  ASSERT_EQ(f.size(), 1u);
  EXPECT_NE(f[0].find("a list of 4 numbers"), std::string::npos);
}

TEST(Config, AListLongerThanTheVectorIsAnError) {
  const auto e = errorsOf("", {"control.mpc.q=[1, 2, 3, 4, 5]"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0], "control.mpc.q = [1, 2, 3, 4, 5]: must be a list of 4 numbers");
}

// kf.max_coast_s: 0 (lost on the first missed frame) or at least one control period.
TEST(Config, MaxCoastIsZeroOrAtLeastOneControlPeriod) {
  EXPECT_EQ(loadConfig("", {"kf.max_coast_s=0"}).kf.filter.max_coast_s, 0.0);
  EXPECT_NO_THROW(loadConfig("", {"control.ts=0.05", "kf.max_coast_s=0.05"}));
  const auto e = errorsOf("", {"control.ts=0.05", "kf.max_coast_s=0.04"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].rfind("kf.max_coast_s = 0.04", 0), 0u) << e[0];
}

TEST(Config, LayersApplyInOrderDefaultsFileThenSet) {
  const std::string path =
      writeTemp("layers.yaml",
                "control:\n  controller: ibvs\n  ibvs:\n    lambda: 0.9\nsim:\n  duration: 7\n");
  const AppConfig c = loadConfig(path, {"sim.duration=3", "control.mpc.q=[1, 2, 3, 4]"});
  EXPECT_EQ(c.control.controller, control::ControllerKind::kIbvs);
  EXPECT_DOUBLE_EQ(c.control.ibvs.lambda, 0.9);
  EXPECT_DOUBLE_EQ(c.sim.duration, 3.0);
  EXPECT_EQ(c.control.mpc.q, Eigen::Vector4d(1, 2, 3, 4));
  EXPECT_DOUBLE_EQ(c.sim.dt, sim::SimSettings{}.dt);  // untouched default
}

TEST(Config, UnknownKeyInFileIsNamedWithItsPath) {
  const std::string path = writeTemp("unknown.yaml", "control:\n  mpc:\n    horizn: 10\n");
  const auto e = errorsOf(path, {});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0], "unknown key 'control.mpc.horizn'");
}

TEST(Config, CorruptYamlIsReportedWithLine) {
  const std::string path = writeTemp("corrupt.yaml", "sim:\n  dt: [0.1,\n");
  const auto e = errorsOf(path, {});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("not valid YAML"), std::string::npos);
}

TEST(Config, EffectiveConfigRoundTripsExactly) {
  AppConfig a = loadConfig("", {"control.ts=0.03333333333333333", "sim.pixel_noise=0.123456789"});
  const std::string text = toYaml(a);
  const std::string path = writeTemp("roundtrip.yaml", text);
  AppConfig b = loadConfig(path, {});
  EXPECT_EQ(toYaml(b), text);
  EXPECT_EQ(b.control.ts, a.control.ts);
  EXPECT_EQ(b.sim.pixel_noise, a.sim.pixel_noise);
}

TEST(Config, CameraXmlIsReadAndMissingCameraIsAnError) {
  const std::string xml = writeTemp("cam.xml", R"(<?xml version="1.0"?>
<root>
  <camera>
    <name>d435</name>
    <image_width>640</image_width>
    <image_height>480</image_height>
    <model>
      <type>perspectiveProjWithoutDistortion</type>
      <px>612.5</px>
      <py>611.0</py>
      <u0>321.0</u0>
      <v0>239.5</v0>
    </model>
  </camera>
</root>
)");
  const AppConfig c =
      loadConfig("", {"camera.calibration_file=" + xml, "camera.calibration_name=d435"});
  EXPECT_DOUBLE_EQ(c.camera.intrinsics.px, 612.5);
  EXPECT_DOUBLE_EQ(c.camera.intrinsics.v0, 239.5);
  const auto e = errorsOf("", {"camera.calibration_file=" + xml, "camera.calibration_name=x"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("no camera 'x'"), std::string::npos);
}

}  // namespace
}  // namespace tcmpc::config

namespace tcmpc::config {
namespace {

TEST(Config, ShippedDefaultYamlIsExactlyTheBuiltInDefaults) {
  // Every key, every value: the file minus its comment header is what the program writes.
  AppConfig builtin = loadConfig("", {});
  std::ifstream in(std::string(TCMPC_SOURCE_DIR) + "/config/default.yaml");
  ASSERT_TRUE(in) << "config/default.yaml missing";
  std::string body, line;
  while (std::getline(in, line))
    if (line.rfind("#", 0) != 0) body += line + "\n";
  EXPECT_EQ(body, toYaml(builtin)) << "regenerate with scripts/write-default-config.sh";
}

TEST(Config, ShippedScenarioFilesLoad) {
  for (const char* f : {"/config/sim_gate_dropout.yaml", "/config/sim_landing.yaml"})
    EXPECT_NO_THROW(loadConfig(std::string(TCMPC_SOURCE_DIR) + f, {})) << f;
}

}  // namespace
}  // namespace tcmpc::config
