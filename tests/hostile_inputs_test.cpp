// End-to-end: hostile config files, flag values, camera XML and images given to the built
// CLI. Each must end with exit 2 (a config key or flag value breaking a rule, named with
// the rule) or a skipped frame naming the file, never a crash, a hang or a message that
// blames another key; and no input file may change.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_jobs.h"
#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;
using tcmpc::testing::snapshot;

using Result = tcmpc::testing::CliResult;
using tcmpc::testing::currentTestName;

fs::path tempPath(const std::string& name) {
  return fs::path(::testing::TempDir()) / ("tcmpc_hostile_" + currentTestName() + "_" + name);
}

// One shell word.
std::string q(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// The CLI under `timeout`: a run that hangs (and ignores SIGTERM) is killed after 60 s
// and fails the exit-code assertion instead of stalling the suite.
constexpr const char* kNoHang = "timeout -s KILL 60";

/// Each line in turn in one process of the program (cli_jobs.h), under the same timeout.
std::vector<Result> runEach(const std::vector<std::string>& lines) {
  return tcmpc::testing::runEachInOneProcess(TCMPC_CLI, lines, kNoHang);
}

Result run(const std::string& args) {
  return tcmpc::testing::runCli(std::string(kNoHang) + " " + TCMPC_CLI, args);
}

fs::path outDir(const std::string& name) {
  const fs::path d = tempPath("out_" + name);
  fs::remove_all(d);
  return d;
}

fs::path writeFile(const std::string& name, const std::string& bytes) {
  const fs::path p = tempPath(name);
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

// What must never reach the user: a crash report, an uncaught exception, a library's words.
void expectOwnMessage(const Result& r) {
  for (const char* raw :
       {"terminate called", "what():", "yaml-cpp", "OpenCV(", "internal error", "Segmentation"})
    EXPECT_EQ(r.output.find(raw), std::string::npos) << r.output;
}

// A short geometric run: the base every simulate case starts from (an input file too).
const char* const kBaseConfig = "sim:\n  camera_mode: geometric\n  duration: 1\n";

// A 640x480 binary PGM of one grey level: a frame the replay reads (no tag in it).
std::string greyPgm(unsigned char level) {
  return "P5\n640 480\n255\n" + std::string(640 * 480, static_cast<char>(level));
}

// A folder of `n` PGM frames without timestamps.txt, for replay cases.
fs::path pgmFolder(const std::string& name, int n) {
  const fs::path d = tempPath(name);
  fs::remove_all(d);
  fs::create_directories(d);
  for (int i = 0; i < n; ++i) {
    char file[32];
    std::snprintf(file, sizeof file, "img_%06d.pgm", i);
    std::ofstream(d / file, std::ios::binary) << greyPgm(static_cast<unsigned char>(40 + i));
  }
  return d;
}

std::string cameraXml(const std::string& width, const std::string& u0) {
  return "<?xml version=\"1.0\"?>\n<root>\n  <camera>\n    <name>Camera</name>\n"
         "    <image_width>" +
         width +
         "</image_width>\n    <image_height>480</image_height>\n"
         "    <model>\n      <type>perspectiveProjWithoutDistortion</type>\n"
         "      <px>600</px>\n      <py>600</py>\n      <u0>" +
         u0 + "</u0>\n      <v0>240</v0>\n    </model>\n  </camera>\n</root>\n";
}

// 1. An anchor whose own alias is inside it: yaml-cpp builds a cycle (a stack overflow
// before). Exit 2 naming the file, the key and that the alias is recursive.
TEST(HostileInputs, RecursiveYamlAliasExits2NamingTheFile) {
  const fs::path f = writeFile("recursive.yaml", "sim: &s {duration: 5, self: *s}\n");
  const auto before = snapshot(f);
  const Result r = run("simulate --camera-mode geometric --config " + q(f.string()) + " --out " +
                       outDir("x").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--config " + f.string() + ": 'sim.self' is a recursive alias"),
            std::string::npos)
      << r.output;
  expectOwnMessage(r);
  EXPECT_EQ(snapshot(f), before);
}

// 2. A pattern whose %d pads to a billion digits (a hang that ignored SIGTERM before).
TEST(HostileInputs, PatternWithAHugeWidthExits2NamingIt) {
  const fs::path images = pgmFolder("images", 2);
  const fs::path camera = writeFile("camera.yaml", kBaseConfig);
  const auto before = snapshot(images), camera_before = snapshot(camera);
  const std::string pattern = (images / "img_%999999999d.png").string();
  const Result r = run("replay -q --fps 30 --camera " + q(camera.string()) + " --input " +
                       q(pattern) + " --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find(pattern + ": the pattern's %999999999d"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("the width must be at most 32"), std::string::npos) << r.output;
  expectOwnMessage(r);
  EXPECT_EQ(snapshot(images), before);
  EXPECT_EQ(snapshot(camera), camera_before);
}

// 3. The limiter's ceilings: 5 m/s and 2 rad/s; beyond, the key, the value and the rule.
TEST(HostileInputs, LimiterAboveItsCeilingsExits2NamingKeyValueAndRule) {
  const fs::path base = writeFile("base.yaml", kBaseConfig);
  const auto before = snapshot(base);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"limiter.max_speed=1e9", "limiter.max_speed = 1e+09: must be in (0, 5]"},
      {"limiter.max_yaw_rate=2.5", "limiter.max_yaw_rate = 2.5: must be in (0, 2]"},
  };
  std::vector<std::string> lines;
  for (const auto& [set, says] : cases)
    lines.push_back("simulate --config " + q(base.string()) + " --set " + q(set) + " --out " +
                    outDir("x").string());
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < cases.size(); ++i) {
    const auto& [set, says] = cases[i];
    const Result& r = results[i];
    EXPECT_EQ(r.exit_code, 2) << set << ": " << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << set << ": " << r.output;
    expectOwnMessage(r);
  }
  EXPECT_EQ(snapshot(base), before);
}

