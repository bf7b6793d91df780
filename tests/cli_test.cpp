// End-to-end: run build/bin/tcmpc-ibvs as a user would.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cli_jobs.h"
#include "tcmpc/common/error.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

struct Result {
  int exit_code{-1};
  std::string output;  // stdout and stderr
};

// Unique per test: ctest runs the tests of this file in parallel processes.
std::string testName() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return std::string(info->test_suite_name()) + "_" + info->name();
}

// `env` is prepended to the command line (e.g. "VAR=value ").
Result runWithEnv(const std::string& env, const std::string& args) {
  const fs::path log = fs::path(::testing::TempDir()) / ("cli_output_" + testName() + ".txt");
  const std::string cmd = env + std::string(TCMPC_CLI) + " " + args + " >" + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.output = ss.str();
  return r;
}

Result run(const std::string& args) { return runWithEnv("", args); }

// Each line's run, all in one tcmpc-ibvs process (cli_jobs.h): for the tests that check a
// list of bad inputs, each of which would otherwise pay a process start.
std::vector<Result> runEach(const std::vector<std::string>& lines) {
  std::vector<Result> out;
  for (const auto& r : tcmpc::testing::runEachInOneProcess(TCMPC_CLI, lines))
    out.push_back({r.exit_code, r.output});
  return out;
}

fs::path outDir(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / ("tcmpc_cli_" + testName() + "_" + name);
  fs::remove_all(d);
  return d;
}

nlohmann::json summaryOf(const fs::path& dir) {
  return nlohmann::json::parse(slurp(dir / "summary.json"));
}

TEST(Cli, IbvsGeometricConvergesWithin10sKeepsSpeedAndWritesTheThreeFiles) {
  const fs::path d = outDir("ibvs");
  const Result r = run(
      "simulate --controller ibvs --no-kf --camera-mode geometric --seed 1 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(d / "config.yaml"));
  EXPECT_TRUE(fs::exists(d / "steps.csv"));
  const nlohmann::json s = summaryOf(d);
  ASSERT_FALSE(s["convergence_time_s"].is_null()) << s.dump(2);
  EXPECT_LE(s["convergence_time_s"].get<double>(), 10.0);
  EXPECT_LE(s["max_speed"].get<double>(), 1.0 + 1e-9);
  EXPECT_EQ(s["controller"], "ibvs");
}

// Rendered images, detection and control: the same seed gives the same bytes (the
// detector's wall-clock time is the one column that varies: --no-timing zeroes it).
TEST(Cli, SameSeedGivesByteIdenticalSteps) {
  const fs::path a = outDir("det_a"), b = outDir("det_b");
  const std::string cmd = "simulate --controller ibvs --no-kf --seed 7 --duration 5 -q --no-timing";
  ASSERT_EQ(run(cmd + " --out " + a.string()).exit_code, 0);
  ASSERT_EQ(run(cmd + " --out " + b.string()).exit_code, 0);
  const std::string sa = slurp(a / "steps.csv");
  EXPECT_GT(sa.size(), 1000u);
  EXPECT_NE(sa.find(",servo,roi,0.0,1,"), std::string::npos);  // rendered and detected
  EXPECT_EQ(sa, slurp(b / "steps.csv"));
  EXPECT_EQ(slurp(a / "config.yaml"), slurp(b / "config.yaml"));
  EXPECT_EQ(slurp(a / "run.rawlog"), slurp(b / "run.rawlog"));
}

TEST(Cli, EffectiveConfigReproducesTheRun) {
  const fs::path a = outDir("rerun_a"), b = outDir("rerun_b");
  ASSERT_EQ(run("simulate --controller ibvs --no-kf --seed 3 --duration 4 -q --no-timing --set "
                "control.ibvs.lambda=0.9 --out " +
                a.string())
                .exit_code,
            0);
  ASSERT_EQ(run("simulate --no-kf -q --no-timing --config " + (a / "config.yaml").string() +
                " --out " + b.string())
                .exit_code,
            0);
  EXPECT_EQ(slurp(a / "steps.csv"), slurp(b / "steps.csv"));
}

TEST(Cli, DefaultRunIsTcMpcWithKalmanFilterAndPrintsMetrics) {
  const fs::path d = outDir("default");
  const Result r = run("simulate --seed 1 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json s = summaryOf(d);
  EXPECT_EQ(s["controller"], "tcmpc");
  EXPECT_TRUE(s["kf"].get<bool>());
  EXPECT_EQ(s["input_violations"].get<int>(), 0);
  EXPECT_FALSE(s["convergence_time_s"].is_null());
  for (const char* k : {"convergence time", "rmse_error", "rmse_joint", "QP solve"})
    EXPECT_NE(r.output.find(k), std::string::npos) << k;
}

TEST(Cli, NoTimingMakesMpcRunsByteIdenticalIncludingSummary) {
  const fs::path a = outDir("tc_a"), b = outDir("tc_b");
  for (const fs::path& d : {a, b})
    ASSERT_EQ(run("simulate --controller tcmpc --kf --no-timing --seed 4 --duration 6 -q --out " +
                  d.string())
                  .exit_code,
              0);
  EXPECT_EQ(slurp(a / "steps.csv"), slurp(b / "steps.csv"));
  EXPECT_EQ(slurp(a / "summary.json"), slurp(b / "summary.json"));
}

// Frame numbers of the steps.csv rows whose `servoing` column is 1.
std::vector<int> servoingFrames(const fs::path& steps_csv) {
  std::ifstream in(steps_csv);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) header.push_back(c);
  const auto col = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    EXPECT_NE(it, header.end()) << name;
    return static_cast<size_t>(it - header.begin());
  };
  const size_t frame = col("frame"), servoing = col("servoing");
  std::vector<int> frames;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) cells.push_back(c);
    if (cells.size() > std::max(frame, servoing) && cells[servoing] == "1")
      frames.push_back(std::stoi(cells[frame]));
  }
  return frames;
}

