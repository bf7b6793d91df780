// Other programs' datasets replay like the folder of the same images: each container is
// written here by an independent writer (MRPT's own C++ API for rawlogs; for ROS 2 bags
// and the EuRoC layout see the helpers below) from the PNGs of datasets/sim_gate_approach
// and its timestamps, replayed without --camera, and its features compared with the
// folder's replayed with the shipped calibration.
#include <gtest/gtest.h>
#include <mrpt/core/Clock.h>
#include <mrpt/img/CImage.h>
#include <mrpt/io/CFileOutputStream.h>
#include <mrpt/obs/CActionCollection.h>
#include <mrpt/obs/CObservationIMU.h>
#include <mrpt/obs/CObservationImage.h>
#include <mrpt/obs/CObservationStereoImages.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/serialization/CArchive.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/io/rawlog.h"
#include "tcmpc/replay/source.h"
#include "tcmpc/runner/replay.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc {
namespace {
namespace fs = std::filesystem;

const std::string kDataset = std::string(TCMPC_SOURCE_DIR) + "/datasets/sim_gate_approach";

/// The shipped sequence: its PNGs (in order) and their times, s.
struct Sequence {
  std::vector<fs::path> pngs;
  std::vector<double> t;
};

Sequence shipped() {
  Sequence s;
  for (int i = 0;; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "img_%06d.png", i);
    const fs::path p = fs::path(kDataset) / "run_Images" / name;
    if (!fs::exists(p)) break;
    s.pngs.push_back(p);
  }
  std::ifstream in(fs::path(kDataset) / "run_Images" / "timestamps.txt");
  for (double v; in >> v;) s.t.push_back(v);
  return s;
}

config::AppConfig shippedConfig() {
  config::AppConfig cfg = config::loadConfig(kDataset + "/config.yaml", {});
  cfg.features.virtual_camera = false;  // only our own rawlog carries the attitude
  return cfg;
}

/// Removes this process's folders when the tests end.
class RemoveFolders : public ::testing::Environment {
 public:
  void TearDown() override {
    const std::string mine = "tcmpc_datasets_" + std::to_string(::getpid()) + "_";
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(::testing::TempDir(), ec))
      if (e.path().filename().string().rfind(mine, 0) == 0) fs::remove_all(e.path(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const kRemoveFolders =
    ::testing::AddGlobalTestEnvironment(new RemoveFolders);

/// A fresh folder of this process (ctest runs the tests of this file side by side, each in
/// its own process).
fs::path freshDir(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) /
                     ("tcmpc_datasets_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// The features (and whether the gate was detected) of every frame replayed from `input`.
std::vector<pipeline::StepRecord> fly(const std::string& input, bool camera_given,
                                      const replay::SourceOptions& source = {}) {
  runner::ReplayOptions r;
  r.input = input;
  r.source = source;
  r.camera_given = camera_given;
  runner::RunOptions opt;
  opt.record_timing = false;
  std::vector<pipeline::StepRecord> steps;
  opt.on_step = [&](const pipeline::StepRecord& s) { steps.push_back(s); };
  runner::runReplay(shippedConfig(), r, opt);
  return steps;
}

/// The folder's replay as the reference file keeps it: per frame t, detected, z (%.17g).
void writeReference(const std::vector<pipeline::StepRecord>& steps, const fs::path& file) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (!f) throw std::runtime_error("cannot write " + file.string());
  for (const pipeline::StepRecord& s : steps)
    std::fprintf(f, "%.17g %d %.17g %.17g %.17g %.17g\n", s.t, s.detected ? 1 : 0, s.z[0], s.z[1],
                 s.z[2], s.z[3]);
  if (std::fclose(f) != 0) throw std::runtime_error("cannot write " + file.string());
}

std::vector<pipeline::StepRecord> readReference(const fs::path& file) {
  std::ifstream in(file);
  std::vector<pipeline::StepRecord> steps;
  pipeline::StepRecord s;
  int detected = 0;
  while (in >> s.t >> detected >> s.z[0] >> s.z[1] >> s.z[2] >> s.z[3]) {
    s.detected = detected != 0;
    steps.push_back(s);
  }
  EXPECT_TRUE(in.eof()) << file << " is not a reference the fixture wrote";
  return steps;
}

/// The folder of what the fixture tests wrote once for every test of a ctest run
/// (TCMPC_DATASETS_FIXTURES): folder_reference.txt and ros2_bags/; empty when the program
/// runs by hand, and then makes its own.
fs::path fixturesDir() {
  const char* dir = std::getenv("TCMPC_DATASETS_FIXTURES");
  return dir && *dir ? fs::path(dir) : fs::path();
}

/// The folder replayed with the shipped calibration: under ctest the fixture test
/// datasets_folder_replayed has replayed it once for every test (written by
/// `datasets_test --write-folder-reference FILE`); otherwise this process replays it.
const std::vector<pipeline::StepRecord>& fromFolder() {
  static const std::vector<pipeline::StepRecord> steps = [] {
    const fs::path dir = fixturesDir();
    return !dir.empty() ? readReference(dir / "folder_reference.txt")
                        : fly(kDataset + "/run_Images", true);
  }();
  return steps;
}

/// Every frame of `got` has the folder's detection and features, to 1e-9.
void expectLikeTheFolder(const std::vector<pipeline::StepRecord>& got) {
  const auto& want = fromFolder();
  ASSERT_EQ(want.size(), 60u);
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].detected, want[i].detected) << "frame " << i;
    EXPECT_LT((got[i].z - want[i].z).cwiseAbs().maxCoeff(), 1e-9) << "frame " << i;
    EXPECT_NEAR(got[i].t, want[i].t, 1e-6) << "frame " << i;
  }
}

std::string errorOf(const std::string& input, const replay::SourceOptions& o = {}) {
  try {
    auto s = replay::openSource(input, o);
    while (s->next()) {
    }
  } catch (const replay::InputError& e) {
    return e.what();
  }
  return "";
}

