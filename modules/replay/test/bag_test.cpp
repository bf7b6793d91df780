// The ROS bag source against bags written by an independent tool: Debian's python3-rosbag,
// run as a real process (test/write_bags.py). Its pixel functions and stamps are repeated
// here; the reader under test (rosbag_storage, C++) must give back exactly what was written.
#include <gtest/gtest.h>
#include <unistd.h>
#include <visp3/core/vpRGBa.h>
#include <visp3/io/vpImageIo.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "bag_source.h"
#include "tcmpc/common/luma.h"
#include "tcmpc/testing/files.h"

namespace tcmpc::replay {
namespace {
namespace fs = std::filesystem;
using Grey = vpImage<unsigned char>;

// write_bags.py's pixel functions of (x, y, frame k).
unsigned char M(int x, int y, int k) {
  return static_cast<unsigned char>((x + 2 * y + 7 * k) % 256);
}
unsigned char R(int x, int, int k) { return static_cast<unsigned char>((3 * x + 11 * k) % 256); }
unsigned char G(int x, int y, int) { return static_cast<unsigned char>((5 * y + x) % 256); }
unsigned char B(int x, int y, int k) { return static_cast<unsigned char>((x * y + 40 * k) % 256); }
unsigned char luma(int x, int y, int k) {
  return common::luma601(R(x, y, k), G(x, y, k), B(x, y, k));
}

// write_bags.py's header stamps: 1700000000 s + k * 33333333 ns.
double tOf(int k) { return k * 33333333e-9; }

template <class F>
Grey expected(int w, int h, int k, F f) {
  Grey g(static_cast<unsigned>(h), static_cast<unsigned>(w));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) g[y][x] = f(x, y, k);
  return g;
}
Grey mono(int w, int h, int k) { return expected(w, h, k, M); }
Grey colour(int w, int h, int k) { return expected(w, h, k, luma); }

/// Where the first pixel of `a` and `b` differ, or "" when the images are identical.
std::string difference(const Grey& a, const Grey& b) {
  if (a.getWidth() != b.getWidth() || a.getHeight() != b.getHeight())
    return std::to_string(a.getWidth()) + "x" + std::to_string(a.getHeight()) + " vs " +
           std::to_string(b.getWidth()) + "x" + std::to_string(b.getHeight());
  for (unsigned y = 0; y < a.getHeight(); ++y)
    for (unsigned x = 0; x < a.getWidth(); ++x)
      if (a[y][x] != b[y][x])
        return "(" + std::to_string(x) + ", " + std::to_string(y) +
               "): " + std::to_string(a[y][x]) + " vs " + std::to_string(b[y][x]);
  return "";
}

std::vector<SourceFrame> readAll(FrameSource& s) {
  std::vector<SourceFrame> out;
  while (auto f = s.next()) out.push_back(std::move(*f));
  return out;
}

SourceOptions onTopic(const std::string& topic) {
  SourceOptions o;
  o.topic = topic;
  return o;
}

/// The InputError's message from opening and reading `path` ("" when there is none).
std::string errorOf(const std::string& path, const SourceOptions& o = {}) {
  try {
    auto s = openBag(path, o);
    readAll(*s);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void writeBytes(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// The bags: under ctest the fixture test replay_bags_written has written them once for every
// test (TCMPC_ROS1_BAGS names the folder); otherwise the program writes them into a fresh
// folder of its own. A missing python3-rosbag fails each test with what to do (it never
// skips).
class BagTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("tcmpc_bag_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    if (const char* written = std::getenv("TCMPC_ROS1_BAGS"); written && *written) {
      bags_ = written;
      if (!fs::is_directory(bags_))
        error_ = "TCMPC_ROS1_BAGS names " + bags_.string() +
                 ", which is no folder: the fixture test replay_bags_written did not run";
      return;
    }
    bags_ = dir_ / "bags";
    const fs::path script = fs::path(TCMPC_SOURCE_DIR) / "modules/replay/test/write_bags.py";
    if (!fs::exists(script)) {
      error_ = "missing " + script.string();
      return;
    }
    const fs::path log = dir_ / "write_bags.log";
    const std::string cmd = std::string("\"") + TCMPC_PYTHON3 + "\" \"" + script.string() +
                            "\" \"" + bags_.string() + "\" >\"" + log.string() + "\" 2>&1";
    const int status = std::system(cmd.c_str());
    if (status != 0)
      error_ = cmd + " failed (status " + std::to_string(status) + "):\n" + testing::slurp(log) +
               "\nThe test bags are written with Debian's python3-rosbag and "
               "python3-sensor-msgs: run scripts/setup.sh";
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  void SetUp() override { ASSERT_TRUE(error_.empty()) << error_; }

  static std::string bag(const std::string& name) { return (bags_ / name).string(); }
  static fs::path scratch(const std::string& name) {
    const fs::path d = dir_ / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }

  static inline fs::path dir_;   // this process's scratch folders
  static inline fs::path bags_;  // the bags, read only
  static inline std::string error_;
};

// GIVEN mono8 frames with camera_info and an IMU topic between them, WHEN read, THEN every
// frame comes back byte-exact, in order, timed by header.stamp from the first frame.
TEST_F(BagTest, Mono8FramesByteExactWithHeaderStamps) {
  const std::string path = bag("mono8.bag");
  auto s = openBag(path, {});
  EXPECT_EQ(s->describe(), "ROS bag " + path +
                               ", topic /cam/image_raw (sensor_msgs/Image, 5 frames, camera_info)");
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 5u);
  for (int k = 0; k < 5; ++k) {
    const SourceFrame& f = frames[k];
    ASSERT_TRUE(f.ok) << f.error;
    EXPECT_EQ(f.index, k);
    EXPECT_NEAR(f.t, tOf(k), 1e-9) << "frame " << k;
    EXPECT_EQ(difference(f.image, mono(64, 48, k)), "") << "frame " << k;
    EXPECT_GT(f.decode_us, 0.0);
    EXPECT_FALSE(f.have_attitude);  // a bag's images carry no attitude
  }
  EXPECT_EQ(frames[1].name, "/cam/image_raw @ 1700000000.033333333");
  EXPECT_FALSE(s->next().has_value());
}

// The same frames in bz2- and lz4-compressed chunks read the same; no camera_info topic,
// no intrinsics.
TEST_F(BagTest, CompressedChunksReadTheSame) {
  for (const char* name : {"mono8_bz2.bag", "mono8_lz4.bag"}) {
    auto s = openBag(bag(name), {});
    EXPECT_FALSE(s->intrinsics().has_value()) << name;
    EXPECT_EQ(s->describe().find("camera_info"), std::string::npos) << s->describe();
    const auto frames = readAll(*s);
    ASSERT_EQ(frames.size(), 5u) << name;
    for (int k = 0; k < 5; ++k) {
      ASSERT_TRUE(frames[k].ok) << name << ": " << frames[k].error;
      EXPECT_NEAR(frames[k].t, tOf(k), 1e-9);
      EXPECT_EQ(difference(frames[k].image, mono(64, 48, k)), "") << name << " frame " << k;
    }
  }
}

// header.stamp zero (a driver that does not stamp): the bag's receive time is the time.
TEST_F(BagTest, ZeroStampFallsBackToReceiveTime) {
  auto s = openBag(bag("zero_stamp.bag"), {});
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(frames[k].ok) << frames[k].error;
    EXPECT_NEAR(frames[k].t, 0.05 * k, 1e-9);
  }
  EXPECT_EQ(frames[1].name, "/cam/image_raw @ 100.050000000");
}

// CameraInfo beside the image topic gives K (the first message's, not a later one's) and
// the size.
TEST_F(BagTest, CameraInfoGivesTheIntrinsics) {
  auto s = openBag(bag("mono8.bag"), {});
  const auto k = s->intrinsics();
  ASSERT_TRUE(k.has_value());
  EXPECT_DOUBLE_EQ(k->px, 500.5);
  EXPECT_DOUBLE_EQ(k->py, 501.25);
  EXPECT_DOUBLE_EQ(k->u0, 31.5);
  EXPECT_DOUBLE_EQ(k->v0, 23.75);
  EXPECT_EQ(k->width, 64);
  EXPECT_EQ(k->height, 48);
}

// Every raw encoding: colour to BT.601 luma, mono16 by its high byte (either endianness),
// YUV 4:2:2 by Y, padded rows by step; an unknown encoding or short data skips that frame
// (ok false, saying why) and the next one is still read.
TEST_F(BagTest, EncodingsToGreyAndUnreadableFramesSkipped) {
  auto s = openBag(bag("encodings.bag"), {});
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 13u);
  const char* what[] = {"mono8",
                        "rgb8",
                        "bgr8",
                        "rgba8",
                        "bgra8",
                        "mono16 little-endian",
                        "mono16 big-endian",
                        "yuv422 (UYVY)",
                        "yuv422_yuy2 (YUYV)",
                        "32FC1",
                        "rgb8 padded",
                        "short mono8",
                        "mono8"};
  for (int k : {0, 5, 6, 7, 8, 12}) {
    ASSERT_TRUE(frames[k].ok) << what[k] << ": " << frames[k].error;
    EXPECT_EQ(difference(frames[k].image, mono(8, 6, k)), "") << what[k];
  }
  for (int k : {1, 2, 3, 4, 10}) {
    ASSERT_TRUE(frames[k].ok) << what[k] << ": " << frames[k].error;
    EXPECT_EQ(difference(frames[k].image, colour(8, 6, k)), "") << what[k];
  }
  EXPECT_FALSE(frames[9].ok);
  EXPECT_NE(frames[9].error.find("'32FC1'"), std::string::npos) << frames[9].error;
  EXPECT_FALSE(frames[11].ok);
  EXPECT_NE(frames[11].error.find("47"), std::string::npos) << frames[11].error;  // bytes it has
  for (int k = 0; k < 13; ++k) {
    EXPECT_EQ(frames[k].index, k);
    EXPECT_NEAR(frames[k].t, tOf(k), 1e-9) << what[k];  // skipped frames keep their time
  }
}