// GIVEN tcmpc, which solves one QP on every frame it servoes, WHEN dumping QPs, THEN
// there is one record per servoing frame of steps.csv (same frame numbers, in order),
// each a well-formed problem of the controller's size (4N variables, + 8 slacks when
// softened) whose x satisfies its own constraints.
TEST(Cli, DumpQpWritesOneFeasibleProblemPerServoingFrame) {
  const fs::path d = outDir("dump");
  const fs::path dump = d.string() + "_qp.jsonl";
  ASSERT_EQ(run("simulate --controller tcmpc --duration 1 -q --out " + d.string() + " --dump-qp " +
                dump.string())
                .exit_code,
            0);
  const int n = 4 * 10;  // default control.mpc.horizon = 10
  std::ifstream in(dump);
  std::vector<int> dumped;
  int softened = 0;
  for (std::string line; std::getline(in, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    for (const char* k : {"step", "H", "f", "G", "w", "x", "status", "objective"})
      ASSERT_TRUE(j.contains(k)) << k;
    dumped.push_back(j["step"].get<int>());
    const size_t vars = j["x"].size();
    ASSERT_TRUE(vars == static_cast<size_t>(n) || vars == static_cast<size_t>(n + 8)) << vars;
    softened += vars == static_cast<size_t>(n + 8);
    ASSERT_EQ(j["H"].size(), vars);
    ASSERT_EQ(j["f"].size(), vars);
    ASSERT_EQ(j["G"].size(), j["w"].size());
    ASSERT_GE(j["G"].size(), static_cast<size_t>(16 * 10 + 8));
    for (size_t r = 0; r < j["G"].size(); ++r) {
      ASSERT_EQ(j["G"][r].size(), vars);
      double gx = 0.0;
      for (size_t c = 0; c < vars; ++c) gx += j["G"][r][c].get<double>() * j["x"][c].get<double>();
      ASSERT_LE(gx, j["w"][r].get<double>() + 1e-6) << "step " << dumped.back() << " row " << r;
    }
  }
  EXPECT_GT(dumped.size(), 20u);
  EXPECT_GT(softened, 0);  // the default start is out of the terminal set's reach at first
  EXPECT_EQ(dumped, servoingFrames(d / "steps.csv"));
  EXPECT_EQ(static_cast<int>(dumped.size()), summaryOf(d)["servoing_frames"].get<int>());
}

TEST(Cli, KfAndNoKfExcludeEachOther) {
  EXPECT_EQ(run("simulate --kf --no-kf --out " + outDir("x").string()).exit_code, 2);
}

TEST(Cli, MissingConfigFileExits2NamingIt) {
  const Result r = run("simulate --config no-such.yaml --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("no-such.yaml"), std::string::npos) << r.output;
}

TEST(Cli, UnknownKeyExits2NamingIt) {
  const Result r = run("simulate --set no.such.key=1 --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  // The full dotted key, quoted: "no" alone would also match "unknown".
  EXPECT_NE(r.output.find("unknown key 'no.such.key'"), std::string::npos) << r.output;
}

TEST(Cli, BadValueExits2NamingKeyValueAndRule) {
  const Result r = run("simulate --set sim.dt=-1 --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("sim.dt = -1: must be in [1e-05, 0.05]"), std::string::npos) << r.output;
}

TEST(Cli, UnwritableOutputExits3NamingThePath) {
  const fs::path file = fs::path(::testing::TempDir()) / ("tcmpc_not_a_dir_" + testName());
  std::ofstream(file) << "x";
  const Result r = run("simulate --duration 1 --out " + (file / "sub").string());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.output.find(file.string()), std::string::npos) << r.output;
}

TEST(Cli, DurationShorterThanOneFrameExits2) {
  const Result r = run("simulate --duration 0.01 --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("sim.duration"), std::string::npos) << r.output;
}

TEST(Cli, TagNeverInViewIsReportedAndTheVehicleHovers) {
  const fs::path d = outDir("blind");
  const Result r = run("simulate --duration 2 --set sim.start_yaw_deg=180 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("never detected"), std::string::npos) << r.output;
  const nlohmann::json s = summaryOf(d);
  EXPECT_EQ(s["detected_frames"].get<int>(), 0);
  EXPECT_EQ(s["max_speed"].is_null() ? 0.0 : s["max_speed"].get<double>(), 0.0);
}

TEST(Cli, UnknownControllerNameExits2) {
  const Result r = run("simulate --controller pid --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("controller"), std::string::npos) << r.output;
}

TEST(Cli, HelpExplainsFlagsWithUnits) {
  const Result r = run("simulate --help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* s : {"--controller", "--seed", "--duration", "--set", "--out", "--kf"})
    EXPECT_NE(r.output.find(s), std::string::npos) << s;
  EXPECT_NE(r.output.find(", s"), std::string::npos);  // durations carry their unit
}

// ---------------------------------------------------------------------------------------
// Hostile input: exit 2 (usage, config) or 3 (input file, output), a message of our own
// that names the culprit, never a crash or what a library says.

// One shell word: the paths below hold spaces, quotes or bytes that are not UTF-8.
std::string q(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

fs::path writeFile(const std::string& name, const std::string& bytes) {
  const fs::path p = fs::path(::testing::TempDir()) / ("tcmpc_cli_" + testName() + "_" + name);
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

// What must never reach the user: a crash, an uncaught exception, yaml-cpp's, iostream's
// or ViSP's own words.
void expectOwnMessage(const Result& r, const std::string& context) {
  for (const char* raw :
       {"terminate called", "what():", "yaml-cpp", "bad conversion", "basic_filebuf", "bad_alloc",
        "operator[] call on a scalar", "Found camera with name", "Camera parameter"})
    EXPECT_EQ(r.output.find(raw), std::string::npos) << context << ": " << r.output;
}

TEST(Cli, MalformedConfigFilesExit2NamingTheFileAndWhatIsWrong) {
  struct Case {
    const char* name;
    std::string text;
    const char* says;
  };
  const std::vector<Case> cases = {
      {"scalar.yaml", "5\n", "the top level is the value '5'"},
      {"list.yaml", "- sim\n- control\n", "the top level is a list"},
      {"seq_key.yaml", "? [1, 2]\n: 3\n", "key [1, 2] at the top level is not a string"},
      {"seq_key_in_section.yaml", "control:\n  ? [1, 2]\n  : 3\n",
       "key [1, 2] in 'control' is not a string"},
      {"map_key.yaml", "sim:\n  ? {a: 1}\n  : 2\n", "key {a: 1} in 'sim' is not a string"},
      {"empty.yaml", "", "holds no settings"},
      {"comment.yaml", "# all commented out\n", "holds no settings"},
      {"nul.yaml", std::string("sim:\0\0\0", 7), "is not a YAML text file"},
      {"latin1.yaml", "sim:\n  scenario: \xe9t\xe9\n", "is not a YAML text file (byte 0xE9"},
      {"utf16.yaml", std::string("\xff\xfes\0i\0m\0", 8), "UTF-16"},
      {"two_docs.yaml", "sim: {}\n---\nsim: {}\n", "holds 2 YAML documents"},
      {"duplicate.yaml", "sim:\n  seed: 1\n  seed: 2\n", "'sim.seed' is given twice"},
      {"deep.yaml", "sim:\n  dt: " + std::string(3000, '[') + std::string(3000, ']') + "\n",
       "nested too deeply"},
  };
  std::vector<std::string> files;
  for (const auto& c : cases) files.push_back(writeFile(c.name, c.text).string());
  files.push_back(::testing::TempDir());  // a folder
  files.push_back("/dev/zero");
  std::vector<std::string> lines;
  for (const std::string& f : files)
    lines.push_back("simulate --config " + q(f) + " --out " + outDir("x").string());
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < files.size(); ++i) {
    const Result& r = results[i];
    const std::string& f = files[i];
    EXPECT_EQ(r.exit_code, 2) << f << ": " << r.output;
    EXPECT_NE(r.output.find("--config " + f + ": "), std::string::npos) << r.output;
    if (i < cases.size()) {
      EXPECT_NE(r.output.find(cases[i].says), std::string::npos) << f << ": " << r.output;
    }
    expectOwnMessage(r, f);
  }
}

TEST(Cli, NestedSectionThatIsNotAMappingExits2NamingIt) {
  const std::vector<std::string> texts = {"control: 5\n", "control: [1, 2]\n",
                                          "sim:\n  quad: fast\n"};
  std::vector<std::string> lines;
  for (size_t i = 0; i < texts.size(); ++i)
    lines.push_back("simulate --config " +
                    q(writeFile("sec" + std::to_string(i) + ".yaml", texts[i]).string()) +
                    " --out " + outDir("x").string());
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < texts.size(); ++i) {
    const Result& r = results[i];
    const std::string& text = texts[i];
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("must be a mapping of keys to values (a section)"), std::string::npos)
        << r.output;
    expectOwnMessage(r, text);
  }
}

TEST(Cli, ConfigWithAUtf8ByteOrderMarkIsReadAsUsual) {
  const fs::path d = outDir("bom");
  const fs::path f = writeFile("bom.yaml", "\xef\xbb\xbfsim:\n  dt: 0.004\n");
  const Result r =
      run("simulate -q --duration 1 --config " + q(f.string()) + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(slurp(d / "config.yaml").find("  dt: 0.004  # s"), std::string::npos);
}

TEST(Cli, HostileSetValuesExit2NamingTheKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"=3", "--set '=3': expected key=value"},
      {"a=", "unknown key 'a'"},
      {"sim..dt=1", "--set sim..dt=1: the key has an empty part"},
      {"sim.=1", "--set sim.=1: the key has an empty part"},
      {"sim.dt=", "sim.dt = (no value): must be a number"},
      {"sim=3", "sim = '3': must be a mapping of keys to values (a section)"},
      {"sim=3 --duration 2", "--set sim.duration=2: 'sim' is '3', not a section"},
      {"control.mpc.horizon=1e9", "control.mpc.horizon = '1e9': must be an integer"},
      {"control.mpc.horizon=99999999999",
       "control.mpc.horizon = '99999999999': must be an integer"},
      {"control.mpc.horizon=61", "control.mpc.horizon = 61: must be in [1, 60]"},
      {"sim.seed=-1", "sim.seed = -1: must be >= 0"},
      {"sim.dt=.nan", "sim.dt = nan: must be in [1e-05, 0.05]"},
      {"sim.dt=1e999", "sim.dt = '1e999': must be a number"},
      {"camera.u0=-.inf", "camera.u0 = -inf: must be a finite number"},
      {"sim={dt: 1, dt: 2}", "'sim.dt' is given twice"},
      {"sim.\x01=1", "unknown key 'sim.\\x01'"},
  };
  std::vector<std::string> lines;
  for (const auto& [set, says] : cases) {
    const size_t flag = set.find(" --");  // a flag after the value, as the user wrote it
    const std::string args =
        flag == std::string::npos ? q(set) : q(set.substr(0, flag)) + set.substr(flag);
    lines.push_back("simulate --set " + args + " --out " + outDir("x").string());
  }
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < cases.size(); ++i) {
    const auto& [set, says] = cases[i];
    const Result& r = results[i];
    EXPECT_EQ(r.exit_code, 2) << set << ": " << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << set << ": " << r.output;
    expectOwnMessage(r, set);
  }
}

TEST(Cli, NonFiniteFlagValuesAreNamedWithTheRule) {
  const std::vector<std::string> values = {"nan", "inf", "-inf"};
  std::vector<std::string> lines;
  for (const std::string& v : values)
    lines.push_back("simulate --duration " + v + " --out " + outDir("x").string());
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < values.size(); ++i) {
    const Result& r = results[i];
    const std::string& v = values[i];
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find(std::string("sim.duration = ") + v + ": must be in [0.001, 86400]"),
              std::string::npos)
        << r.output;
  }
}

std::string cameraXml(const std::string& width, const std::string& px, const std::string& py) {
  return "<?xml version=\"1.0\"?>\n<root>\n  <camera>\n    <name>Camera</name>\n"
         "    <image_width>" +
         width +
         "</image_width>\n    <image_height>480</image_height>\n"
         "    <model>\n      <type>perspectiveProjWithoutDistortion</type>\n      <px>" +
         px + "</px>\n      <py>" + py +
         "</py>\n      <u0>320</u0>\n      <v0>240</v0>\n"
         "    </model>\n  </camera>\n</root>\n";
}

TEST(Cli, CameraXmlWithAValueBreakingARuleExits2NamingFileFieldValueAndRule) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {cameraXml("640", "-600", "600"), "px = -600: must be in [10, 100000]"},
      {cameraXml("640", "600", "nan"), "py = nan: must be in [10, 100000]"},
      {cameraXml("640", "0", "600"), "px or py = 0"},
      {cameraXml("0", "600", "600"), "image_width x image_height = 0x480: must be in [1, 100000]"},
  };
  std::vector<fs::path> files;
  std::vector<std::string> lines;
  for (size_t i = 0; i < cases.size(); ++i) {
    files.push_back(writeFile("cam" + std::to_string(i) + ".xml", cases[i].first));
    lines.push_back("simulate --set camera.calibration_file=" + q(files[i].string()) +
                    " --out " + outDir("x").string());
  }
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < cases.size(); ++i) {
    const fs::path& f = files[i];
    const std::string& says = cases[i].second;
    const Result& r = results[i];
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("camera.calibration_file = '" + f.string() + "': "), std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << r.output;
    expectOwnMessage(r, says);
  }
}

