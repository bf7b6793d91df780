#include "tcmpc/config/config.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <utility>

#include "tcmpc/sim/quadrotor.h"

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
  std::ofstream(path, std::ios::binary) << text;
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

TEST(Config, AnEnumValueNotInItsTableNamesKeyValueAndChoices) {
  EXPECT_EQ(errorsOf("", {"control.mpc.input_set=ball"}),
            std::vector<std::string>{
                "control.mpc.input_set = 'ball': must be one of box, speed_polytope"});
  EXPECT_TRUE(errorsOf("", {"control.mpc.input_set=speed_polytope"}).empty());
  EXPECT_EQ(loadConfig("", {}).control.mpc.input_set, control::InputSet::kBox);  // the paper's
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

// ---------------------------------------------------------------------------------------
// Hostile input: every problem is a ConfigError (or, for an unreadable camera file, an
// InputFileError) whose message names the culprit; nothing yaml-cpp or ViSP says leaks.
namespace tcmpc::config {
namespace {

bool has(const std::vector<std::string>& errors, const std::string& part) {
  for (const auto& e : errors)
    if (e.find(part) != std::string::npos) return true;
  return false;
}

std::string joined(const std::vector<std::string>& errors) {
  std::string s;
  for (const auto& e : errors) s += e + "\n";
  return s;
}

struct BadFile {
  const char* name;
  std::string text;
  const char* says;  // part of the one message
};

TEST(HostileConfigFile, EveryMalformedFileIsOneErrorNamingTheFileAndTheProblem) {
  const std::vector<BadFile> cases = {
      {"top_scalar.yaml", "5\n", "the top level is the value '5'"},
      {"top_list.yaml", "- 1\n- 2\n", "the top level is a list [1, 2]"},
      {"top_string.yaml", "hello world\n", "the top level is the value 'hello world'"},
      {"empty.yaml", "", "holds no settings"},
      {"comments.yaml", "# nothing but a comment\n\n", "holds no settings"},
      {"null.yaml", "~\n", "holds no settings"},
      {"two_docs.yaml", "sim:\n  dt: 0.005\n---\nsim:\n  dt: 0.01\n", "holds 2 YAML documents"},
      {"seq_key.yaml", "? [1, 2]\n: 3\n", "line 1: key [1, 2] at the top level is not a string"},
      {"map_key.yaml", "control:\n  ? {a: 1}\n  : 2\n",
       "line 2: key {a: 1} in 'control' is not a string"},
      {"null_key.yaml", "sim:\n  ~: 1\n", "line 2: key ~ in 'sim' is not a string"},
      {"seq_key_deep.yaml", "sim:\n  quad:\n    ? [drag]\n    : 1\n",
       "key [drag] in 'sim.quad' is not a string"},
      {"duplicate.yaml", "sim:\n  dt: 0.005\n  dt: 0.01\n",
       "line 3: 'sim.dt' is given twice (first at line 2)"},
      {"duplicate_section.yaml", "sim:\n  dt: 0.005\nsim:\n  seed: 2\n", "'sim' is given twice"},
      {"nul.yaml", std::string("sim:\n  dt: 0.0\0\0", 15), "control byte 0x00 at line 2"},
      {"escape.yaml", "sim:\n  scenario: \x1b[31mgate\n", "control byte 0x1B at line 2, column 13"},
      {"latin1.yaml", "sim:\n  scenario: caf\xe9\n", "byte 0xE9 at line 2, column 16"},
      {"utf16.yaml", std::string("\xff\xfes\0i\0m\0:\0", 10), "UTF-16 or UTF-32"},
      {"deep.yaml", "sim:\n  dt: " + std::string(5000, '[') + std::string(5000, ']') + "\n",
       "nested too deeply"},
  };
  for (const auto& c : cases) {
    const std::string path = writeTemp("hostile_" + std::string(c.name), c.text);
    const auto e = errorsOf(path, {});
    ASSERT_EQ(e.size(), 1u) << c.name << "\n" << joined(e);
    EXPECT_NE(e[0].find("--config " + path + ": "), std::string::npos) << e[0];
    EXPECT_NE(e[0].find(c.says), std::string::npos) << c.name << ": " << e[0];
  }
}

TEST(HostileConfigFile, RandomBytesAreRejectedWithoutThrowingAnythingElse) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 50; ++trial) {
    std::string bytes(200, '\0');
    for (auto& b : bytes) b = static_cast<char>(rng() & 0xFF);
    const std::string path = writeTemp("random_" + std::to_string(trial) + ".yaml", bytes);
    const auto e = errorsOf(path, {});  // anything but a ConfigError fails the test
    ASSERT_FALSE(e.empty()) << trial;
    EXPECT_NE(e[0].find(path), std::string::npos) << e[0];
  }
}

TEST(HostileConfigFile, FolderAndOversizedFileAreNamed) {
  const auto dir = errorsOf(::testing::TempDir(), {});
  ASSERT_EQ(dir.size(), 1u);
  EXPECT_NE(dir[0].find("is a folder, not a YAML file"), std::string::npos) << dir[0];
  std::string big = "sim:\n  dt: 0.005\n";
  while (big.size() <= kMaxConfigBytes) big += "# " + std::string(78, 'x') + "\n";
  const auto e = errorsOf(writeTemp("big.yaml", big), {});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("is larger than 1 MiB"), std::string::npos) << e[0];
  const auto zero = errorsOf("/dev/zero", {});  // endless: read no further than the cap
  ASSERT_EQ(zero.size(), 1u);
  EXPECT_NE(zero[0].find("--config /dev/zero: is not a YAML text file"), std::string::npos);
}