// CompressedImage PNGs decode exactly (grey as is, RGB to luma); a corrupt and an empty
// one are skipped with ok false and the frame after them is read; the image_transport
// topic's camera_info is its camera's.
TEST_F(BagTest, CompressedPngRoundTripAndCorruptFramesSkipped) {
  const std::string path = bag("compressed.bag");
  auto s = openBag(path, {});
  EXPECT_EQ(s->describe(), "ROS bag " + path +
                               ", topic /cam/image_raw/compressed (sensor_msgs/CompressedImage, "
                               "5 frames, camera_info)");
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 5u);
  ASSERT_TRUE(frames[0].ok) << frames[0].error;
  EXPECT_EQ(difference(frames[0].image, mono(24, 16, 0)), "");
  ASSERT_TRUE(frames[1].ok) << frames[1].error;
  EXPECT_EQ(difference(frames[1].image, colour(24, 16, 1)), "");
  EXPECT_FALSE(frames[2].ok);
  EXPECT_NE(frames[2].error.find("decode"), std::string::npos) << frames[2].error;
  EXPECT_FALSE(frames[3].ok);
  EXPECT_NE(frames[3].error.find("empty"), std::string::npos) << frames[3].error;
  ASSERT_TRUE(frames[4].ok) << frames[4].error;
  EXPECT_EQ(difference(frames[4].image, mono(24, 16, 4)), "");
  EXPECT_NEAR(frames[4].t, tOf(4), 1e-9);
  const auto k = s->intrinsics();
  ASSERT_TRUE(k.has_value());
  EXPECT_DOUBLE_EQ(k->px, 300.0);
  EXPECT_DOUBLE_EQ(k->py, 310.0);
  EXPECT_DOUBLE_EQ(k->u0, 12.0);
  EXPECT_DOUBLE_EQ(k->v0, 8.0);
  EXPECT_EQ(k->width, 24);
  EXPECT_EQ(k->height, 16);
}