TEST(Cli, CameraXmlThatCannotBeReadExits3NamingIt) {
  const std::vector<fs::path> files = {
      fs::path(::testing::TempDir()) / "tcmpc_no_such_camera.xml",
      fs::path(::testing::TempDir()),
      writeFile("empty.xml", ""),
      writeFile("text.xml", "fx = 600\n"),
      writeFile("cut.xml", cameraXml("640", "600", "600").substr(0, 90)),
  };
  std::vector<std::string> lines;
  for (const auto& f : files)
    lines.push_back("simulate --set camera.calibration_file=" + q(f.string()) + " --out " +
                    outDir("x").string());
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < files.size(); ++i) {
    const fs::path& f = files[i];
    const Result& r = results[i];
    EXPECT_EQ(r.exit_code, 3) << f << ": " << r.output;
    EXPECT_NE(r.output.find("camera.calibration_file = '" + f.string() + "': "), std::string::npos)
        << r.output;
    expectOwnMessage(r, f.string());
  }
}

TEST(Cli, ViSPSaysNothingAndQuietRunsPrintNothing) {
  const fs::path f = writeFile("good.xml", cameraXml("640", "600", "600"));
  const Result quiet =
      run("simulate -q --duration 1 --set camera.calibration_file=" + q(f.string()) + " --out " +
          outDir("q").string());
  ASSERT_EQ(quiet.exit_code, 0) << quiet.output;
  EXPECT_EQ(quiet.output, "");
  const Result loud = run("simulate --duration 1 --set camera.calibration_file=" + q(f.string()) +
                          " --out " + outDir("l").string());
  ASSERT_EQ(loud.exit_code, 0) << loud.output;
  EXPECT_EQ(loud.output.rfind("tcmpc-ibvs simulate: ", 0), 0u) << loud.output;  // first line ours
  const Result wrong = run("simulate -q --set camera.calibration_file=" + q(f.string()) +
                           " --set camera.calibration_name=d435 --out " + outDir("w").string());
  EXPECT_EQ(wrong.exit_code, 2);
  EXPECT_EQ(wrong.output, "config error: camera.calibration_name = 'd435': no camera 'd435' in " +
                              f.string() + " (it has 'Camera')\n");
}