TEST(HostileConfigFile, Utf8ByteOrderMarkIsAllowedAndTheValuesAreRead) {
  // YAML allows a BOM and editors on Windows write one: it is not an error.
  const std::string path = writeTemp("bom.yaml", "\xef\xbb\xbfsim:\n  dt: 0.004\n");
  EXPECT_DOUBLE_EQ(loadConfig(path, {}).sim.dt, 0.004);
}

TEST(HostileConfigFile, ScalarKeysThatAreNotNamesAreUnknownKeys) {
  // For yaml-cpp every scalar is a string: `1:` is the key "1", reported as unknown.
  const auto e = errorsOf(writeTemp("int_key.yaml", "{1: 2}\n"), {});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0], "unknown key '1'");
  const auto f = errorsOf(writeTemp("int_key_sec.yaml", "sim:\n  1: 2\n"), {});
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0], "unknown key 'sim.1'");
}

TEST(HostileConfigFile, SectionThatIsAValueOrAListIsNamedWithItsValue) {
  EXPECT_EQ(
      errorsOf(writeTemp("sec_scalar.yaml", "control: 5\n"), {}),
      std::vector<std::string>{"control = '5': must be a mapping of keys to values (a section)"});
  EXPECT_EQ(errorsOf(writeTemp("sec_list.yaml", "control: [1, 2]\n"), {}),
            std::vector<std::string>{
                "control = [1, 2]: must be a mapping of keys to values (a section)"});
  EXPECT_TRUE(has(errorsOf(writeTemp("sub_scalar.yaml", "sim:\n  quad: 3\n"), {}),
                  "sim.quad = '3': must be a mapping"));
}

TEST(HostileConfigFile, AliasBombGivesAShortMessage) {
  std::string s = "sim:\n  loss:\n    occlusions: [&a0 [1, 1]";
  for (int i = 1; i < 40; ++i)
    s += ", &a" + std::to_string(i) + " [*a" + std::to_string(i - 1) + ", *a" +
         std::to_string(i - 1) + "]";
  s += "]\n";
  const auto e = errorsOf(writeTemp("bomb.yaml", s), {});  // 2^40 numbers if expanded
  ASSERT_EQ(e.size(), 1u);
  EXPECT_LT(e[0].size(), 200u) << e[0];
  EXPECT_NE(e[0].find("sim.loss.occlusions = [[1, 1], "), std::string::npos) << e[0];
}