// 4. replay's --fps, --start and --end: each bad value named with a plain rule (--fps 0
// printed the 309-digit largest double before; nan said "no timestamps"; 1e300, a
// negative start and a nan end were accepted).
TEST(HostileInputs, ReplayTimeFlagsOutOfRangeExit2NamingTheFlagAndAPlainRule) {
  const fs::path images = pgmFolder("images", 2);
  const fs::path camera = writeFile("camera.yaml", kBaseConfig);
  const auto before = snapshot(images), camera_before = snapshot(camera);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--fps nan", "--fps nan: must be finite and positive, at most 10000 frames/s"},
      {"--fps 1e300", "--fps 1e+300: must be finite and positive, at most 10000 frames/s"},
      {"--fps 0", "--fps 0: must be finite and positive, at most 10000 frames/s"},
      {"--fps 30 --start -5 --end nan", "--start -5: must be finite and >= 0 s"},
      {"--fps 30 --end nan", "--end nan: must be finite and > --start (0 s)"},
  };
  std::vector<std::string> lines;
  for (const auto& [flags, says] : cases)
    lines.push_back("replay -q " + flags + " --camera " + q(camera.string()) + " --input " +
                    q(images.string()) + " --out " + outDir("x").string());
  const std::vector<Result> results = runEach(lines);
  for (size_t i = 0; i < cases.size(); ++i) {
    const auto& [flags, says] = cases[i];
    const Result& r = results[i];
    EXPECT_EQ(r.exit_code, 2) << flags << ": " << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << flags << ": " << r.output;
    EXPECT_LT(r.output.size(), 200u) << flags << ": " << r.output;  // one plain line
    expectOwnMessage(r);
  }
  EXPECT_EQ(snapshot(images), before);
  EXPECT_EQ(snapshot(camera), camera_before);
}

// 5. Camera XML: a u0 far outside the image was blamed on target.desired_distance, and an
// image_width of "640x" was read as 640.
TEST(HostileInputs, CameraXmlWithAWildU0OrAWidthThatIsNotANumberExits2NamingFileAndField) {
  const fs::path base = writeFile("base.yaml", kBaseConfig);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {cameraXml("640", "1e308"),
       "camera 'Camera': u0 = 1e+308: must be in [0, image_width = 640]"},
      {cameraXml("640x", "320"), "image_width = '640x': must be a whole number of pixels"},
  };
  int i = 0;
  for (const auto& [xml, says] : cases) {
    const fs::path f = writeFile("cam" + std::to_string(i++) + ".xml", xml);
    const auto before = snapshot(f);
    const Result r = run("simulate --config " + q(base.string()) +
                         " --set camera.calibration_file=" + q(f.string()) + " --out " +
                         outDir("x").string());
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("camera.calibration_file = '" + f.string() + "': "),
              std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("target.desired_distance"), std::string::npos) << r.output;
    expectOwnMessage(r);
    EXPECT_EQ(snapshot(f), before);
  }
}