// --help prints the exit-code table from the code (exit_codes_test checks the documents'
// tables against the same rows).
TEST(Cli, HelpPrintsTheExitCodeTable) {
  const Result help = run("--help");
  ASSERT_EQ(help.exit_code, 0);
  // The help wraps lines; compare with every run of white space as one space.
  const auto flat = [](std::string t) { return std::regex_replace(t, std::regex("\\s+"), " "); };
  const std::string h = flat(help.output);
  for (const auto& row : tcmpc::common::kExitCodes) {
    const std::string line = flat(std::to_string(row.code) + " " + std::string(row.name) + ": " +
                                  std::string(row.meaning));
    EXPECT_NE(h.find(line), std::string::npos) << "--help lacks: " << line << "\n" << help.output;
  }
}

// The run commands share --config and --out: an empty value (an unset shell variable) is a
// usage error in each, before any input, device or link is opened.
TEST(Cli, EmptyConfigOrOutIsAUsageErrorInEveryRunCommand) {
  const fs::path d = outDir("empty");
  const std::string in = " --input " + (d / "no_such_input").string();
  const std::vector<std::string> commands{"simulate --duration 1", "replay" + in,
                                          "live --device sim:// --dry-run --duration 1",
                                          "live --device /dev/video99 --px4 udp://127.0.0.1:9"};
  for (const std::string& cmd : commands) {
    const Result c = run(cmd + " --config '' --out " + d.string());
    EXPECT_EQ(c.exit_code, 2) << cmd << ": " << c.output;
    EXPECT_EQ(c.output, "error: --config: must name a file\n") << cmd;
    const Result o = run(cmd + " --out ''");
    EXPECT_EQ(o.exit_code, 2) << cmd << ": " << o.output;
    EXPECT_EQ(o.output, "error: --out: must name a folder\n") << cmd;
  }
  EXPECT_FALSE(fs::exists(d));  // nothing was written
}