// ---------------------------------------------------------------------------------------
// MRPT rawlogs written through MRPT's own API, as another program would.

enum class Storage { kInline, kImagesFolder, kBesideTheFile };

/// The shipped calibration as MRPT camera parameters (no distortion).
mrpt::img::TCamera cameraParams() {
  const features::CameraIntrinsics& k = shippedConfig().camera.intrinsics;
  mrpt::img::TCamera c;
  c.ncols = static_cast<uint32_t>(k.width);
  c.nrows = static_cast<uint32_t>(k.height);
  c.setIntrinsicParamsFromValues(k.px, k.py, k.u0, k.v0);
  return c;
}

/// The PNG of frame i as an MRPT image, inline or external (the file copied where the
/// storage says, named by its file name).
mrpt::img::CImage imageOf(const Sequence& s, size_t i, Storage storage, const fs::path& rawlog) {
  mrpt::img::CImage img;
  if (storage == Storage::kInline) {
    EXPECT_TRUE(img.loadFromFile(s.pngs[i].string(), 0)) << s.pngs[i];
    return img;
  }
  const fs::path dir = storage == Storage::kImagesFolder
                           ? rawlog.parent_path() / (rawlog.stem().string() + "_Images")
                           : rawlog.parent_path() / "frames";
  fs::create_directories(dir);
  fs::copy_file(s.pngs[i], dir / s.pngs[i].filename(), fs::copy_options::overwrite_existing);
  img.setExternalStorage(storage == Storage::kImagesFolder
                             ? s.pngs[i].filename().string()
                             : ("frames/" + s.pngs[i].filename().string()));
  return img;
}

/// Other sensors' records between the images: a rawlog reader must pass them by.
mrpt::obs::CObservationIMU::Ptr imuAt(double t) {
  auto imu = std::make_shared<mrpt::obs::CObservationIMU>();
  imu->sensorLabel = "IMU";
  imu->timestamp = mrpt::Clock::fromDouble(t);
  imu->set(mrpt::obs::IMU_WZ, 0.1);
  return imu;
}

/// An observations-only rawlog: per frame an IMU record, then CObservationImage
/// "CAMERA1" stamped 1.7e9 s + t.
void writeObservationsOnly(const fs::path& path, Storage storage) {
  const Sequence s = shipped();
  mrpt::io::CFileOutputStream out(path.string());
  auto ar = mrpt::serialization::archiveFrom(out);
  for (size_t i = 0; i < s.pngs.size(); ++i) {
    ar << *imuAt(1.7e9 + s.t[i]);
    mrpt::obs::CObservationImage obs;
    obs.sensorLabel = "CAMERA1";
    obs.timestamp = mrpt::Clock::fromDouble(1.7e9 + s.t[i]);
    obs.cameraParams = cameraParams();
    obs.image = imageOf(s, i, storage, path);
    ar << obs;
  }
}

/// A rawlog of the other format: CActionCollection (empty: no odometry) and CSensoryFrame
/// pairs, the image with an IMU record in the same sensory frame. `stereo`: the images as
/// the right one of CObservationStereoImages whose left image is the negative.
void writeSensoryFrames(const fs::path& path, Storage storage, bool stereo) {
  const Sequence s = shipped();
  mrpt::io::CFileOutputStream out(path.string());
  auto ar = mrpt::serialization::archiveFrom(out);
  for (size_t i = 0; i < s.pngs.size(); ++i) {
    mrpt::obs::CActionCollection acts;
    ar << acts;
    mrpt::obs::CSensoryFrame sf;
    sf.insert(imuAt(1.7e9 + s.t[i]));
    const auto stamp = mrpt::Clock::fromDouble(1.7e9 + s.t[i]);
    if (stereo) {
      auto st = std::make_shared<mrpt::obs::CObservationStereoImages>();
      st->sensorLabel = "STEREO";
      st->timestamp = stamp;
      st->leftCamera = st->rightCamera = cameraParams();
      st->imageRight = imageOf(s, i, Storage::kInline, path);
      st->hasImageRight = true;
      st->imageLeft = st->imageRight.makeDeepCopy();
      for (unsigned y = 0; y < st->imageLeft.getHeight(); ++y) {
        uint8_t* row = st->imageLeft.ptrLine<uint8_t>(y);
        for (unsigned x = 0; x < st->imageLeft.getWidth(); ++x) row[x] = 255 - row[x];
      }
      sf.insert(st);
    } else {
      auto obs = std::make_shared<mrpt::obs::CObservationImage>();
      obs->sensorLabel = "CAMERA1";
      obs->timestamp = stamp;
      obs->cameraParams = cameraParams();
      obs->image = imageOf(s, i, storage, path);
      sf.insert(obs);
    }
    ar << sf;
  }
}

// GIVEN a rawlog MRPT's API wrote with the PNGs inline under the label CAMERA1 (no
// commands, no features lines) WHEN replayed without --camera THEN the features are the
// folder's (its cameraParams are the calibration).
TEST(MrptRawlog, InlineImagesReplayLikeTheFolder) {
  const fs::path p = freshDir("rawlog_inline") / "cam.rawlog";
  writeObservationsOnly(p, Storage::kInline);
  expectLikeTheFolder(fly(p.string(), false));
}

// GIVEN the same with the images external in <name>_Images/ THEN the same features.
TEST(MrptRawlog, ExternalImagesInTheImagesFolderReplayLikeTheFolder) {
  const fs::path p = freshDir("rawlog_external") / "cam.rawlog";
  writeObservationsOnly(p, Storage::kImagesFolder);
  ASSERT_TRUE(fs::exists(p.parent_path() / "cam_Images" / "img_000000.png"));
  expectLikeTheFolder(fly(p.string(), false));
}

// GIVEN the CActionCollection / CSensoryFrame format with the images named relative to
// the rawlog's folder THEN the same features.
TEST(MrptRawlog, SensoryFrameFormatWithImagesBesideTheFileReplaysLikeTheFolder) {
  const fs::path p = freshDir("rawlog_sf") / "cam.rawlog";
  writeSensoryFrames(p, Storage::kBesideTheFile, false);
  expectLikeTheFolder(fly(p.string(), false));
}