TEST(HostileSet, KeysWithEmptyPartsAreRejectedAsTyped) {
  for (const char* s : {"sim..dt=1", ".sim=1", "sim.=1", "sim.dt.=1"}) {
    const auto e = errorsOf("", {s});
    ASSERT_EQ(e.size(), 1u) << s;
    EXPECT_EQ(e[0],
              "--set " + std::string(s) + ": the key has an empty part: keys look like sim.dt");
  }
}

TEST(HostileSet, AKeyInsideAValueNamesTheValue) {
  EXPECT_EQ(errorsOf("", {"sim.dt.x=1"}),
            std::vector<std::string>{"sim.dt = {x: 1}: must be a number"});
  // A later override (here --duration's) cannot go inside a section set to a value.
  EXPECT_EQ(errorsOf("", {"sim=3", "sim.duration=2"}),
            std::vector<std::string>{
                "--set sim.duration=2: 'sim' is '3', not a section, so it has no key 'duration'"});
  EXPECT_EQ(errorsOf("", {"sim=3"}),
            std::vector<std::string>{"sim = '3': must be a mapping of keys to values (a section)"});
}

TEST(HostileSet, ValueProblemsNameKeyAndValue) {
  EXPECT_EQ(errorsOf("", {"sim.dt="}),
            std::vector<std::string>{"sim.dt = (no value): must be a number"});
  EXPECT_TRUE(has(errorsOf("", {"camera.calibration_file="}), "write \"\" for an empty one"));
  EXPECT_EQ(errorsOf("", {"control.mpc.horizon=99999999999"}),
            std::vector<std::string>{"control.mpc.horizon = '99999999999': must be an integer in "
                                     "[-2147483648, 2147483647]"});
  EXPECT_EQ(errorsOf("", {"control.mpc.horizon=1e9"}),
            std::vector<std::string>{"control.mpc.horizon = '1e9': must be an integer"});
  EXPECT_EQ(errorsOf("", {"sim.seed=-1"}), std::vector<std::string>{"sim.seed = -1: must be >= 0"});
  EXPECT_EQ(errorsOf("", {"camera.u0=.nan"}),
            std::vector<std::string>{"camera.u0 = nan: must be a finite number"});
  EXPECT_EQ(errorsOf("", {"sim.dt=1e999"}),
            std::vector<std::string>{"sim.dt = '1e999': must be a number"});
  // The value as given, not rounded to 6 digits next to the bound it breaks.
  EXPECT_EQ(errorsOf("", {"sim.duration=86400.0001"}),
            std::vector<std::string>{"sim.duration = 86400.0001: must be in [0.001, 86400]"});
  EXPECT_EQ(errorsOf("", {"=3"}), std::vector<std::string>{"--set '=3': expected key=value"});
  EXPECT_EQ(errorsOf("", {"a="}), std::vector<std::string>{"unknown key 'a'"});
}

TEST(HostileSet, MappingValuesFollowTheFileRules) {
  EXPECT_EQ(errorsOf("", {"sim={dt: 0.001, dt: 0.002}"}),
            std::vector<std::string>{
                "--set sim={dt: 0.001, dt: 0.002}: 'sim.dt' is given twice: give each key once"});
  EXPECT_TRUE(has(errorsOf("", {"sim={[1]: 2}"}), "key [1] in 'sim' is not a string"));
}

TEST(HostileSet, BytesThatAreNotTextAreShownEscaped) {
  EXPECT_EQ(errorsOf("", {"sim.\xff\x01=1"}),
            std::vector<std::string>{"unknown key 'sim.\\xFF\\x01'"});
}

// Configurations valid key by key that cannot run.

TEST(CrossKeyRules, FrameCountIsCappedAt1e7NamingDurationAndTs) {
  const auto e = errorsOf("", {"control.ts=0.0001", "sim.dt=0.0001", "sim.duration=86400"});
  ASSERT_EQ(e.size(), 1u) << joined(e);
  EXPECT_EQ(e[0],
            "sim.duration = 86400 s with control.ts = 0.0001 s is 8.64e+08 frames: must be at "
            "most 1e+07 frames (memory and time grow with the frame count); shorten "
            "sim.duration or lengthen control.ts");
  // Every duration up to its limit is fine at 100 Hz (8.64e6 frames).
  EXPECT_NO_THROW(loadConfig("", {"control.ts=0.01", "sim.duration=86400"}));
  EXPECT_TRUE(has(errorsOf("", {"sim.duration=0.01"}),
                  "sim.duration = 0.01: must be at least one control period"));
}