TEST(Cli, RunsThatWouldDivergeOrExhaustMemoryAreRefusedUpFront) {
  const fs::path refused = outDir("refused");
  const Result frames =
      run("simulate --set control.ts=0.0001 --set sim.dt=0.0001 --duration "
          "86400 --out " +
          refused.string());
  EXPECT_EQ(frames.exit_code, 2) << frames.output;
  EXPECT_NE(frames.output.find("sim.duration = 86400 s with control.ts = 0.0001 s is 8.64e+08 "
                               "frames: must be at most 1e+07 frames"),
            std::string::npos)
      << frames.output;
  EXPECT_FALSE(fs::exists(refused / "steps.csv"));  // refused up front, not attempted
  const Result drag = run("simulate --set sim.quad.drag=1000 --out " + outDir("x").string());
  EXPECT_EQ(drag.exit_code, 2) << drag.output;
  EXPECT_NE(drag.output.find("sim.quad.vel_gain_z = 2.5, sim.quad.drag = 1000: "),
            std::string::npos)
      << drag.output;
  const Result dt = run("simulate --set control.ts=0.0001 --out " + outDir("x").string());
  EXPECT_EQ(dt.exit_code, 2) << dt.output;
  EXPECT_NE(dt.output.find("sim.dt = 0.005: must not exceed control.ts = 0.0001 s"),
            std::string::npos)
      << dt.output;
  const Result kf =
      run("simulate --set kf.process_noise_std=[1e300,1,1,1] --out " + outDir("x").string());
  EXPECT_EQ(kf.exit_code, 2) << kf.output;
  EXPECT_NE(kf.output.find("kf.process_noise_std = [1e+300, 1, 1, 1]"), std::string::npos);
}

TEST(Cli, NeverDetectedTagPrintsNoNanOrInfAnywhere) {
  // The same class three ways: facing away, far away, hidden the whole run.
  const std::regex non_finite("\\b-?(nan|inf|infinity)\\b", std::regex::icase);
  for (const char* set :
       {"sim.start_yaw_deg=180", "sim.start_offset=[1e6,0,0]", "sim.loss.occlusions=[0,100]"}) {
    const fs::path d = outDir("blind");
    const Result r =
        run(std::string("simulate --duration 2 --set ") + q(set) + " --out " + d.string());
    ASSERT_EQ(r.exit_code, 0) << set << ": " << r.output;
    EXPECT_FALSE(std::regex_search(r.output, non_finite)) << set << ":\n" << r.output;
    const std::string json = slurp(d / "summary.json");
    EXPECT_FALSE(std::regex_search(json, non_finite)) << set << ":\n" << json;
    const nlohmann::json s = nlohmann::json::parse(json);
    EXPECT_EQ(s["detected_frames"].get<int>(), 0) << set;
    for (const char* k : {"rmse_error", "rmse_joint", "convergence_time_s", "final_error_norm"})
      EXPECT_TRUE(s[k].is_null() || std::isfinite(s[k].get<double>())) << set << " " << k;
  }
}