// rgb8 and bgr8 of the same scene give its BT.601 luma.
TEST_F(BagTest, RgbAndBgrGiveTheLuma) {
  for (const char* topic : {"/rgb/image", "/bgr/image"}) {
    auto s = openBag(bag("colour.bag"), onTopic(topic));
    const auto frames = readAll(*s);
    ASSERT_EQ(frames.size(), 3u) << topic;
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(frames[k].ok) << topic << ": " << frames[k].error;
      EXPECT_EQ(difference(frames[k].image, colour(40, 30, k)), "") << topic << " frame " << k;
    }
  }
}

// On the image side: the frames of a bag and the same images
// written as PNG files by ViSP, replayed from their folder, are the same grey images
// (colour and mono).
TEST_F(BagTest, SameGreyAsTheSameImagesFromAFolder) {
  struct Case {
    std::string bag, topic;
    int w, h, n;
    bool colour;
  };
  for (const Case& c : {Case{"colour.bag", "/rgb/image", 40, 30, 3, true},
                        Case{"colour.bag", "/bgr/image", 40, 30, 3, true},
                        Case{"mono8.bag", "", 64, 48, 5, false}}) {
    const fs::path folder = scratch("png_" + c.topic.substr(c.topic.rfind('/') + 1) + c.bag);
    for (int k = 0; k < c.n; ++k) {
      const std::string file = (folder / ("frame" + std::to_string(k) + ".png")).string();
      if (c.colour) {
        vpImage<vpRGBa> rgb(static_cast<unsigned>(c.h), static_cast<unsigned>(c.w));
        for (int y = 0; y < c.h; ++y)
          for (int x = 0; x < c.w; ++x) rgb[y][x] = vpRGBa(R(x, y, k), G(x, y, k), B(x, y, k));
        vpImageIo::write(rgb, file);
      } else {
        vpImageIo::write(mono(c.w, c.h, k), file);
      }
    }
    SourceOptions folder_options;
    folder_options.fps = 30.0;
    auto from_folder = openSource(folder.string(), folder_options);
    auto from_bag = openBag(bag(c.bag), onTopic(c.topic));
    const auto a = readAll(*from_bag), b = readAll(*from_folder);
    ASSERT_EQ(a.size(), static_cast<size_t>(c.n)) << c.bag << " " << c.topic;
    ASSERT_EQ(b.size(), a.size()) << folder;
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_TRUE(a[i].ok && b[i].ok) << a[i].error << b[i].error;
      EXPECT_EQ(difference(a[i].image, b[i].image), "") << c.bag << " " << c.topic << " " << i;
    }
  }
}