TEST(CrossKeyRules, PhysicsStepMustNotExceedTheControlPeriod) {
  const auto e = errorsOf("", {"control.ts=0.01", "sim.dt=0.02"});
  ASSERT_EQ(e.size(), 1u) << joined(e);
  EXPECT_EQ(e[0],
            "sim.dt = 0.02: must not exceed control.ts = 0.01 s (the physics steps at least once "
            "per control period)");
  EXPECT_NO_THROW(loadConfig("", {"control.ts=0.01", "sim.dt=0.01"}));
}

TEST(CrossKeyRules, UnstablePhysicsIsRejectedNamingGainDragAndStep) {
  const auto e = errorsOf("", {"sim.quad.drag=1000"});
  ASSERT_EQ(e.size(), 2u) << joined(e);
  EXPECT_NE(e[0].find("sim.quad.vel_gain_z = 2.5, sim.quad.drag = 1000: (vel_gain_z + drag) * "
                      "physics step = 1002.5 1/s * 0.0047619 s = 4.77381: must be < 1"),
            std::string::npos)
      << e[0];
  EXPECT_NE(e[1].find("sim.quad.vel_gain_xy = 1.8, sim.quad.drag = 1000"), std::string::npos);
  EXPECT_TRUE(has(errorsOf("", {"sim.quad.vel_gain_xy=250"}), "sim.quad.vel_gain_xy = 250"));
  // The step is the one the simulator takes, control.ts / round(control.ts / sim.dt): here
  // 0.01 / 1 = 0.01 s for sim.dt = 0.007, so a gain of 95 /s gives 0.9505 (< 1).
  EXPECT_NO_THROW(loadConfig("", {"control.ts=0.01", "sim.dt=0.007", "sim.quad.vel_gain_z=95"}));
  EXPECT_TRUE(has(errorsOf("", {"control.ts=0.01", "sim.dt=0.007", "sim.quad.vel_gain_z=105"}),
                  "0.01 s = 1.0505: must be < 1"));
}

// GIVEN velocity gains at the edge the rule admits, and drag just past the explicit-Euler
// limit 2 / h it guards against, WHEN a 1 m/s step command is held, THEN the first settles
// on the command and the second diverges.
TEST(CrossKeyRules, TheStabilityBoundSeparatesSettlingFromDivergingPhysics) {
  const double h = 0.005;
  const auto fly = [h](const sim::QuadSettings& s, double* peak) {
    sim::Quadrotor q(s);
    *peak = 0.0;
    for (int i = 0; i < static_cast<int>(10.0 / h) && *peak < 1e6; ++i) {
      q.step(Eigen::Vector4d(1.0, 1.0, 1.0, 0.0), h);
      *peak = std::max(*peak, q.state().v.cwiseAbs().maxCoeff());
    }
    return q.bodyVelocity();
  };
  sim::QuadSettings edge;  // (vel_gain + drag) * h = 0.99 on both loops
  edge.vel_gain_z = 0.99 / h - edge.drag;
  edge.vel_gain_xy = edge.vel_gain_z;
  const std::vector<std::string> at_edge = {
      "sim.dt=0.005", "control.ts=0.005", "sim.quad.vel_gain_z=" + std::to_string(edge.vel_gain_z),
      "sim.quad.vel_gain_xy=" + std::to_string(edge.vel_gain_xy)};
  ASSERT_TRUE(errorsOf("", at_edge).empty()) << joined(errorsOf("", at_edge));
  double peak = 0.0;
  const Eigen::Vector3d v = fly(edge, &peak);
  EXPECT_LT((v - Eigen::Vector3d(1.0, 1.0, 1.0)).cwiseAbs().maxCoeff(), 1e-3) << v.transpose();
  EXPECT_LT(peak, 1.2);  // bounded: the tilt lag alone gives a few per cent of overshoot

  sim::QuadSettings past;
  past.drag = 2.2 / h;
  EXPECT_FALSE(errorsOf("", {"sim.dt=0.005", "control.ts=0.005", "sim.quad.drag=440"}).empty());
  fly(past, &peak);
  EXPECT_GE(peak, 1e6);
}