TEST(Cli, HostileOutputPathsAreNamed) {
  const fs::path file = writeFile("a_file", "x");
  for (const std::string& out : {std::string("/dev/null"), file.string()}) {
    const Result r = run("simulate --duration 1 --out " + q(out));
    EXPECT_EQ(r.exit_code, 3) << out << ": " << r.output;
    EXPECT_NE(r.output.find(out), std::string::npos) << r.output;
  }
  const fs::path d = outDir("dump");
  const fs::path missing = fs::path(::testing::TempDir()) / "tcmpc_no_such_dir" / "qp.jsonl";
  const Result nodir =
      run("simulate --duration 1 --out " + d.string() + " --dump-qp " + q(missing.string()));
  EXPECT_EQ(nodir.exit_code, 3) << nodir.output;
  EXPECT_NE(nodir.output.find(missing.string()), std::string::npos) << nodir.output;
  EXPECT_FALSE(fs::exists(d / "steps.csv"));  // nothing written before the failure
  // The dump must not overwrite the run's own files.
  const Result clash = run("simulate --duration 1 --out " + d.string() + " --dump-qp " +
                           (d / "." / "steps.csv").string());
  EXPECT_EQ(clash.exit_code, 2) << clash.output;
  EXPECT_NE(clash.output.find("is the run's own steps.csv"), std::string::npos) << clash.output;
  // An empty value (an unset shell variable) is not "no file".
  for (const char* flag : {"--config", "--dump-qp"}) {
    const Result r = run(std::string("simulate --duration 1 ") + flag + " '' --out " + d.string());
    EXPECT_EQ(r.exit_code, 2) << flag << ": " << r.output;
    EXPECT_NE(r.output.find(std::string("error: ") + flag + ": must name a file"),
              std::string::npos)
        << r.output;
  }
}

TEST(Cli, PathsThatAreNotUtf8Work) {
  const fs::path d = outDir("\xff\xfe odd name");
  const Result ok = run("simulate -q --duration 1 --out " + q(d.string()));
  ASSERT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_TRUE(fs::exists(d / "summary.json"));
  const fs::path config = d / "config.yaml";
  const fs::path again = outDir("\xff\xfe odd name again");
  EXPECT_EQ(
      run("simulate -q --duration 1 --config " + q(config.string()) + " --out " + q(again.string()))
          .exit_code,
      0);
  // Into its own folder the rerun would remove the config it reads: refused, naming both.
  const Result own =
      run("simulate -q --duration 1 --config " + q(config.string()) + " --out " + q(d.string()));
  EXPECT_EQ(own.exit_code, 2) << own.output;
  EXPECT_NE(own.output.find("holds the input"), std::string::npos) << own.output;
  const Result missing = run("simulate --config " + q(::testing::TempDir() + "\xff.yaml") +
                             " --out " + outDir("x").string());
  EXPECT_EQ(missing.exit_code, 2) << missing.output;
  EXPECT_NE(missing.output.find("\\xFF.yaml: cannot open the file (no such file)"),
            std::string::npos)
      << missing.output;
}