// GIVEN stereo pairs whose right image is the sequence and left its negative WHEN
// replayed with --stereo right THEN the folder's features; the left (default) is another
// sequence (the negative: no gate).
TEST(MrptRawlog, StereoRightImageReplaysLikeTheFolderAndLeftIsTheDefault) {
  const fs::path p = freshDir("rawlog_stereo") / "stereo.rawlog";
  writeSensoryFrames(p, Storage::kInline, true);
  replay::SourceOptions right;
  right.stereo_right = true;
  expectLikeTheFolder(fly(p.string(), false, right));
  auto left = replay::openSource(p.string(), {});
  auto f = left->next();
  ASSERT_TRUE(f && f->ok) << (f ? f->error : "no frame");
  mrpt::img::CImage first;
  ASSERT_TRUE(first.loadFromFile(shipped().pngs[0].string(), 0));
  EXPECT_EQ(f->image[10][20], 255 - *first.ptr<uint8_t>(20, 10));
}

// GIVEN two image sensors WHEN no --sensor-label THEN an error that lists both with their
// classes and counts; with the label, that sensor's frames.
TEST(MrptRawlog, TwoImageSensorsNeedTheLabelAndTheErrorListsThem) {
  const fs::path dir = freshDir("rawlog_two");
  const fs::path p = dir / "two.rawlog";
  {
    const Sequence s = shipped();
    mrpt::io::CFileOutputStream out(p.string());
    auto ar = mrpt::serialization::archiveFrom(out);
    for (size_t i = 0; i < 3; ++i)
      for (const char* label : {"LEFT_CAM", "NOSE_CAM"}) {
        mrpt::obs::CObservationImage obs;
        obs.sensorLabel = label;
        obs.timestamp = mrpt::Clock::fromDouble(1.7e9 + s.t[i]);
        obs.cameraParams = cameraParams();
        obs.image = imageOf(s, i, Storage::kInline, p);
        ar << obs;
      }
  }
  const std::string e = errorOf(p.string());
  EXPECT_NE(e.find("2 image sensors, choose one with --sensor-label"), std::string::npos) << e;
  EXPECT_NE(e.find("'LEFT_CAM' (CObservationImage, 3)"), std::string::npos) << e;
  EXPECT_NE(e.find("'NOSE_CAM' (CObservationImage, 3)"), std::string::npos) << e;
  replay::SourceOptions o;
  o.sensor_label = "NOSE_CAM";
  auto src = replay::openSource(p.string(), o);
  int n = 0;
  while (auto f = src->next()) n += f->ok ? 1 : 0;
  EXPECT_EQ(n, 3);
  o.sensor_label = "TAIL_CAM";
  const std::string e2 = errorOf(p.string(), o);
  EXPECT_NE(e2.find("no image sensor 'TAIL_CAM'; image sensors: 'LEFT_CAM'"), std::string::npos)
      << e2;
}

// ---------------------------------------------------------------------------------------
// ROS 2 bags written by tests/peers/ros2-bag-writer: MCAP through the npm packages
// @mcap/core and @foxglove/rosmsg2-serialization (write_bag.mjs), sqlite3 through
// Python's sqlite3 module from the same CDR messages (write_db3.py).

const fs::path kPeer = fs::path(TCMPC_SOURCE_DIR) / "tests/peers/ros2-bag-writer";

/// The shipped frames as the writers read them: frame_NNN.raw (grey bytes, as the folder
/// source decodes them), frame_NNN.png (the files themselves) and times.txt.
const fs::path& framesDir() {
  static const fs::path dir = [] {
    const fs::path d = freshDir("ros2_frames");
    auto src = replay::openSource(kDataset + "/run_Images", {});
    std::ofstream times(d / "times.txt");
    times.precision(17);
    const Sequence s = shipped();
    while (auto f = src->next()) {
      EXPECT_TRUE(f->ok) << f->error;
      char name[32];
      std::snprintf(name, sizeof name, "frame_%03d", f->index);
      std::ofstream(d / (std::string(name) + ".raw"), std::ios::binary)
          .write(reinterpret_cast<const char*>(f->image.bitmap),
                 static_cast<std::streamsize>(f->image.getSize()));
      fs::copy_file(s.pngs[static_cast<size_t>(f->index)], d / (std::string(name) + ".png"),
                    fs::copy_options::overwrite_existing);
      times << f->t << "\n";
    }
    return d;
  }();
  return dir;
}

