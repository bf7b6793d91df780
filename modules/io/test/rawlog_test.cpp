// rawlog: what RawlogWriter writes, RawlogReader and MRPT itself read back.
#include "tcmpc/io/rawlog.h"

#include <gtest/gtest.h>
#include <mrpt/img/CImage.h>
#include <mrpt/io/CFileGZInputStream.h>
#include <mrpt/io/CFileGZOutputStream.h>
#include <mrpt/obs/CObservationComment.h>
#include <mrpt/obs/CObservationIMU.h>
#include <mrpt/obs/CObservationImage.h>
#include <mrpt/obs/CObservationRobotPose.h>
#include <mrpt/serialization/CArchive.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <vector>

#include "tcmpc/testing/files.h"

namespace tcmpc::io {
namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("tcmpc_rawlog_test_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// The committed golden rawlog beside this test; fails loudly when it is missing.
fs::path goldenPath() {
  const fs::path p = fs::path(TCMPC_SOURCE_DIR) / "modules/io/test/data/golden.rawlog";
  if (std::getenv("TCMPC_WRITE_GOLDEN") == nullptr && !fs::exists(p))
    throw std::runtime_error("test data missing: " + p.string());
  return p;
}

bool sameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

std::string text(double v) {
  std::ostringstream ss;
  ss.precision(17);
  ss << v;
  return ss.str();
}

#define EXPECT_SAME_BITS(a, b) \
  EXPECT_TRUE(sameBits((a), (b))) << #a " = " << text(a) << ", " #b " = " << text(b)

features::CameraIntrinsics camera() {
  features::CameraIntrinsics k;
  k.px = 615.25;
  k.py = 614.0 + 1.0 / 3.0;
  k.u0 = 319.5;
  k.v0 = 239.75;
  k.width = 64;
  k.height = 48;
  return k;
}

// Three frames with awkward doubles (thirds, -0, a subnormal, angles past pi): detected
// with truth, lost without truth, detected with truth.
std::vector<RawlogFrame> threeFrames() {
  std::vector<RawlogFrame> v(3);
  v[0].t = 0.0;
  v[0].frame = 0;
  v[0].u << 0.1 * 3, -1.0 / 3.0, -0.0, 0.7;
  v[0].detected = true;
  v[0].pixels = {Eigen::Vector2d(100.125, 80.5), Eigen::Vector2d(200.0 / 3.0, 81.0),
                 Eigen::Vector2d(201.5, 180.25), Eigen::Vector2d(99.0, 179.0 + 1e-9)};
  v[0].q_valid = true;
  v[0].q << 0.125, -0.2, 1.0 / 7.0, 4.9e-320;
  v[0].truth = RawlogPose{-2.5, 0.5, -1.5 + 1e-15, 0.01, -0.02, 0.35};

  v[1].t = 1.0 / 30.0;
  v[1].frame = 1;
  v[1].u << 0.0, 0.0, 0.0, 0.0;
  v[1].detected = false;
  v[1].q_valid = false;

  v[2].t = 2.0 / 30.0;
  v[2].frame = 2;
  v[2].u << 1.0, std::nextafter(1.0, 2.0), -1e300, -0.9;
  v[2].detected = true;
  v[2].pixels = {Eigen::Vector2d(1, 2), Eigen::Vector2d(3, 4), Eigen::Vector2d(5, 6),
                 Eigen::Vector2d(7, 8)};
  v[2].q_valid = true;
  v[2].q << -0.0, 1e-300, 12345.678901234567, -M_PI;
  v[2].truth = RawlogPose{1.0 / 3.0, 2.0 / 3.0, -1.0, 0.1, 0.2, 3.5};  // yaw past pi
  return v;
}

const char* kConfigText = "controller: tcmpc\nkf: true\nsim:\n  seed: 1  # ünïcode\n";

void writeRun(const std::string& path, const std::vector<RawlogFrame>& frames,
              const std::string& images_dir = "") {
  RawlogWriter w(path, images_dir, camera());
  w.writeConfig(kConfigText);
  for (const auto& f : frames) w.write(f);
  w.close();
}

std::vector<RawlogRecord> readAll(RawlogReader& r) {
  std::vector<RawlogRecord> out;
  RawlogRecord rec;
  while (r.next(&rec)) out.push_back(rec);
  return out;
}

void expectSameFrame(const RawlogFrame& f, const RawlogRecord& r) {
  SCOPED_TRACE("frame " + std::to_string(f.frame));
  EXPECT_SAME_BITS(f.t, r.t);
  EXPECT_EQ(f.frame, r.frame);
  for (int i = 0; i < 4; ++i) EXPECT_SAME_BITS(f.u(i), r.u(i));
  EXPECT_EQ(f.detected, r.detected);
  for (int c = 0; c < 4; ++c) {
    EXPECT_SAME_BITS(f.pixels[c].x(), r.pixels[c].x());
    EXPECT_SAME_BITS(f.pixels[c].y(), r.pixels[c].y());
  }
  EXPECT_EQ(f.q_valid, r.q_valid);
  for (int i = 0; i < 4; ++i) EXPECT_SAME_BITS(f.q(i), r.q(i));
  ASSERT_EQ(f.truth.has_value(), r.truth.has_value());
  if (f.truth) {
    EXPECT_SAME_BITS(f.truth->x, r.truth->x);
    EXPECT_SAME_BITS(f.truth->y, r.truth->y);
    EXPECT_SAME_BITS(f.truth->z, r.truth->z);
    EXPECT_SAME_BITS(f.truth->roll, r.truth->roll);
    EXPECT_SAME_BITS(f.truth->pitch, r.truth->pitch);
    EXPECT_SAME_BITS(f.truth->yaw, r.truth->yaw);
  }
}

TEST(Rawlog, ConfigAndThreeFramesRoundTripExactToTheBit) {
  const fs::path d = freshDir("roundtrip");
  const auto frames = threeFrames();
  writeRun((d / "run.rawlog").string(), frames);

  RawlogReader r((d / "run.rawlog").string());
  EXPECT_EQ(r.config(), kConfigText);
  const auto recs = readAll(r);
  EXPECT_FALSE(r.truncated());
  ASSERT_EQ(recs.size(), frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    expectSameFrame(frames[i], recs[i]);
    EXPECT_EQ(recs[i].image_file, "");
    EXPECT_FALSE(recs[i].intrinsics.has_value());
  }
}

// rawlog-edit writes gzip: the reader takes that too.
TEST(Rawlog, GzipCompressedCopyReadsTheSameFrames) {
  const fs::path d = freshDir("gzip");
  const auto frames = threeFrames();
  writeRun((d / "run.rawlog").string(), frames);
  const std::string bytes = slurp(d / "run.rawlog");
  {
    mrpt::io::CFileGZOutputStream gz((d / "run.rawlog.gz").string());
    ASSERT_EQ(gz.Write(bytes.data(), bytes.size()), bytes.size());
  }
  ASSERT_NE(slurp(d / "run.rawlog.gz").substr(0, 2), bytes.substr(0, 2)) << "not compressed";

  RawlogReader r((d / "run.rawlog.gz").string());
  EXPECT_EQ(r.config(), kConfigText);
  const auto recs = readAll(r);
  EXPECT_FALSE(r.truncated());
  ASSERT_EQ(recs.size(), frames.size());
  for (size_t i = 0; i < frames.size(); ++i) expectSameFrame(frames[i], recs[i]);
}

// Reads the file with MRPT alone, to check which built-in class carries what.
TEST(Rawlog, MrptReadsTheDocumentedClassesLabelsAndStamps) {
  const fs::path d = freshDir("mrpt_view");
  const auto frames = threeFrames();
  writeRun((d / "run.rawlog").string(), frames);

  mrpt::io::CFileGZInputStream in((d / "run.rawlog").string());
  auto ar = mrpt::serialization::archiveFrom(in);
  auto next = [&] { return ar.ReadObject(); };

  auto config = std::dynamic_pointer_cast<mrpt::obs::CObservationComment>(next());
  ASSERT_TRUE(config);  // (MRPT does not store a comment's sensorLabel)
  EXPECT_EQ(config->text, kConfigText);

  using namespace mrpt::obs;
  for (const auto& f : frames) {
    SCOPED_TRACE("frame " + std::to_string(f.frame));
    const auto stamp = mrpt::Clock::fromDouble(f.t);

    auto imu = std::dynamic_pointer_cast<CObservationIMU>(next());
    ASSERT_TRUE(imu);
    EXPECT_EQ(imu->sensorLabel, "command");
    EXPECT_EQ(imu->timestamp, stamp);
    EXPECT_EQ(imu->get(IMU_X_VEL), f.u(0));
    EXPECT_EQ(imu->get(IMU_Y_VEL), f.u(1));
    EXPECT_EQ(imu->get(IMU_Z_VEL), f.u(2));
    EXPECT_EQ(imu->get(IMU_YAW_VEL), f.u(3));
    int present = 0;
    for (bool p : imu->dataIsPresent) present += p ? 1 : 0;
    EXPECT_EQ(present, 4) << "only the four command fields are present";

    if (f.truth) {
      auto truth = std::dynamic_pointer_cast<CObservationRobotPose>(next());
      ASSERT_TRUE(truth);
      EXPECT_EQ(truth->sensorLabel, "truth");
      EXPECT_EQ(truth->timestamp, stamp);
      const auto& m = truth->pose.mean;
      EXPECT_EQ(m.x(), f.truth->x);
      EXPECT_EQ(m.y(), f.truth->y);
      EXPECT_EQ(m.z(), f.truth->z);
      // CPose3D keeps a rotation matrix and gives angles wrapped to (-pi, pi].
      EXPECT_NEAR(std::remainder(m.yaw() - f.truth->yaw, 2 * M_PI), 0.0, 1e-12);
      EXPECT_NEAR(m.pitch(), f.truth->pitch, 1e-12);
      EXPECT_NEAR(m.roll(), f.truth->roll, 1e-12);
    }

    auto features = std::dynamic_pointer_cast<CObservationComment>(next());
    ASSERT_TRUE(features);
    EXPECT_EQ(features->timestamp, stamp);
    EXPECT_EQ(features->text.rfind("frame " + std::to_string(f.frame) + " t ", 0), 0u)
        << features->text;
  }
  EXPECT_THROW(next(), std::exception) << "nothing after the last frame";
}

TEST(Rawlog, FrameTextLineHasTheDocumentedForm) {
  const fs::path d = freshDir("line");
  RawlogFrame f;
  f.t = 0.4;
  f.frame = 12;
  f.detected = true;
  f.pixels = {Eigen::Vector2d(1, 2), Eigen::Vector2d(3, 4), Eigen::Vector2d(5, 6),
              Eigen::Vector2d(7, 8.5)};
  f.q_valid = true;
  f.q << 0.1, -0.2, 1, 0.05;
  f.truth = RawlogPose{1, 2, 3, 0.1, 0.2, 0.3};
  writeRun((d / "run.rawlog").string(), {f});

  mrpt::io::CFileGZInputStream in((d / "run.rawlog").string());
  auto ar = mrpt::serialization::archiveFrom(in);
  std::string line;
  for (int i = 0; i < 4; ++i) {
    auto o = ar.ReadObject();
    if (auto c = std::dynamic_pointer_cast<mrpt::obs::CObservationComment>(o))
      if (i > 0) line = c->text;  // not the config
  }
  EXPECT_EQ(line,
            "frame 12 t 0.4 detected 1 corners 1 2 3 4 5 6 7 8.5 q_valid 1 q 0.1 -0.2 1 0.05 "
            "truth 1 1 2 3 0.1 0.2 0.3");
}

vpImage<unsigned char> pattern(unsigned w, unsigned h, int seed) {
  vpImage<unsigned char> img(h, w);
  for (unsigned y = 0; y < h; ++y)
    for (unsigned x = 0; x < w; ++x)
      img[y][x] = static_cast<unsigned char>((x * 7 + y * 13 + seed * 31) % 256);
  return img;
}

TEST(Rawlog, FramesWithImagesWritePngsTheReaderFindsHoldingTheWrittenPixels) {
  const fs::path d = freshDir("images");
  const std::string path = (d / "run.rawlog").string();
  const auto k = camera();
  const auto img5 = pattern(k.width, k.height, 5);
  const auto img7 = pattern(k.width, k.height, 7);
  auto frames = threeFrames();
  frames[0].frame = 5;
  frames[0].image = &img5;
  frames[2].frame = 7;
  frames[2].image = &img7;
  writeRun(path, frames, imagesDirFor(path));

  EXPECT_TRUE(fs::exists(d / "run_Images" / "img_000005.png"));
  EXPECT_TRUE(fs::exists(d / "run_Images" / "img_000007.png"));
  EXPECT_EQ(std::distance(fs::directory_iterator(d / "run_Images"), fs::directory_iterator()), 2);

  RawlogReader r(path);
  const auto recs = readAll(r);
  ASSERT_EQ(recs.size(), 3u);
  const std::vector<const vpImage<unsigned char>*> expected{&img5, nullptr, &img7};
  for (size_t i = 0; i < 3; ++i) {
    SCOPED_TRACE("record " + std::to_string(i));
    expectSameFrame(frames[i], recs[i]);
    if (expected[i] == nullptr) {
      EXPECT_EQ(recs[i].image_file, "");
      continue;
    }
    char name[32];
    std::snprintf(name, sizeof name, "img_%06d.png", frames[i].frame);
    EXPECT_EQ(recs[i].image_file, fs::absolute(d / "run_Images" / name).string());
    ASSERT_TRUE(recs[i].intrinsics.has_value());
    EXPECT_EQ(recs[i].intrinsics->px, k.px);
    EXPECT_EQ(recs[i].intrinsics->py, k.py);
    EXPECT_EQ(recs[i].intrinsics->u0, k.u0);
    EXPECT_EQ(recs[i].intrinsics->v0, k.v0);
    EXPECT_EQ(recs[i].intrinsics->width, k.width);
    EXPECT_EQ(recs[i].intrinsics->height, k.height);

    mrpt::img::CImage png;
    ASSERT_TRUE(png.loadFromFile(recs[i].image_file, 0)) << recs[i].image_file;
    ASSERT_EQ(png.getWidth(), static_cast<size_t>(k.width));
    ASSERT_EQ(png.getHeight(), static_cast<size_t>(k.height));
    ASSERT_FALSE(png.isColor());
    int differing = 0;
    for (int y = 0; y < k.height; ++y)
      for (int x = 0; x < k.width; ++x) differing += *png(x, y) != (*expected[i])[y][x] ? 1 : 0;
    EXPECT_EQ(differing, 0);
  }
}

TEST(Rawlog, ImageOfTheWrongSizeIsRejected) {
  const fs::path d = freshDir("image_size");
  RawlogWriter w((d / "run.rawlog").string(), (d / "run_Images").string(), camera());
  const auto img = pattern(10, 10, 1);
  RawlogFrame f;
  f.image = &img;
  EXPECT_THROW(w.write(f), std::invalid_argument);
}

TEST(Rawlog, ReaderSeesEveryFrameBeforeClose) {
  const fs::path d = freshDir("flush");
  const std::string path = (d / "run.rawlog").string();
  const auto frames = threeFrames();
  RawlogWriter w(path, "", camera());
  w.writeConfig(kConfigText);
  for (size_t n = 1; n <= frames.size(); ++n) {
    w.write(frames[n - 1]);
    RawlogReader r(path);  // the writer is still open
    EXPECT_EQ(r.config(), kConfigText);
    const auto recs = readAll(r);
    EXPECT_FALSE(r.truncated());
    ASSERT_EQ(recs.size(), n);
    expectSameFrame(frames[n - 1], recs.back());
  }
  w.close();
}

TEST(Rawlog, TruncatedFileReadsTheCompleteFramesAndReportsTruncatedWithoutThrowing) {
  const fs::path d = freshDir("truncated");
  const std::string path = (d / "run.rawlog").string();
  auto frames = threeFrames();
  frames.push_back(frames[0]);
  frames.back().frame = 3;
  frames.back().t = 0.1;
  RawlogWriter w(path, "", camera());
  w.writeConfig(kConfigText);
  for (size_t i = 0; i + 1 < frames.size(); ++i) w.write(frames[i]);
  const auto boundary = fs::file_size(path);  // end of frame 2
  w.write(frames.back());
  w.close();
  const std::string bytes = slurp(path);
  ASSERT_GT(bytes.size(), boundary);

  // Every cut inside the last frame: the three frames before it, and truncated().
  const std::string cut = (d / "cut.rawlog").string();
  for (size_t len = boundary; len < bytes.size(); ++len) {
    SCOPED_TRACE("cut at " + std::to_string(len) + " of " + std::to_string(bytes.size()));
    std::ofstream(cut, std::ios::binary | std::ios::trunc).write(bytes.data(), len);
    RawlogReader r(cut);
    std::vector<RawlogRecord> recs;
    ASSERT_NO_THROW(recs = readAll(r));
    ASSERT_EQ(recs.size(), frames.size() - 1);
    EXPECT_EQ(r.truncated(), len != boundary) << "a cut at a frame boundary is a clean end";
    expectSameFrame(frames[2], recs.back());
  }
}

TEST(Rawlog, DamagedObjectBeforeTheEndThrowsNamingThePath) {
  const fs::path d = freshDir("damaged");
  writeRun((d / "run.rawlog").string(), threeFrames());
  std::string bytes = slurp(d / "run.rawlog");
  const std::string cls = "CObservationIMU";
  const size_t second = bytes.find(cls, bytes.find(cls) + 1);  // frame 1's command
  ASSERT_NE(second, std::string::npos);
  bytes[second] = 'X';  // a class MRPT does not know
  const std::string path = (d / "damaged.rawlog").string();
  std::ofstream(path, std::ios::binary) << bytes;

  RawlogReader r(path);
  RawlogRecord rec;
  EXPECT_TRUE(r.next(&rec));
  try {
    r.next(&rec);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(Rawlog, MissingFileThrowsNamingThePath) {
  const std::string path = (freshDir("missing") / "nothing_here.rawlog").string();
  try {
    RawlogReader r(path);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(Rawlog, TextFileThrowsNamingThePath) {
  const fs::path d = freshDir("text");
  for (const std::string& content : {std::string("controller: tcmpc\nkf: true\n"), std::string("x"),
                                     std::string("\x80\x05hello world", 13)}) {
    const std::string path = (d / "config.yaml").string();
    std::ofstream(path, std::ios::binary | std::ios::trunc) << content;
    try {
      RawlogReader r(path);
      FAIL() << "no exception for " << content;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("not an MRPT rawlog"), std::string::npos) << e.what();
    }
  }
}

TEST(Rawlog, UnwritablePathsThrowNamingThem) {
  const fs::path d = freshDir("unwritable");
  const std::string in_missing_dir = (d / "no_such_dir" / "run.rawlog").string();
  try {
    RawlogWriter w(in_missing_dir, "", camera());
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(in_missing_dir), std::string::npos) << e.what();
  }
  // A folder below a regular file cannot be created (even by root).
  std::ofstream(d / "file") << "x";
  const std::string images = (d / "file" / "run_Images").string();
  try {
    RawlogWriter w((d / "run.rawlog").string(), images, camera());
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(images), std::string::npos) << e.what();
  }
}

TEST(Rawlog, WriteErrorIsKeptAndThrownByCloseNamingTheFile) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  RawlogWriter w("/dev/full", "", camera());
  w.writeConfig(kConfigText);
  for (const auto& f : threeFrames()) EXPECT_NO_THROW(w.write(f));
  EXPECT_FALSE(w.ok());
  try {
    w.close();
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos) << e.what();
  }
}

TEST(Rawlog, ConfigAfterAFrameIsALogicError) {
  const fs::path d = freshDir("order");
  RawlogWriter w((d / "run.rawlog").string(), "", camera());
  w.write(threeFrames()[0]);
  EXPECT_THROW(w.writeConfig(kConfigText), std::logic_error);
}

TEST(Rawlog, SameInputTwiceGivesIdenticalBytes) {
  const auto k = camera();
  const auto img = pattern(k.width, k.height, 3);
  auto frames = threeFrames();
  frames[1].image = &img;
  std::vector<std::string> rawlogs, pngs;
  for (const char* name : {"same_a", "same_b"}) {
    const fs::path d = freshDir(name);
    const std::string path = (d / "run.rawlog").string();
    writeRun(path, frames, imagesDirFor(path));
    rawlogs.push_back(slurp(path));
    pngs.push_back(slurp(d / "run_Images" / "img_000001.png"));
  }
  ASSERT_FALSE(rawlogs[0].empty());
  EXPECT_TRUE(rawlogs[0] == rawlogs[1]) << "rawlog bytes differ";
  ASSERT_FALSE(pngs[0].empty());
  EXPECT_TRUE(pngs[0] == pngs[1]) << "PNG bytes differ";
}

// golden.rawlog was written by this writer from threeFrames() (TCMPC_WRITE_GOLDEN=1 rewrites
// it). ctest runs each test in its own process, so this also reads in a process that has
// written nothing.
TEST(Rawlog, GoldenFileReadsBackAndTheWriterStillWritesItsBytes) {
  const fs::path golden = goldenPath();
  if (std::getenv("TCMPC_WRITE_GOLDEN") != nullptr) {
    fs::create_directories(golden.parent_path());
    writeRun(golden.string(), threeFrames());
  }
  RawlogReader r(golden.string());
  EXPECT_EQ(r.config(), kConfigText);
  const auto recs = readAll(r);
  const auto frames = threeFrames();
  ASSERT_EQ(recs.size(), frames.size());
  for (size_t i = 0; i < frames.size(); ++i) expectSameFrame(frames[i], recs[i]);

  const fs::path d = freshDir("golden");
  writeRun((d / "run.rawlog").string(), frames);
  EXPECT_TRUE(slurp(d / "run.rawlog") == slurp(golden))
      << "the format changed: if on purpose, rerun with TCMPC_WRITE_GOLDEN=1";
}

}  // namespace
}  // namespace tcmpc::io