// With target.kind = gate the desired view is the opening (target.gate_size) at
// target.gate_distance, and a gate too near to fit is refused naming that key.
TEST(CrossKeyRules, AGateTargetsDesiredViewIsTheOpeningAndMustFit) {
  const AppConfig cfg = loadConfig("", {"target.kind=gate"});
  const features::Desired d = features::desiredFor(cfg.target, cfg.camera.mount);
  EXPECT_NEAR(d.tag_size, 1.0, 1e-12);
  EXPECT_NEAR(d.corners[1].x() - d.corners[0].x(), 1.0 / 2.5, 1e-12);
  const auto e = errorsOf("", {"target.kind=gate", "target.gate_distance=0.5"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("target.gate_distance = 0.5: the desired view of the 1 m gate opening"),
            std::string::npos)
      << e[0];
}

TEST(CrossKeyRules, DegenerateDesiredViewNamesTheTargetKeys) {
  const auto e = errorsOf("", {"target.tag_size=1e-300"});
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("target.tag_size = 1e-300, target.desired_distance = 1, "
                      "target.desired_offset = [0, 0]: the desired view of the tag is degenerate"),
            std::string::npos)
      << e[0];
}

TEST(CrossKeyRules, KalmanNoiseThatWouldOverflowItsSquaresIsRejected) {
  EXPECT_EQ(errorsOf("", {"kf.process_noise_std=[1e300, 1, 1, 1]"}),
            std::vector<std::string>{
                "kf.process_noise_std = [1e+300, 1, 1, 1]: must be in [1e-09, 1000]"});
  EXPECT_TRUE(has(errorsOf("", {"kf.initial_std=[1e-300, 1, 1, 1]"}), "kf.initial_std"));
  EXPECT_TRUE(has(errorsOf("", {"kf.velocity_lag_s=[0.5, 0.5, 0.5, 11]"}), "kf.velocity_lag_s"));
  EXPECT_TRUE(has(errorsOf("", {"kf.pixel_noise_std=0"}), "kf.pixel_noise_std"));
  EXPECT_TRUE(has(errorsOf("", {"kf.latency_s=0.6"}), "kf.latency_s"));
  EXPECT_TRUE(has(errorsOf("", {"kf.measurement_noise=ideal"}), "kf.measurement_noise"));
}

// Camera XML.

std::string cameraXml(const std::string& name, const std::string& width, const std::string& height,
                      const std::string& px, const std::string& py, const std::string& u0 = "320") {
  return "<?xml version=\"1.0\"?>\n<root>\n  <camera>\n    <name>" + name +
         "</name>\n    <image_width>" + width + "</image_width>\n    <image_height>" + height +
         "</image_height>\n    <model>\n      <type>perspectiveProjWithoutDistortion</type>\n"
         "      <px>" +
         px + "</px>\n      <py>" + py + "</py>\n      <u0>" + u0 +
         "</u0>\n      <v0>240</v0>\n    </model>\n  </camera>\n</root>\n";
}

std::vector<std::string> xmlErrors(const std::string& path, const std::string& name = "Camera") {
  return errorsOf("", {"camera.calibration_file=" + path, "camera.calibration_name=" + name});
}