// 6. The geometric camera hands sim.pixel_noise to the filter: a huge one was reported
// as kf.pixel_noise_std, a key the user never set.
TEST(HostileInputs, HugePixelNoiseIsNamedAsTheKeyTheUserSet) {
  const fs::path base = writeFile("base.yaml", kBaseConfig);
  const auto before = snapshot(base);
  const Result r = run("simulate --config " + q(base.string()) +
                       " --set sim.pixel_noise=1e300 --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("sim.pixel_noise = 1e+300: must be in [0, 100]"), std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("kf.pixel_noise_std"), std::string::npos) << r.output;
  expectOwnMessage(r);
  EXPECT_EQ(snapshot(base), before);
}

// 7. An IPv6 literal for the autopilot: said "does not resolve" before.
TEST(HostileInputs, AnIpv6AutopilotAddressExits2SayingIpv6IsNotSupported) {
  const fs::path base = writeFile("base.yaml", "sim:\n  duration: 1\n");  // sim:// renders
  const auto before = snapshot(base);
  const Result r = run("live --device sim:// --px4 'udp://[::1]:14580' --duration 1 --config " +
                       q(base.string()) + " --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("udp://[::1]:14580: host '[::1]' is an IPv6 address: IPv6 addresses "
                          "are not supported; use an IPv4 address or host name"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("does not resolve"), std::string::npos) << r.output;
  expectOwnMessage(r);
  EXPECT_EQ(snapshot(base), before);
}

// A PNG of only a signature, an IHDR claiming width x height 8-bit grey, an IDAT of a few
// zero bytes and IEND, each chunk with its CRC: a decoder reads the size and gives up
// (or refuses), nothing of that size is written.
std::string pngClaiming(std::uint32_t width, std::uint32_t height) {
  const auto crc32 = [](const std::string& bytes) {
    std::uint32_t c = 0xFFFFFFFFu;
    for (unsigned char b : bytes) {
      c ^= b;
      for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return c ^ 0xFFFFFFFFu;
  };
  const auto be32 = [](std::uint32_t v) {
    return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                       static_cast<char>(v >> 8), static_cast<char>(v)};
  };
  const auto chunk = [&](const std::string& type, const std::string& data) {
    return be32(static_cast<std::uint32_t>(data.size())) + type + data + be32(crc32(type + data));
  };
  const std::string ihdr = be32(width) + be32(height) + std::string("\x08\x00\x00\x00\x00", 5);
  // zlib stream of 16 zero bytes (stored block): header, final block, lengths, data, adler.
  const std::string idat = std::string("\x78\x01\x01\x10\x00\xef\xff", 7) + std::string(16, '\0') +
                           std::string("\x00\x10\x00\x01", 4);
  return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IDAT", idat) +
         chunk("IEND", "");
}

// 8. A frame whose header claims 60000x60000 px: OpenCV's assertion ended the run (exit 70,
// no file name). Now a corrupt frame like any other: skipped, counted, named.
TEST(HostileInputs, AFrameClaimingAHugeSizeIsSkippedNamingTheFile) {
  const fs::path images = pgmFolder("images", 3);
  // Between two good frames, in name order (natural sort: img_000001 < img_000001b).
  std::ofstream(images / "img_000001b.png", std::ios::binary) << pngClaiming(60000, 60000);
  const fs::path camera = writeFile("camera.yaml", kBaseConfig);
  const auto before = snapshot(images), camera_before = snapshot(camera);
  const fs::path out = outDir("run");
  const Result r = run("replay --no-timing --fps 30 --camera " + q(camera.string()) +
                       " --input " + q(images.string()) + " --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("warning: img_000001b.png: skipped (cannot decode the image"),
            std::string::npos)
      << r.output;
  const nlohmann::json s = nlohmann::json::parse(slurp(out / "summary.json"));
  EXPECT_EQ(s["frames_read"], 4);
  EXPECT_EQ(s["frames_skipped"], 1);
  expectOwnMessage(r);
  EXPECT_EQ(snapshot(images), before);
  EXPECT_EQ(snapshot(camera), camera_before);
}

}  // namespace