// Without an EGL display the rendered camera cannot start: exit 3 with what to do; the
// geometric camera needs none. (The glvnd loader finds no EGL vendor here.)
TEST(Cli, NoEglDisplayExits3SayingWhatToInstallAndGeometricStillRuns) {
  const fs::path d = outDir("no_egl");
  const std::string no_egl = "__EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent.json ";
  const Result r = runWithEnv(no_egl, "simulate --duration 1 --out " + d.string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("no usable EGL device was found"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--camera-mode geometric"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("Call stack"), std::string::npos) << r.output;
  EXPECT_EQ(
      runWithEnv(no_egl, "simulate -q --duration 1 --camera-mode geometric --out " + d.string())
          .exit_code,
      0);
}

// A target id the tag family does not have is a config error naming the key, in either
// camera mode (the geometric camera would otherwise fly a tag no detector could find).
TEST(Cli, ATagIdOutsideTheFamilyIsAConfigErrorNamingTheKey) {
  for (const char* mode : {"render", "geometric"}) {
    const Result r = run(std::string("simulate --camera-mode ") + mode +
                         " --set target.tag_id=9999 --out " + outDir("tag_id").string());
    EXPECT_EQ(r.exit_code, 2) << mode << ": " << r.output;
    EXPECT_NE(r.output.find("config error: target.tag_id = 9999: no such tag in "
                            "detection.family tag36h11 (ids 0..586"),
              std::string::npos)
        << r.output;
  }
}

// --save-images with the geometric camera has nothing to save: a usage error, not an
// empty run_Images/ folder.
TEST(Cli, SaveImagesWithTheGeometricCameraIsAUsageError) {
  const fs::path d = outDir("save_geometric");
  const Result r = run("simulate --camera-mode geometric --save-images --out " + d.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--save-images: the geometric camera makes no images"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(d / "run_Images"));
}

// The program checks its command line and configuration before it loads the flight engine
// (app/engine.h), and a run without an engine it can load stops with the internal-error
// code naming the library. Here the program is copied alone into a folder, then beside a
// library that is not an engine.
TEST(Cli, WithoutItsEngineHelpUsageAndConfigErrorsStillAnswerAndARunExits70NamingTheLibrary) {
  const fs::path dir = outDir("no_engine");
  fs::create_directories(dir);
  const fs::path program = dir / "tcmpc-ibvs";
  fs::copy_file(TCMPC_CLI, program);
  const auto runCopy = [&](const std::string& args) {
    const fs::path log = dir / "output.txt";
    const int status =
        std::system((program.string() + " " + args + " >" + log.string() + " 2>&1").c_str());
    return Result{WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(log)};
  };
  EXPECT_EQ(runCopy("--help").exit_code, 0);
  EXPECT_EQ(runCopy("simulate --no-such-flag").exit_code, 2);
  const Result config = runCopy("simulate --set sim.dt=-1");
  EXPECT_EQ(config.exit_code, 2) << config.output;
  EXPECT_NE(config.output.find("config error: sim.dt"), std::string::npos) << config.output;

  const std::string run = "simulate --camera-mode geometric -q --out " + (dir / "run").string();
  const Result missing = runCopy(run);
  EXPECT_EQ(missing.exit_code, 70) << missing.output;
  EXPECT_NE(missing.output.find("cannot load the flight engine " +
                                (dir / "libtcmpc-ibvs-engine.so").string()),
            std::string::npos)
      << missing.output;

  // A compare worker loads the engine with its first job that runs: its usage and config
  // errors answer without one, the run after them is the one that needs it.
  const auto jobs = tcmpc::testing::runEachInOneProcess(
      program.string(), {"simulate --no-such-flag", "simulate --set sim.dt=-1", run});
  ASSERT_EQ(jobs.size(), 3u);
  EXPECT_EQ(jobs[0].exit_code, 2) << jobs[0].output;
  EXPECT_EQ(jobs[1].exit_code, 2) << jobs[1].output;
  EXPECT_EQ(jobs[2].exit_code, 70) << jobs[2].output;

  // A shared library of the right name without the entry point: the same exit, and why.
  fs::copy_file(fs::path(TCMPC_CLI).parent_path() / "libtcmpc-ibvs-engine.so",
                dir / "libtcmpc-ibvs-engine.so.real");
  fs::path other;  // this test's own libstdc++, from its memory map
  std::istringstream maps(slurp("/proc/self/maps"));
  for (std::string line; other.empty() && std::getline(maps, line);)
    if (line.find("/libstdc++.so") != std::string::npos) other = line.substr(line.find('/'));
  ASSERT_FALSE(other.empty()) << "no libstdc++ in /proc/self/maps to stand in for the engine";
  fs::copy_file(other, dir / "libtcmpc-ibvs-engine.so");
  const Result wrong = runCopy(run);
  EXPECT_EQ(wrong.exit_code, 70) << wrong.output;
  EXPECT_NE(wrong.output.find("no entry point tcmpc_ibvs_engine"), std::string::npos)
      << wrong.output;

  // With the real engine beside it, the copy flies.
  fs::rename(dir / "libtcmpc-ibvs-engine.so.real", dir / "libtcmpc-ibvs-engine.so");
  const Result flies = runCopy(run);
  EXPECT_EQ(flies.exit_code, 0) << flies.output;
  EXPECT_TRUE(fs::exists(dir / "run" / "summary.json"));
}

// ---- replay ----

// The steps.csv columns `z_*` (measured features) and `u_*` (commands) of a run folder.
std::vector<std::vector<double>> zAndU(const fs::path& dir) {
  const auto rows = tcmpc::testing::lines(slurp(dir / "steps.csv"));
  const auto names = tcmpc::testing::csvFields(rows.at(0));
  std::vector<size_t> cols;
  for (const char* n : {"z_xn", "z_yn", "z_an", "z_theta", "u_vx", "u_vy", "u_vz", "u_wz"})
    cols.push_back(static_cast<size_t>(std::find(names.begin(), names.end(), n) - names.begin()));
  std::vector<std::vector<double>> out;
  for (size_t r = 1; r < rows.size(); ++r) {
    const auto f = tcmpc::testing::csvFields(rows[r]);
    std::vector<double> v;
    for (size_t c : cols) v.push_back(f.at(c).empty() ? std::nan("") : std::stod(f.at(c)));
    out.push_back(v);
  }
  return out;
}

void expectSameZAndU(const fs::path& a, const fs::path& b) {
  const auto x = zAndU(a), y = zAndU(b);
  ASSERT_EQ(x.size(), y.size());
  ASSERT_GT(x.size(), 10u);
  for (size_t r = 0; r < x.size(); ++r)
    for (size_t c = 0; c < x[r].size(); ++c) {
      if (std::isnan(x[r][c]) || std::isnan(y[r][c])) {
        EXPECT_EQ(std::isnan(x[r][c]), std::isnan(y[r][c])) << "row " << r << " col " << c;
        continue;
      }
      // The features agree to rounding. The commands too, within 1e-6: replay's filter
      // predicts over the recorded stamps (MRPT's clock has 100 ns steps, timestamps.txt
      // 1 ns), simulate's over exactly control.ts (measured: 3.6e-9 at most).
      EXPECT_NEAR(x[r][c], y[r][c], c < 4 ? 1e-9 : 1e-6) << "row " << r << " col " << c;
    }
}

// Round trip (acceptance): simulate --save-images, then replay its rawlog (the
// rawlog carries the timestamps, the intrinsics and the attitude the virtual camera
// levels with) and its PNG folder (its timestamps.txt and --camera config.yaml; no attitude, so
// both sides run without the virtual camera): the same features and the same commands, frame by
// frame (mission off: the replay has no mission to override the commands).
TEST(Replay, ARecordedSimulationReplaysToTheSameFeaturesAndCommands) {
  const fs::path sim = outDir("sim"), rl = outDir("rawlog");
  ASSERT_EQ(run("simulate -q --no-timing --duration 3 --save-images --set mission.enabled=false "
                "--out " +
                sim.string())
                .exit_code,
            0);
  const Result r = run("replay -q --no-timing --input " + (sim / "run.rawlog").string() +
                       " --out " + rl.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  expectSameZAndU(sim, rl);
  const nlohmann::json s = summaryOf(rl);
  EXPECT_EQ(s["kf_input"], "flown");  // the rawlog's own commands
  EXPECT_EQ(s["frames_read"], 90);
  EXPECT_EQ(s["frames_skipped"], 0);
  EXPECT_EQ(s["detection_rate"], 1.0);

  // An image folder carries no commands: its replay's filter predicts without them
  // (kf_input none), so the folder round trip compares the runs without the filter.
  const fs::path sim2 = outDir("sim_level"), folder = outDir("folder");
  ASSERT_EQ(run("simulate -q --no-timing --duration 3 --save-images --set mission.enabled=false "
                "--set features.virtual_camera=false --set kf.enabled=false --out " +
                sim2.string())
                .exit_code,
            0);
  const Result f =
      run("replay -q --no-timing --set features.virtual_camera=false --set kf.enabled=false "
          "--camera " +
          (sim2 / "config.yaml").string() + " --input " + (sim2 / "run_Images").string() +
          " --out " + folder.string());
  ASSERT_EQ(f.exit_code, 0) << f.output;
  expectSameZAndU(sim2, folder);
}

// The same round trip with the gate detector (no tag in the scene): replay --target gate
// finds the same openings in the recorded images as the flight did, so the features and
// the commands agree frame by frame.
TEST(Replay, ARecordedGateFlightReplaysWithTheGateDetectorToTheSameFeatures) {
  const fs::path sim = outDir("sim_gate"), rl = outDir("rawlog_gate");
  ASSERT_EQ(run("simulate -q --no-timing --duration 3 --save-images --set mission.enabled=false "
                "--target gate --set sim.gate.tag=false --out " +
                sim.string())
                .exit_code,
            0);
  const Result r = run("replay -q --no-timing --target gate --input " +
                       (sim / "run.rawlog").string() + " --out " + rl.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json flown = summaryOf(sim), replayed = summaryOf(rl);
  ASSERT_GT(flown["detected_frames"].get<int>(), 0);  // the comparison has openings in it
  EXPECT_EQ(replayed["detected_frames"], flown["detected_frames"]);
  EXPECT_EQ(replayed["target"], "gate");
  expectSameZAndU(sim, rl);
}

// Bad input: each a clear message and exit 3 (or 2 for a bad option), never a crash.
TEST(Replay, BadInputExits3WithWhatIsWrong) {
  const fs::path d = outDir("bad");
  fs::create_directories(d / "empty");
  const fs::path sim = outDir("sim");
  ASSERT_EQ(
      run("simulate -q --no-timing --duration 1 --save-images --out " + sim.string()).exit_code, 0);
  // Each list of command lines in one process (cli_jobs.h): args -> what the message says.
  const auto expect3 = [&](const std::vector<std::pair<std::string, std::string>>& cases) {
    std::vector<std::string> lines;
    for (const auto& [args, says] : cases)
      lines.push_back("replay -q --out " + (d / "out").string() + " " + args);
    const std::vector<Result> results = runEach(lines);
    for (size_t i = 0; i < cases.size(); ++i) {
      EXPECT_EQ(results[i].exit_code, 3) << cases[i].first << "\n" << results[i].output;
      EXPECT_NE(results[i].output.find(cases[i].second), std::string::npos)
          << cases[i].first << "\n"
          << results[i].output;
    }
  };
  expect3(
      {{"--input " + (d / "missing").string(), "missing: no such file or folder"},
       {"--input " + (d / "empty").string(), "no images (png, jpg, jpeg, pgm, ppm)"},
       // Images without a calibration: say how to give one.
       {"--fps 30 --input " + (sim / "run_Images").string(), "no calibration: give --camera F"}});
  // --save-images writes run_Images/timestamps.txt; without it, the times must be given.
  ASSERT_TRUE(fs::remove(sim / "run_Images" / "timestamps.txt"));
  std::ofstream(d / "junk.rawlog") << "definitely not an MRPT rawlog";
  expect3(
      {{"--input " + (sim / "run_Images").string() + " --camera " + (sim / "config.yaml").string(),
        "no timestamps: give --fps F"},
       {"--fps 30 --input " + (sim / "run_Images").string() + " --camera " +
            (d / "nope.xml").string(),
        "nope.xml"},
       {"--input " + (d / "junk.rawlog").string(), "junk.rawlog"}});
  const std::vector<Result> usage =
      runEach({"replay --out " + (d / "out").string(), "replay --input x --pace slow"});
  EXPECT_EQ(usage[0].exit_code, 2) << usage[0].output;  // no --input
  EXPECT_EQ(usage[1].exit_code, 2) << usage[1].output;
}

// A corrupt frame in the middle is skipped with a warning and counted; the run goes on.
TEST(Replay, ACorruptFrameIsSkippedCountedAndTheRunGoesOn) {
  const fs::path sim = outDir("sim"), out = outDir("out");
  ASSERT_EQ(
      run("simulate -q --no-timing --duration 1 --save-images --out " + sim.string()).exit_code, 0);
  const fs::path bad = sim / "run_Images" / "img_000010.png";
  ASSERT_TRUE(fs::exists(bad));
  const std::string png = slurp(bad);
  std::ofstream(bad, std::ios::binary) << png.substr(0, png.size() / 3);
  const Result r = run("replay --no-timing --fps 30 --camera " + (sim / "config.yaml").string() +
                       " --input " + (sim / "run_Images").string() + " --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("warning: img_000010.png: skipped"), std::string::npos) << r.output;
  const nlohmann::json s = summaryOf(out);
  EXPECT_EQ(s["frames_read"], 30);
  EXPECT_EQ(s["frames_skipped"], 1);
  EXPECT_EQ(s["frames"], 29);
}

}  // namespace