// A camera with both models (as ViSP's calibration writes them): the one with distortion,
// its own px..v0 and kdu; the model without distortion alone gives kdu = 0.
TEST(CameraXml, TheDistortionModelGivesItsIntrinsicsAndKdu) {
  const std::string xml = writeTemp("cam_dist.xml", R"(<?xml version="1.0"?>
<root>
  <camera>
    <name>wide</name>
    <image_width>640</image_width>
    <image_height>480</image_height>
    <model>
      <type>perspectiveProjWithoutDistortion</type>
      <px>600</px>
      <py>601</py>
      <u0>320</u0>
      <v0>240</v0>
    </model>
    <model>
      <type>perspectiveProjWithDistortion</type>
      <px>605.5</px>
      <py>606.5</py>
      <u0>318.25</u0>
      <v0>241.75</v0>
      <kud>-0.21</kud>
      <kdu>0.23</kdu>
    </model>
  </camera>
</root>
)");
  const AppConfig c =
      loadConfig("", {"camera.calibration_file=" + xml, "camera.calibration_name=wide"});
  EXPECT_DOUBLE_EQ(c.camera.intrinsics.px, 605.5);
  EXPECT_DOUBLE_EQ(c.camera.intrinsics.py, 606.5);
  EXPECT_DOUBLE_EQ(c.camera.intrinsics.u0, 318.25);
  EXPECT_DOUBLE_EQ(c.camera.intrinsics.v0, 241.75);
  EXPECT_DOUBLE_EQ(c.camera.intrinsics.kdu, 0.23);
  const AppConfig plain = loadConfig(
      "", {"camera.calibration_file=" + xml, "camera.calibration_name=wide", "camera.kdu=0.5"});
  EXPECT_DOUBLE_EQ(plain.camera.intrinsics.kdu, 0.23);  // the file's camera wins
}

TEST(CameraXml, ValuesAreCheckedWithTheRulesOfTheCameraKeysNamingFileFieldValueAndRule) {
  struct Case {
    const char* file;
    std::string xml;
    const char* says;
  };
  const std::vector<Case> cases = {
      {"neg_px.xml", cameraXml("Camera", "640", "480", "-600", "600"),
       "camera 'Camera': px = -600: must be in [10, 100000]"},
      {"small_py.xml", cameraXml("Camera", "640", "480", "600", "5"),
       "camera 'Camera': py = 5: must be in [10, 100000]"},
      {"nan_px.xml", cameraXml("Camera", "640", "480", "nan", "600"),
       "camera 'Camera': px = nan: must be in [10, 100000]"},
      {"inf_py.xml", cameraXml("Camera", "640", "480", "600", "inf"),
       "camera 'Camera': py = inf: must be in [10, 100000]"},
      {"nan_u0.xml", cameraXml("Camera", "640", "480", "600", "600", "nan"),
       "camera 'Camera': u0 = nan: must be a finite number"},
      {"zero_py.xml", cameraXml("Camera", "640", "480", "600", "0"),
       "a camera model has px or py = 0 (or not a number, which ViSP reads as 0): px, py must "
       "be in [10, 100000]"},
      {"text_px.xml", cameraXml("Camera", "640", "480", "six hundred", "600"),
       "line 9: px = 'six hundred': must be a number"},
      {"zero_size.xml", cameraXml("Camera", "0", "0", "600", "600"),
       "camera 'Camera': image_width x image_height = 0x0: must be in [1, 100000]"},
      {"other_size.xml", cameraXml("Camera", "1280", "720", "600", "600"),
       "camera 'Camera' is calibrated for a 1280x720 image, not camera.width x camera.height = "
       "640x480"},
  };
  for (const auto& c : cases) {
    const std::string path = writeTemp(c.file, c.xml);
    const auto e = xmlErrors(path);
    ASSERT_EQ(e.size(), 1u) << c.file << "\n" << joined(e);
    EXPECT_NE(e[0].find("camera.calibration_file = '" + path + "': "), std::string::npos) << e[0];
    EXPECT_NE(e[0].find(c.says), std::string::npos) << c.file << ": " << e[0];
  }
}

TEST(CameraXml, AnUnknownCameraNameListsTheCamerasInTheFile) {
  const std::string path = writeTemp("named.xml", cameraXml("d435", "640", "480", "600", "600"));
  EXPECT_EQ(xmlErrors(path, "t265"),
            std::vector<std::string>{"camera.calibration_name = 't265': no camera 't265' in " +
                                     path + " (it has 'd435')"});
}