struct BagJob {
  std::string encoding{"mono8"};  // mono8, rgb8, bgr8, png (CompressedImage)
  std::string compression;        // "", zstd, lz4
  bool summary{true};
  bool camera_info{true};
  std::string model{"plumb_bob"};
  std::vector<double> d{0, 0, 0, 0, 0};
  long chunk_size{1 << 20};
  std::string dump;  // folder for the CDR messages (the sqlite3 writer's input)
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

int run(const std::string& cmd, const fs::path& log) {
  return std::system((cmd + " >\"" + log.string() + "\" 2>&1").c_str());
}

/// `j` as a job of write_bag.mjs writing `out` from the frames in `frames` (and dumping its
/// CDR messages to `dump`, when not empty).
std::string jobJson(const BagJob& j, const fs::path& frames, const fs::path& out,
                    const fs::path& dump) {
  const features::CameraIntrinsics& k = shippedConfig().camera.intrinsics;
  std::ostringstream js;
  js.precision(17);
  js << "{\"frames\": \"" << frames.string() << "\", \"width\": " << k.width
     << ", \"height\": " << k.height << ", \"encoding\": \"" << j.encoding << "\", \"out\": \""
     << out.string() << "\", \"compression\": \"" << j.compression
     << "\", \"summary\": " << (j.summary ? "true" : "false") << ", \"chunk_size\": " << j.chunk_size;
  if (j.camera_info) {
    js << ", \"camera\": {\"k\": [" << k.px << ", " << k.py << ", " << k.u0 << ", " << k.v0
       << "], \"model\": \"" << j.model << "\", \"d\": [";
    for (size_t i = 0; i < j.d.size(); ++i) js << (i ? ", " : "") << j.d[i];
    js << "]}";
  }
  if (!dump.empty()) js << ", \"dump\": \"" << dump.string() << "\"";
  js << "}";
  return js.str();
}

/// Runs write_bag.mjs on `jobs` (one node process for all), its job file and log beside
/// `base`; "" or what went wrong.
std::string runBagWriter(const std::vector<std::string>& jobs, const fs::path& base) {
  if (!fs::exists(kPeer / "node_modules/@mcap/core"))
    return "the npm packages of " + kPeer.string() + " are missing: run scripts/setup.sh --tests";
  const fs::path file = base.string() + ".job.json";
  {
    std::ofstream out(file);
    out << (jobs.size() == 1 ? "" : "[");
    for (size_t i = 0; i < jobs.size(); ++i) out << (i ? ",\n" : "") << jobs[i];
    out << (jobs.size() == 1 ? "" : "]");
  }
  const fs::path log = base.string() + ".log";
  const std::string cmd = std::string("\"") + TCMPC_NODE + "\" \"" +
                          (kPeer / "write_bag.mjs").string() + "\" \"" + file.string() + "\"";
  if (run(cmd, log) != 0) return cmd + " failed:\n" + slurp(log);
  return "";
}

/// Runs write_db3.py on (dump folder, .db3) pairs (one python process for all); "" or what
/// went wrong.
std::string runDb3Writer(const std::vector<std::pair<fs::path, fs::path>>& bags,
                         const fs::path& log) {
  std::string cmd =
      std::string("\"") + TCMPC_PYTHON3 + "\" \"" + (kPeer / "write_db3.py").string() + "\"";
  for (const auto& [dump, out] : bags) cmd += " \"" + dump.string() + "\" \"" + out.string() + "\"";
  if (run(cmd, log) != 0) return cmd + " failed:\n" + slurp(log);
  return "";
}

/// The file name (no extension) of `j`'s bag in the fixture's folder: every field that
/// changes its bytes.
std::string bagName(const BagJob& j) {
  std::ostringstream n;
  n.precision(17);
  n << j.encoding << "_" << (j.compression.empty() ? "none" : j.compression) << "_"
    << (j.summary ? "summary" : "nosummary") << "_chunk" << j.chunk_size;
  if (j.camera_info) {
    n << "_" << j.model;
    for (double v : j.d) n << "_" << v;
  }
  return n.str();
}

/// A bag to read: its path, and what went wrong writing or finding it ("" when nothing did).
struct Bag {
  fs::path path;
  std::string error;
};

/// The string value of `key` in the flat JSON object `js` ("" when absent).
std::string stringField(const std::string& js, const std::string& key) {
  const std::string open = "\"" + key + "\": \"";
  const size_t at = js.find(open);
  if (at == std::string::npos) return "";
  const size_t from = at + open.size();
  return js.substr(from, js.find('"', from) - from);
}

/// Under ctest, the fixture's bag of `j` (`extension` .mcap or .db3), read in place;
/// `path` empty when run by hand. The job the fixture gave the writer for it (kept beside
/// it) must be this test's `j`, field for field: a test reads no other bag than the one it
/// would have written.
Bag fixtureBag(const BagJob& j, const std::string& extension) {
  const fs::path dir = fixturesDir();
  if (dir.empty()) return {};
  const fs::path bags = dir / "ros2_bags";
  const fs::path p = bags / (bagName(j) + extension);
  if (!fs::exists(p))
    return {p, p.string() +
                   ": the fixture ros2_bags_written wrote no such bag (is the job in "
                   "ros2FixtureJobs()?)"};
  const std::string written = slurp(bags / (bagName(j) + ".job.json"));
  const std::string wanted = jobJson(j, stringField(written, "frames"),
                                     bags / (bagName(j) + ".mcap"), stringField(written, "dump"));
  if (written != wanted)
    return {p, p.string() + " was written from the job\n" + written + "\nnot from this test's\n" +
                   wanted};
  return {p, ""};
}

/// The MCAP bag of `j`: the fixture's, or (run by hand) written to `out` with write_bag.mjs.
Bag mcapBag(const BagJob& j, const fs::path& out) {
  if (Bag b = fixtureBag(j, ".mcap"); !b.path.empty()) return b;
  return {out, runBagWriter({jobJson(j, framesDir(), out, "")}, out)};
}

/// The .db3 bag of `j`: the fixture's, or (run by hand) written to `out` with write_db3.py
/// from the messages write_bag.mjs dumps.
Bag db3Bag(const BagJob& j, const fs::path& out) {
  if (Bag b = fixtureBag(j, ".db3"); !b.path.empty()) return b;
  const fs::path dump = out.string() + ".cdr";
  std::string e =
      runBagWriter({jobJson(j, framesDir(), out.string() + ".mcap", dump)}, out.string() + ".mcap");
  if (e.empty()) e = runDb3Writer({{dump, out}}, out.string() + ".log");
  return {out, e};
}

/// `j`'s MCAP bag at `out` (a copy of the fixture's under ctest); "" or what went wrong.
std::string writeMcap(const fs::path& out, const BagJob& j) {
  const Bag b = mcapBag(j, out);
  if (b.error.empty() && b.path != out)
    fs::copy_file(b.path, out, fs::copy_options::overwrite_existing);
  return b.error;
}

void expectMcapLikeTheFolder(const std::string& name, const BagJob& j) {
  const Bag b = mcapBag(j, freshDir("mcap_" + name) / (name + ".mcap"));
  ASSERT_EQ(b.error, "");
  expectLikeTheFolder(fly(b.path.string(), false));
}

// GIVEN MCAP bags of the shipped frames with their calibration as CameraInfo, chunks
// uncompressed / zstd / lz4, with and without a summary section, Image mono8 / rgb8 / bgr8
// and CompressedImage (the PNGs), WHEN replayed without --camera THEN each gives the
// folder's features.
TEST(Ros2Mcap, UncompressedMono8WithSummaryReplaysLikeTheFolder) {
  expectMcapLikeTheFolder("plain", {});
}
TEST(Ros2Mcap, ZstdRgb8WithSummaryReplaysLikeTheFolder) {
  BagJob j;
  j.encoding = "rgb8";
  j.compression = "zstd";
  expectMcapLikeTheFolder("zstd", j);
}
TEST(Ros2Mcap, Lz4Bgr8WithSummaryReplaysLikeTheFolder) {
  BagJob j;
  j.encoding = "bgr8";
  j.compression = "lz4";
  expectMcapLikeTheFolder("lz4", j);
}
TEST(Ros2Mcap, WithoutSummaryEachCompressionReplaysLikeTheFolder) {
  for (const char* c : {"", "zstd", "lz4"}) {
    SCOPED_TRACE(std::string("compression '") + c + "'");
    BagJob j;
    j.compression = c;
    j.summary = false;
    expectMcapLikeTheFolder(std::string("nosummary_") + (*c ? c : "none"), j);
  }
}
TEST(Ros2Mcap, CompressedImagePngReplaysLikeTheFolder) {
  BagJob j;
  j.encoding = "png";
  j.compression = "zstd";
  expectMcapLikeTheFolder("png", j);
}

// GIVEN a rosbag2 folder (metadata.yaml naming the storage file) THEN the same; its
// describe() says what it read.
TEST(Ros2Mcap, BagFolderWithMetadataReplaysLikeTheFolder) {
  const fs::path dir = freshDir("mcap_folder") / "my_bag";
  fs::create_directories(dir);
  BagJob j;
  j.compression = "zstd";
  ASSERT_EQ(writeMcap(dir / "my_bag_0.mcap", j), "");
  std::ofstream(dir / "metadata.yaml")
      << "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
         "  relative_file_paths:\n    - my_bag_0.mcap\n";
  const auto src = replay::openSource(dir.string(), {});
  EXPECT_EQ(src->describe(), "ROS 2 bag " + dir.string() +
                                 " (MCAP, zstd chunks, indexed), topic /cam/image_raw "
                                 "(sensor_msgs/msg/Image, 60 frames, camera_info, distortion none)");
  expectLikeTheFolder(fly(dir.string(), false));
}

// GIVEN a bag WHEN --topic names a topic that is not there, or one that is no image THEN
// the error lists the image topics with their types and counts.
TEST(Ros2Mcap, ATopicThatIsNoImageGivesAnErrorListingTheImageTopics) {
  const Bag b = mcapBag({}, freshDir("mcap_topics") / "t.mcap");
  ASSERT_EQ(b.error, "");
  const fs::path& p = b.path;
  replay::SourceOptions o;
  o.topic = "/imu";
  EXPECT_EQ(errorOf(p.string(), o),
            p.string() + ": topic /imu is sensor_msgs/msg/Imu, not an image; image topics: "
                         "/cam/image_raw (sensor_msgs/msg/Image, 60 messages)");
  o.topic = "/nope";
  EXPECT_EQ(errorOf(p.string(), o),
            p.string() + ": no topic /nope; image topics: /cam/image_raw (sensor_msgs/msg/Image, "
                         "60 messages)");
}

// GIVEN the same messages in a sqlite3 .db3 bag written by Python's sqlite3 THEN the
// folder's features (Image mono8, and CompressedImage).
TEST(Ros2Db3, Mono8AndCompressedImageReplayLikeTheFolder) {
  for (const char* enc : {"mono8", "png"}) {
    SCOPED_TRACE(enc);
    BagJob j;
    j.encoding = enc;
    const Bag b = db3Bag(j, freshDir(std::string("db3_") + enc) / "bag.db3");
    ASSERT_EQ(b.error, "");
    expectLikeTheFolder(fly(b.path.string(), false));
  }
}

// ---------------------------------------------------------------------------------------
// The EuRoC / ASL layout.

/// root/mav0/cam0/{data.csv, data/<ns>.png, sensor.yaml} of the shipped frames, stamped
/// 1403636579763555584 ns + t; sensor.yaml with `distortion` (radial-tangential).
fs::path writeEuroc(const std::string& name, const std::vector<double>& distortion = {0, 0, 0, 0}) {
  const fs::path root = freshDir("euroc_" + name);
  const fs::path cam = root / "mav0" / "cam0";
  fs::create_directories(cam / "data");
  const Sequence s = shipped();
  std::ofstream csv(cam / "data.csv");
  csv << "#timestamp [ns],filename\n";
  for (size_t i = 0; i < s.pngs.size(); ++i) {
    const long long ns = 1403636579763555584LL + std::llround(s.t[i] * 1e9);
    const std::string file = std::to_string(ns) + ".png";
    fs::copy_file(s.pngs[i], cam / "data" / file);
    csv << ns << "," << file << "\n";
  }
  const features::CameraIntrinsics& k = shippedConfig().camera.intrinsics;
  std::ofstream y(cam / "sensor.yaml");
  y.precision(17);
  y << "%YAML:1.0\n# General sensor definitions.\nsensor_type: camera\ncomment: test copy\n"
       "T_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,\n"
       "         0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\nrate_hz: 30\n"
    << "resolution: [" << k.width << ", " << k.height << "]\ncamera_model: pinhole\n"
    << "intrinsics: [" << k.px << ", " << k.py << ", " << k.u0 << ", " << k.v0
    << "] #fu, fv, cu, cv\ndistortion_model: radial-tangential\ndistortion_coefficients: [";
  for (size_t i = 0; i < distortion.size(); ++i) y << (i ? ", " : "") << distortion[i];
  y << "]\n";
  return root;
}

// GIVEN an EuRoC copy of the shipped sequence (no --camera: sensor.yaml is the calibration)
// WHEN --input is the dataset root, or its cam0 folder THEN the folder's features.
TEST(Euroc, RootAndCam0FolderReplayLikeTheFolder) {
  const fs::path root = writeEuroc("plain");
  expectLikeTheFolder(fly(root.string(), false));
  expectLikeTheFolder(fly((root / "mav0" / "cam0").string(), false));
  const auto src = replay::openSource(root.string(), {});
  EXPECT_EQ(src->describe(), "EuRoC " + (root / "mav0" / "cam0").string() +
                                 " (60 images, data.csv, sensor.yaml none, T_BS read)");
}

// ---------------------------------------------------------------------------------------
// Lens distortion applied to the detected corners.

/// The features of the shipped sequence's logged corners (px) undistorted by OpenCV's
/// undistortPoints with K and plumb_bob D.
std::vector<Eigen::Vector4d> featuresUndistortedByOpenCv(const std::vector<double>& D) {
  const config::AppConfig cfg = shippedConfig();
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;
  const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(cfg);
  const features::FeatureModel model(ps.features, ps.mount, ps.desired);
  const cv::Matx33d K(k.px, 0, k.u0, 0, k.py, k.v0, 0, 0, 1);
  io::RawlogReader log(kDataset + "/run.rawlog");
  io::RawlogRecord rec;
  std::vector<Eigen::Vector4d> q;
  while (log.next(&rec)) {
    std::vector<cv::Point2d> in, out;
    for (const auto& c : rec.pixels) in.emplace_back(c.x(), c.y());
    cv::undistortPoints(in, out, K, D, cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200,
                                         1e-15));
    features::Corners n;
    for (int j = 0; j < 4; ++j) n[j] = {out[j].x, out[j].y};
    const auto m = model.measure(n);
    q.push_back(m ? m->q : Eigen::Vector4d::Constant(std::nan("")));
  }
  return q;
}