// Two image topics and no --topic: the error lists both, with types and counts; --topic
// picks one (whose camera_info is the bag's only CameraInfo topic); a topic that is not
// there, or not an image, is an error listing the image topics.
TEST_F(BagTest, SeveralImageTopicsNeedTopic) {
  const std::string path = bag("two_topics.bag");
  const std::string left = "/left/image_raw (sensor_msgs/Image, 2 messages)";
  const std::string right = "/right/image_raw/compressed (sensor_msgs/CompressedImage, 3 messages)";
  const std::string e = errorOf(path);
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("--topic"), std::string::npos) << e;
  EXPECT_NE(e.find(left), std::string::npos) << e;
  EXPECT_NE(e.find(right), std::string::npos) << e;
  EXPECT_EQ(e.find("/stereo/info"), std::string::npos) << e;

  auto s = openBag(path, onTopic("/right/image_raw/compressed"));
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(difference(frames[k].image, mono(8, 6, k)), "") << k;
  ASSERT_TRUE(s->intrinsics().has_value());
  EXPECT_DOUBLE_EQ(s->intrinsics()->px, 40.0);

  for (const char* topic : {"/nope", "/stereo/info"}) {
    const std::string t = errorOf(path, onTopic(topic));
    EXPECT_NE(t.find(topic), std::string::npos) << t;
    EXPECT_NE(t.find(left), std::string::npos) << t;
    EXPECT_NE(t.find(right), std::string::npos) << t;
  }
  EXPECT_NE(errorOf(path, onTopic("/stereo/info")).find("not an image"), std::string::npos);
}

// No image topic: the error lists every topic with its type; an empty bag says so.
TEST_F(BagTest, NoImageTopicListsWhatTheBagHas) {
  const std::string e = errorOf(bag("no_image.bag"));
  EXPECT_NE(e.find("no image topic"), std::string::npos) << e;
  EXPECT_NE(e.find("/imu (sensor_msgs/Imu, 4 messages)"), std::string::npos) << e;
  EXPECT_NE(e.find("/cam/camera_info (sensor_msgs/CameraInfo, 1 message)"), std::string::npos) << e;
  const std::string empty = errorOf(bag("empty.bag"));
  EXPECT_NE(empty.find("no messages"), std::string::npos) << empty;
}