TEST(CameraXml, AFileThatCannotBeReadIsAnInputFileErrorNamingIt) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"missing", ""},  // not written
      {"folder", ""},
      {"empty.xml", ""},
      {"text.xml", "not xml at all\n"},
      {"truncated.xml", "<?xml version=\"1.0\"?>\n<root><camera><name>Camera</na"},
      {"other.xml", "<?xml version=\"1.0\"?>\n<robot name=\"x\"/>\n"},
      {"binary.xml", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16)},
  };
  for (const auto& [name, text] : cases) {
    std::string path = ::testing::TempDir() + "input_" + name;
    if (name == "folder") path = ::testing::TempDir();
    if (name != "missing" && name != "folder") path = writeTemp("input_" + name, text);
    try {
      loadConfig("", {"camera.calibration_file=" + path});
      ADD_FAILURE() << name << ": no error";
    } catch (const InputFileError& e) {
      EXPECT_NE(std::string(e.what()).find("camera.calibration_file = '" + path + "': "),
                std::string::npos)
          << e.what();
    }
  }
}

TEST(CameraXml, ViSPPrintsNothingOnSuccessOrFailure) {
  const std::string good = writeTemp("quiet.xml", cameraXml("Camera", "640", "480", "600", "600"));
  const std::string bad = writeTemp("quiet_bad.xml", cameraXml("Camera", "640", "480", "0", "600"));
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  EXPECT_NO_THROW(loadConfig("", {"camera.calibration_file=" + good}));
  EXPECT_THROW(loadConfig("", {"camera.calibration_file=" + bad}), ConfigError);
  EXPECT_THROW(loadConfig("", {"camera.calibration_file=" + good, "camera.calibration_name=x"}),
               ConfigError);
  const std::string out = ::testing::internal::GetCapturedStdout();
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(out, "");
  EXPECT_EQ(err, "");
  std::cout << "";  // the streams work again after the capture
  EXPECT_TRUE(std::cout.good());
}

// Hostile values found by feeding the CLI: each refused at its source, naming its key.

// GIVEN an anchor whose alias is inside it, in a file, in a --set value, in a list,
// WHEN loaded, THEN one error naming the alias path (no stack overflow); an alias of a
// finished node is fine.
TEST(Config, ARecursiveAliasIsRefusedNamingItsPath) {
  const std::string file = writeTemp("recursive.yaml", "sim: &s {duration: 5, self: *s}\n");
  EXPECT_EQ(errorsOf(file, {}),
            std::vector<std::string>{
                "--config " + file +
                ": 'sim.self' is a recursive alias: it repeats a node that holds it (anchored at "
                "line 1); an alias may only repeat a node that is complete before it"});
  const auto set = errorsOf("", {"sim=&s {duration: 5, self: *s}"});
  ASSERT_EQ(set.size(), 1u);
  EXPECT_NE(set[0].find("--set sim=&s {duration: 5, self: *s}: 'sim.self' is a recursive alias"),
            std::string::npos)
      << set[0];
  const auto list = errorsOf(writeTemp("recursive_list.yaml", "sim:\n  dt: &d [1, *d]\n"), {});
  ASSERT_EQ(list.size(), 1u);
  EXPECT_NE(list[0].find("'sim.dt[1]' is a recursive alias"), std::string::npos) << list[0];
  const auto fine = errorsOf(
      writeTemp("alias.yaml", "sim:\n  start_offset: &o [2, 0, 0]\n  quad: {}\n"
                              "control:\n  ts: &t 0.05\nkf:\n  max_coast_s: *t\n"),
      {});
  EXPECT_TRUE(fine.empty()) << fine[0];
}