void expectFeatures(const std::vector<pipeline::StepRecord>& got,
                    const std::vector<Eigen::Vector4d>& want, double tol) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_TRUE(got[i].detected) << "frame " << i;
    EXPECT_LT((got[i].z - want[i]).cwiseAbs().maxCoeff(), tol) << "frame " << i;
  }
}

const std::vector<double> kPlumbBob{-0.21, 0.07, 0.0011, -0.0007, 0.01};

// GIVEN a bag whose CameraInfo has plumb_bob distortion WHEN replayed THEN the features
// are those of the detected corners undistorted by OpenCV's undistortPoints (not the
// folder's), and the model is in config.yaml's camera section.
TEST(Distortion, BagCameraInfoPlumbBobGivesTheFeaturesOfOpenCvsUndistortedCorners) {
  BagJob j;
  j.d = kPlumbBob;
  const Bag b = mcapBag(j, freshDir("distorted_bag") / "d.mcap");
  ASSERT_EQ(b.error, "");
  const auto steps = fly(b.path.string(), false);
  expectFeatures(steps, featuresUndistortedByOpenCv(kPlumbBob), 1e-9);
  // Not the undistorted folder's: the distortion changes the features by far more.
  EXPECT_GT((steps[0].z - fromFolder()[0].z).cwiseAbs().maxCoeff(), 1e-4);
}