// A frame of another size ends the sequence with an error naming it (index and stamp).
TEST_F(BagTest, MixedSizesNameTheFrame) {
  auto s = openBag(bag("mixed_sizes.bag"), {});
  ASSERT_TRUE(s->next().has_value());
  ASSERT_TRUE(s->next().has_value());
  try {
    s->next();
    FAIL() << "the 20x12 frame after 16x12 ones was accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("frame 2"), std::string::npos) << m;
    EXPECT_NE(m.find("/cam/image_raw @ 1700000000.066666666"), std::string::npos) << m;
    EXPECT_NE(m.find("20x12"), std::string::npos) << m;
    EXPECT_NE(m.find("16x12"), std::string::npos) << m;
  }
}

// Files that are not (whole) bags: truncated anywhere (header, records, chunks, index),
// random bytes, a bag's magic line then noise, empty, missing, a folder. Each is an
// InputError naming the path; none crashes the program.
TEST_F(BagTest, TruncatedAndNonBagFilesAreInputErrors) {
  const fs::path d = scratch("bad");
  const std::string whole = testing::slurp(bag("mono8.bag"));
  ASSERT_GT(whole.size(), 10000u);
  std::vector<fs::path> files;
  for (size_t cut : {size_t{5}, size_t{20}, size_t{100}, size_t{4200}, whole.size() / 3,
                     whole.size() / 2, whole.size() - 300, whole.size() - 1}) {
    files.push_back(d / ("cut_" + std::to_string(cut) + ".bag"));
    writeBytes(files.back(), whole.substr(0, cut));
  }
  std::mt19937 rng(20240610);
  std::uniform_int_distribution<int> byte(0, 255);
  std::string noise(8192, '\0');
  for (char& c : noise) c = static_cast<char>(byte(rng));
  files.push_back(d / "random.bag");
  writeBytes(files.back(), noise);
  files.push_back(d / "magic_then_noise.bag");
  writeBytes(files.back(), "#ROSBAG V2.0\n" + noise);
  files.push_back(d / "empty.bag");
  writeBytes(files.back(), "");
  files.push_back(d / "missing.bag");
  files.push_back(d / "folder.bag");
  fs::create_directories(files.back());
  for (const fs::path& f : files) {
    const std::string e = errorOf(f.string());
    EXPECT_NE(e.find(f.string()), std::string::npos) << f << ": '" << e << "'";
  }
}

// A bag whose recording was not closed (the file header's index_pos still 0, as `rosbag
// record` leaves it when killed): an InputError that says to reindex it.
TEST_F(BagTest, UnindexedBagSaysReindex) {
  std::string bytes = testing::slurp(bag("mono8.bag"));
  const size_t p = bytes.find("index_pos=");
  ASSERT_NE(p, std::string::npos);
  bytes.replace(p + 10, 8, std::string(8, '\0'));
  const fs::path file = scratch("unindexed") / "unindexed.bag";
  writeBytes(file, bytes);
  const std::string e = errorOf(file.string());
  EXPECT_NE(e.find(file.string()), std::string::npos) << e;
  EXPECT_NE(e.find("reindex"), std::string::npos) << e;
}

// A garbled bz2 chunk in an indexed bag costs its frame (ok false, saying why), not the
// replay: the frames before and after it are read exactly.
TEST_F(BagTest, CorruptChunkSkipsItsFrame) {
  std::string bytes = testing::slurp(bag("mono8_chunks_bz2.bag"));
  std::vector<size_t> streams;  // each chunk's bz2 stream starts with "BZh"
  for (size_t p = bytes.find("BZh"); p != std::string::npos; p = bytes.find("BZh", p + 1))
    streams.push_back(p);
  ASSERT_EQ(streams.size(), 5u) << "one bz2 chunk per frame";
  for (size_t i = 10; i < 60; ++i) bytes[streams[2] + i] = '\x55';
  const fs::path file = scratch("chunk") / "garbled.bag";
  writeBytes(file, bytes);
  auto s = openBag(file.string(), {});
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 5u);
  EXPECT_FALSE(frames[2].ok);
  EXPECT_FALSE(frames[2].error.empty());
  for (int k : {0, 1, 3, 4}) {
    ASSERT_TRUE(frames[k].ok) << k << ": " << frames[k].error;
    EXPECT_EQ(difference(frames[k].image, mono(64, 48, k)), "") << k;
  }
}

}  // namespace
}  // namespace tcmpc::replay