// GIVEN the limiter's ceilings (5 m/s, 2 rad/s), THEN they are accepted and one ulp above
// is refused with the key, the value and the rule.
TEST(Config, TheLimiterHasCeilingsAMulticopterCanFly) {
  EXPECT_TRUE(errorsOf("", {"limiter.max_speed=5", "limiter.max_yaw_rate=2"}).empty());
  EXPECT_EQ(errorsOf("", {"limiter.max_speed=5.000000000000001"}),
            std::vector<std::string>{"limiter.max_speed = 5.000000000000001: must be in (0, 5]"});
  EXPECT_EQ(errorsOf("", {"limiter.max_yaw_rate=1e9"}),
            std::vector<std::string>{"limiter.max_yaw_rate = 1e+09: must be in (0, 2]"});
  EXPECT_EQ(errorsOf("", {"limiter.max_speed=0"}),
            std::vector<std::string>{"limiter.max_speed = 0: must be in (0, 5]"});
}

// The search turns through the same safety limit as the controller's commands.
TEST(Config, TheSearchYawRateMayNotExceedTheLimiters) {
  EXPECT_TRUE(errorsOf("", {"mission.search_yaw_rate=1"}).empty());
  EXPECT_EQ(errorsOf("", {"mission.search_yaw_rate=1.5"}),
            std::vector<std::string>{"mission.search_yaw_rate = 1.5: must not exceed "
                                     "limiter.max_yaw_rate = 1 rad/s"});
  EXPECT_TRUE(errorsOf("", {"mission.search_yaw_rate=1.5", "limiter.max_yaw_rate=2"}).empty());
}

// GIVEN sim.pixel_noise beyond what the filter may be told (kf.pixel_noise_std <= 100),
// THEN the key the user set is named.
TEST(Config, PixelNoiseIsBoundedWhereItIsSet) {
  EXPECT_TRUE(errorsOf("", {"sim.pixel_noise=100"}).empty());
  EXPECT_EQ(errorsOf("", {"sim.pixel_noise=1e300"}),
            std::vector<std::string>{"sim.pixel_noise = 1e+300: must be in [0, 100]"});
}

// GIVEN a principal point outside the image, in the config or a camera XML, THEN the
// u0 or v0 named (not the desired view it breaks later).
TEST(Config, ThePrincipalPointMustLieInTheImage) {
  EXPECT_EQ(errorsOf("", {"camera.u0=1e308"}),
            std::vector<std::string>{"camera.u0 = 1e+308: must be in [0, camera.width = 640] "
                                     "(the principal point lies in the image)"});
  EXPECT_EQ(errorsOf("", {"camera.height=200"}),
            std::vector<std::string>{"camera.v0 = 240: must be in [0, camera.height = 200] "
                                     "(the principal point lies in the image)"});
  const std::string xml = writeTemp("cam_u0.xml", cameraXml("Camera", "640", "480", "600", "600",
                                                            "-1"));
  EXPECT_EQ(xmlErrors(xml), std::vector<std::string>{
                                "camera.calibration_file = '" + xml +
                                "': camera 'Camera': u0 = -1: must be in [0, image_width = 640] "
                                "(the principal point lies in the image)"});
}

// GIVEN camera XML numbers that ViSP's atoi/atof would read in part or as 0, THEN each is
// named with its line; plain numbers (and nan, which the rules name) pass this check.
TEST(CameraXml, NumbersThatAreNotNumbersAreNamedWithTheirLine) {
  const std::string w = writeTemp("cam_w.xml", cameraXml("Camera", "640x", "480", "600", "600"));
  EXPECT_EQ(xmlErrors(w), std::vector<std::string>{
                              "camera.calibration_file = '" + w +
                              "': line 5: image_width = '640x': must be a whole number of pixels "
                              "(digits only, at most 9)"});
  const std::string px = writeTemp("cam_px.xml", cameraXml("Camera", "640", "480", "6OO", "600"));
  EXPECT_EQ(xmlErrors(px), std::vector<std::string>{"camera.calibration_file = '" + px +
                                                    "': line 9: px = '6OO': must be a number"});
  const std::string ok =
      writeTemp("cam_spaces.xml", cameraXml("Camera", " 640 ", "480", "600.5", "6e2"));
  EXPECT_TRUE(xmlErrors(ok).empty()) << xmlErrors(ok)[0];
}

}  // namespace
}  // namespace tcmpc::config