// GIVEN the same distortion in an EuRoC sensor.yaml (radial-tangential) THEN the same.
TEST(Distortion, EurocRadialTangentialGivesTheSameFeatures) {
  const fs::path root = writeEuroc("distorted", kPlumbBob);
  expectFeatures(fly(root.string(), false), featuresUndistortedByOpenCv(kPlumbBob), 1e-9);
}

// GIVEN points distorted by OpenCV (projectPoints: plumb_bob; fisheye::distortPoints:
// equidistant) WHEN toNormalized with the same model THEN the undistorted points back, and
// toPixels gives OpenCV's distorted pixels.
TEST(Distortion, ToNormalizedInvertsOpenCvsPlumbBobAndFisheyeDistortion) {
  features::CameraIntrinsics k = shippedConfig().camera.intrinsics;
  const cv::Matx33d K(k.px, 0, k.u0, 0, k.py, k.v0, 0, 0, 1);
  std::vector<cv::Point2d> xs;
  for (double x = -0.5; x <= 0.5; x += 0.125)
    for (double y = -0.375; y <= 0.375; y += 0.125) xs.emplace_back(x, y);
  for (const bool fisheye : {false, true}) {
    SCOPED_TRACE(fisheye ? "equidistant" : "plumb_bob");
    std::vector<cv::Point2d> px;
    if (fisheye) {
      const std::vector<double> D{0.08, -0.03, 0.004, -0.001};
      cv::fisheye::distortPoints(xs, px, K, D);
      k.distortion = features::LensModel::kEquidistant;
      k.k1 = D[0], k.k2 = D[1], k.k3 = D[2], k.k4 = D[3], k.p1 = k.p2 = 0.0;
    } else {
      std::vector<cv::Point3d> p3;
      for (const auto& x : xs) p3.emplace_back(x.x, x.y, 1.0);
      cv::projectPoints(p3, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, kPlumbBob, px);
      k.distortion = features::LensModel::kPlumbBob;
      k.k1 = kPlumbBob[0], k.k2 = kPlumbBob[1], k.p1 = kPlumbBob[2], k.p2 = kPlumbBob[3];
      k.k3 = kPlumbBob[4], k.k4 = 0.0;
    }
    for (size_t i = 0; i + 3 < xs.size(); i += 4) {
      features::Corners c, x;
      for (int j = 0; j < 4; ++j) {
        c[j] = {px[i + j].x, px[i + j].y};
        x[j] = {xs[i + j].x, xs[i + j].y};
      }
      const features::Corners n = features::toNormalized(c, k);
      const features::Corners back = features::toPixels(x, k);
      for (int j = 0; j < 4; ++j) {
        EXPECT_LT((n[j] - x[j]).cwiseAbs().maxCoeff(), 1e-12) << "point " << i + j;
        EXPECT_LT((back[j] - c[j]).cwiseAbs().maxCoeff(), 1e-9) << "point " << i + j;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// Truncated files: the frames before the cut replay (pixel for pixel), the cut is one
// skipped frame that says so, and nothing throws.

/// The shipped frames as the folder source gives them.
const std::vector<vpImage<unsigned char>>& folderImages() {
  static const std::vector<vpImage<unsigned char>> images = [] {
    std::vector<vpImage<unsigned char>> v;
    auto src = replay::openSource(kDataset + "/run_Images", {});
    while (auto f = src->next()) v.push_back(f->image);
    return v;
  }();
  return images;
}

/// Copies `from` cut to `fraction` of its size into `to`.
void cutCopy(const fs::path& from, const fs::path& to, double fraction) {
  std::string bytes = slurp(from);
  bytes.resize(static_cast<size_t>(static_cast<double>(bytes.size()) * fraction));
  std::ofstream(to, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

/// Reads `input` to its end: the frames before the cut must be the folder's first ones,
/// byte-exact, then one skipped frame whose error contains `says`. Returns how many were ok.
int expectCutReplay(const std::string& input, const std::string& says) {
  int ok = 0;
  bool reported = false;
  std::unique_ptr<replay::FrameSource> src;
  EXPECT_NO_THROW(src = replay::openSource(input, {}));
  if (!src) return 0;
  while (auto f = src->next()) {
    if (!f->ok) {
      EXPECT_FALSE(reported) << "one report, then the end";
      EXPECT_NE(f->error.find(says), std::string::npos) << f->error;
      reported = true;
      continue;
    }
    EXPECT_FALSE(reported) << "no frame after the cut";
    EXPECT_LT(static_cast<size_t>(ok), folderImages().size());
    if (static_cast<size_t>(ok) < folderImages().size()) {
      EXPECT_TRUE(f->image == folderImages()[static_cast<size_t>(ok)]) << "frame " << ok;
    }
    ++ok;
  }
  EXPECT_TRUE(reported) << input << ": the cut is not reported";
  return ok;
}

// GIVEN MCAP bags (uncompressed, zstd, lz4) cut in the middle of a chunk THEN the frames
// before the cut replay and the cut is reported (a runReplay counts it skipped).
TEST(Truncated, McapCutInsideAChunkReplaysTheFramesBeforeIt) {
  for (const char* c : {"", "zstd", "lz4"}) {
    SCOPED_TRACE(std::string("compression '") + c + "'");
    const fs::path dir = freshDir(std::string("cut_mcap_") + (*c ? c : "none"));
    BagJob j;
    j.compression = c;
    j.chunk_size = 4 << 20;  // one chunk holds every frame: the cut is inside it
    const Bag full = mcapBag(j, dir / "full.mcap");
    ASSERT_EQ(full.error, "");
    cutCopy(full.path, dir / "cut.mcap", 0.5);
    const int ok = expectCutReplay((dir / "cut.mcap").string(), "cut short");
    EXPECT_GE(ok, 20);
    EXPECT_LT(ok, 40);
    runner::ReplayOptions r;
    r.input = (dir / "cut.mcap").string();
    runner::RunOptions opt;
    opt.record_timing = false;
    const runner::RunSummary s = runner::runReplay(shippedConfig(), r, opt);
    EXPECT_EQ(s.frames_read, ok + 1);  // the cut counts as a frame, skipped
    EXPECT_EQ(s.frames_skipped, 1);
  }
}

// GIVEN a .db3 cut in the middle, an EuRoC data.csv cut inside a row, an MRPT rawlog with
// inline images cut inside an object THEN the same.
TEST(Truncated, Db3EurocAndRawlogCutShortReplayTheFramesBeforeTheCut) {
  {
    const fs::path dir = freshDir("cut_db3");
    const Bag full = db3Bag({}, dir / "full.db3");
    ASSERT_EQ(full.error, "");
    cutCopy(full.path, dir / "cut.db3", 0.5);
    EXPECT_GE(expectCutReplay((dir / "cut.db3").string(), "cannot be read further"), 1);
  }
  {
    const fs::path root = writeEuroc("cut");
    const fs::path csv = root / "mav0" / "cam0" / "data.csv";
    std::string text = slurp(csv);
    text.resize(text.size() - 15);  // inside the last row
    std::ofstream(csv, std::ios::binary) << text;
    EXPECT_EQ(expectCutReplay(root.string(), "the last row is cut short"), 59);
  }
  {
    const fs::path dir = freshDir("cut_rawlog");
    writeObservationsOnly(dir / "full.rawlog", Storage::kInline);
    // (Every frame has the same size: half the file is a frame boundary, a clean end.)
    cutCopy(dir / "full.rawlog", dir / "cut.rawlog", 0.51);
    const int ok = expectCutReplay((dir / "cut.rawlog").string(), "is cut short");
    EXPECT_GE(ok, 20);
    EXPECT_LT(ok, 40);
  }
}

// ---------------------------------------------------------------------------------------
// Hostile files: an error naming the file, or frames skipped, never a crash.

// GIVEN a file that is no MCAP, and a metadata.yaml that lists a missing file THEN an
// InputError naming them.
TEST(Hostile, NotAnMcapAndAMetadataListingAMissingFileAreErrorsNamingThem) {
  const fs::path dir = freshDir("hostile_names");
  std::ofstream(dir / "junk.mcap") << "definitely not an MCAP file";
  EXPECT_EQ(errorOf((dir / "junk.mcap").string()),
            (dir / "junk.mcap").string() + ": not an MCAP file (no MCAP magic at its start)");
  fs::create_directories(dir / "bag");
  std::ofstream(dir / "bag" / "metadata.yaml")
      << "rosbag2_bagfile_information:\n  relative_file_paths:\n    - bag_0.mcap\n";
  EXPECT_EQ(errorOf((dir / "bag").string()),
            (dir / "bag" / "bag_0.mcap").string() + ": no such file (listed by the bag)");
  std::ofstream(dir / "junk.db3") << "definitely not sqlite";
  EXPECT_NE(errorOf((dir / "junk.db3").string()).find("junk.db3: "), std::string::npos);
}

// GIVEN MCAP bags (with and without summary) with bytes overwritten at seeded random
// places WHEN read to the end THEN each either opens and ends, or is an InputError; the
// process survives (a read past a record's bounds would crash or hang it).
TEST(Hostile, RandomlyDamagedMcapNeverCrashes) {
  const fs::path dir = freshDir("hostile_mcap");
  std::mt19937 rng(20261218);
  for (const bool summary : {true, false}) {
    BagJob j;
    j.compression = summary ? "zstd" : "lz4";
    j.summary = summary;
    j.chunk_size = 200000;
    const Bag b = mcapBag(j, dir / "good.mcap");
    ASSERT_EQ(b.error, "");
    const std::string good = slurp(b.path);
    for (int trial = 0; trial < 40; ++trial) {
      std::string bad = good;
      std::uniform_int_distribution<size_t> at(0, bad.size() - 1);
      std::uniform_int_distribution<int> byte(0, 255);
      for (int k = 0; k < 8; ++k) bad[at(rng)] = static_cast<char>(byte(rng));
      std::ofstream(dir / "bad.mcap", std::ios::binary | std::ios::trunc) << bad;
      int frames = 0;
      try {
        auto src = replay::openSource((dir / "bad.mcap").string(), {});
        while (auto f = src->next()) ASSERT_LT(++frames, 1000) << "trial " << trial;
      } catch (const replay::InputError&) {
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// The ctest fixture ros2_bags_written: every bag the tests above read, written once.

/// The jobs of the tests' MCAP bags and of their .db3 bags, as the tests make them (a test
/// whose job is missing here fails naming its bag).
struct FixtureJobs {
  std::vector<BagJob> mcap, db3;
};

FixtureJobs ros2FixtureJobs() {
  FixtureJobs f;
  const auto job = [](const char* encoding, const char* compression, bool summary = true) {
    BagJob j;
    j.encoding = encoding;
    j.compression = compression;
    j.summary = summary;
    return j;
  };
  // Ros2Mcap.*: one per test, the bag folder's (zstd mono8), the topics' (the default).
  f.mcap = {job("mono8", ""), job("rgb8", "zstd"), job("bgr8", "lz4"), job("png", "zstd"),
            job("mono8", "zstd")};
  for (const char* c : {"", "zstd", "lz4"}) f.mcap.push_back(job("mono8", c, false));
  // Distortion.BagCameraInfoPlumbBob...
  BagJob distorted;
  distorted.d = kPlumbBob;
  f.mcap.push_back(distorted);
  // Truncated.McapCutInsideAChunk...: one chunk holds every frame.
  for (const char* c : {"", "zstd", "lz4"}) {
    BagJob j = job("mono8", c);
    j.chunk_size = 4 << 20;
    f.mcap.push_back(j);
  }
  // Hostile.RandomlyDamagedMcapNeverCrashes.
  for (const bool summary : {true, false}) {
    BagJob j = job("mono8", summary ? "zstd" : "lz4", summary);
    j.chunk_size = 200000;
    f.mcap.push_back(j);
  }
  // Ros2Db3.* and Truncated.Db3...
  f.db3 = {job("mono8", ""), job("png", "")};
  return f;
}

/// Writes every bag of ros2FixtureJobs() into `dir` as <bagName>.mcap / .db3: one node
/// process for every MCAP bag and the .db3 bags' messages, one python process for the .db3
/// bags. Throws what went wrong.
void writeFixtureBags(const fs::path& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  const FixtureJobs f = ros2FixtureJobs();
  std::vector<std::string> names, jobs;
  std::vector<std::pair<fs::path, fs::path>> db3s;
  const auto add = [&](const BagJob& j, const fs::path& dump) {
    const std::string name = bagName(j);
    for (const std::string& n : names)
      if (n == name) throw std::logic_error("two jobs write " + name);
    names.push_back(name);
    jobs.push_back(jobJson(j, framesDir(), dir / (name + ".mcap"), dump));
    std::ofstream(dir / (name + ".job.json")) << jobs.back();
  };
  for (const BagJob& j : f.db3) {
    const fs::path dump = dir / (bagName(j) + ".cdr");
    db3s.emplace_back(dump, dir / (bagName(j) + ".db3"));
    add(j, dump);  // its MCAP bag too, if a test reads it
  }
  for (const BagJob& j : f.mcap)
    if (std::find(names.begin(), names.end(), bagName(j)) == names.end()) add(j, "");
  std::string e = runBagWriter(jobs, dir / "write_bag");
  if (e.empty()) e = runDb3Writer(db3s, dir / "write_db3.log");
  for (const auto& d : db3s) fs::remove_all(d.first);
  fs::remove_all(framesDir());
  if (!e.empty()) throw std::runtime_error(e);
}

}  // namespace
}  // namespace tcmpc

// gtest's main, and the ctest fixtures that make once what the tests read:
// `--write-folder-reference FILE` replays the folder, `--write-ros2-bags DIR` writes the
// ROS 2 bags.
int main(int argc, char** argv) {
  if (argc >= 2 && (std::string(argv[1]) == "--write-folder-reference" ||
                    std::string(argv[1]) == "--write-ros2-bags")) {
    if (argc != 3) {  // without its path the flag would fall through to the tests
      std::fprintf(stderr, "usage: datasets_test %s PATH\n", argv[1]);
      return 2;
    }
    try {
      if (std::string(argv[1]) == "--write-ros2-bags")
        tcmpc::writeFixtureBags(argv[2]);
      else
        tcmpc::writeReference(tcmpc::fly(tcmpc::kDataset + "/run_Images", true), argv[2]);
      return 0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "datasets_test %s: %s\n", argv[1], e.what());
      return 1;
    }
  }
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
