#include "tcmpc/replay/source.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "tcmpc/common/luma.h"
#include "tcmpc/io/rawlog.h"
#include "tcmpc/testing/files.h"

namespace tcmpc::replay {
namespace {
namespace fs = std::filesystem;

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("tcmpc_replay_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A grey image whose pixels say which frame it is: (x + 3 y + 17 k) mod 256.
cv::Mat frameImage(int k, int w = 64, int h = 48) {
  cv::Mat m(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      m.at<unsigned char>(y, x) = static_cast<unsigned char>(x + 3 * y + 17 * k);
  return m;
}

bool sameAs(const vpImage<unsigned char>& a, const cv::Mat& m) {
  if (static_cast<int>(a.getWidth()) != m.cols || static_cast<int>(a.getHeight()) != m.rows)
    return false;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      if (a[y][x] != m.at<unsigned char>(y, x)) return false;
  return true;
}

std::vector<SourceFrame> readAll(FrameSource& s) {
  std::vector<SourceFrame> out;
  while (auto f = s.next()) out.push_back(std::move(*f));
  return out;
}

std::string errorOf(const std::string& path, const SourceOptions& o = {}) {
  try {
    auto s = openSource(path, o);
    readAll(*s);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// GIVEN a folder of images named without leading zeros, WHEN opened, THEN they come in
// natural order (img2 before img10), byte-exact, with times from --fps and no capture time.
TEST(FolderSource, NaturalOrderExactPixelsAndTimesFromFps) {
  const fs::path d = freshDir("natural");
  for (int k : {0, 1, 2, 10, 11})
    cv::imwrite((d / ("img" + std::to_string(k) + ".png")).string(), frameImage(k));
  SourceOptions o;
  o.fps = 20.0;
  auto s = openSource(d.string(), o);
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 5u);
  const int want[] = {0, 1, 2, 10, 11};
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_TRUE(frames[i].ok) << frames[i].error;
    EXPECT_EQ(frames[i].name, "img" + std::to_string(want[i]) + ".png");
    EXPECT_TRUE(sameAs(frames[i].image, frameImage(want[i]))) << frames[i].name;
    EXPECT_DOUBLE_EQ(frames[i].t, i / 20.0);
    EXPECT_TRUE(std::isnan(frames[i].capture_s));  // files do not know when they were taken
  }
}

// timestamps.txt beside the images gives their times (from the first), over --fps.
TEST(FolderSource, TimestampsFileWinsOverFps) {
  const fs::path d = freshDir("stamps");
  for (int k = 0; k < 3; ++k)
    cv::imwrite((d / ("f_" + std::to_string(k) + ".pgm")).string(), frameImage(k));
  std::ofstream(d / "timestamps.txt") << "100.5\n100.55\n\n100.625\n";
  SourceOptions o;
  o.fps = 30.0;
  const auto frames = readAll(*openSource(d.string(), o));
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_NEAR(frames[1].t, 0.05, 1e-12);
  EXPECT_NEAR(frames[2].t, 0.125, 1e-12);
  std::ofstream(d / "timestamps.txt") << "1\n2\n";
  EXPECT_NE(errorOf(d.string()).find("2 times for 3 images"), std::string::npos);
  std::ofstream(d / "timestamps.txt") << "1\n3\n2\n";
  EXPECT_NE(errorOf(d.string()).find("times must increase"), std::string::npos);
}

// Colour files become the project's grey (BT.601 luma, the formula of every colour input).
TEST(FolderSource, ColourBecomesTheProjectsLuma) {
  const fs::path d = freshDir("colour");
  cv::Mat bgr(4, 5, CV_8UC3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 5; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(10 * x, 40 * y, 200 - 7 * x);
  cv::imwrite((d / "a.ppm").string(), bgr);
  SourceOptions o;
  o.fps = 1.0;
  const auto frames = readAll(*openSource(d.string(), o));
  ASSERT_EQ(frames.size(), 1u);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 5; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      EXPECT_EQ(frames[0].image[y][x], common::luma601(p[2], p[1], p[0])) << x << "," << y;
    }
}

// A truncated PNG and a file of garbage are skipped with a reason, and the frames after
// them still come; their index keeps counting.
TEST(FolderSource, CorruptAndTruncatedFramesAreSkippedAndTheRunGoesOn) {
  const fs::path d = freshDir("corrupt");
  for (int k = 0; k < 4; ++k)
    cv::imwrite((d / ("img" + std::to_string(k) + ".png")).string(), frameImage(k));
  const std::string png = testing::slurp(d / "img1.png");
  std::ofstream(d / "img1.png", std::ios::binary) << png.substr(0, png.size() / 2);
  std::ofstream(d / "img2.png", std::ios::binary) << "not a png at all";
  SourceOptions o;
  o.fps = 10.0;
  const auto frames = readAll(*openSource(d.string(), o));
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_TRUE(frames[0].ok);
  EXPECT_FALSE(frames[1].ok);
  EXPECT_FALSE(frames[2].ok);
  EXPECT_FALSE(frames[1].error.empty());
  EXPECT_TRUE(frames[3].ok);
  EXPECT_EQ(frames[3].index, 3);
  EXPECT_TRUE(sameAs(frames[3].image, frameImage(3)));
}

// A frame whose size differs from the first ends the sequence with an error naming it.
TEST(FolderSource, AFrameOfAnotherSizeIsAnErrorNamingIt) {
  const fs::path d = freshDir("sizes");
  cv::imwrite((d / "a0.png").string(), frameImage(0));
  cv::imwrite((d / "a1.png").string(), frameImage(1, 80, 60));
  SourceOptions o;
  o.fps = 10.0;
  const std::string e = errorOf(d.string(), o);
  EXPECT_NE(e.find("a1.png (frame 1) is 80x60, the first frame 64x48"), std::string::npos) << e;
}

// Both dimensions count: a frame of the first's width but another height is refused.
TEST(FolderSource, AFrameOfTheSameWidthButAnotherHeightIsAnErrorNamingIt) {
  const fs::path d = freshDir("heights");
  cv::imwrite((d / "a0.png").string(), frameImage(0));
  cv::imwrite((d / "a1.png").string(), frameImage(1, 64, 60));
  SourceOptions o;
  o.fps = 10.0;
  const std::string e = errorOf(d.string(), o);
  EXPECT_NE(e.find("a1.png (frame 1) is 64x60, the first frame 64x48"), std::string::npos) << e;
}

// Our rawlog read back: every frame, the first included (it is read ahead for the
// calibration), in order, with its own pixels and time.
TEST(RawlogSource, EveryFrameComesBackTheFirstIncludedWithItsPixelsAndTime) {
  const fs::path d = freshDir("rawlog_frames");
  features::CameraIntrinsics k;
  k.width = 64;
  k.height = 48;
  k.px = k.py = 80.0;
  k.u0 = 32.0;
  k.v0 = 24.0;
  std::vector<cv::Mat> mats;
  {
    io::RawlogWriter w((d / "run.rawlog").string(), (d / "run_Images").string(), k);
    w.writeConfig("sim: {}\n");
    for (int i = 0; i < 3; ++i) {
      mats.push_back(frameImage(i));
      vpImage<unsigned char> img(48, 64);
      for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x) img[y][x] = mats.back().at<unsigned char>(y, x);
      io::RawlogFrame f;
      f.t = 0.25 * i;
      f.frame = i;
      f.image = &img;
      w.write(f);
    }
    w.close();
  }
  auto s = openSource((d / "run.rawlog").string(), {});
  const std::vector<SourceFrame> frames = readAll(*s);
  ASSERT_EQ(frames.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(frames[i].ok) << frames[i].error;
    EXPECT_EQ(frames[i].index, i);
    EXPECT_NEAR(frames[i].t, 0.25 * i, 1e-6);
    EXPECT_TRUE(sameAs(frames[i].image, mats[i])) << "frame " << i;
  }
  EXPECT_FALSE(s->truncated());
}

TEST(OpenSource, MissingPathEmptyFolderNoTimesAndNonSequencesAreClearErrors) {
  const fs::path d = freshDir("errors");
  EXPECT_NE(errorOf((d / "nope").string()).find("nope: no such file or folder"), std::string::npos);
  EXPECT_NE(errorOf(d.string()).find("no images (png, jpg, jpeg, pgm, ppm) in this folder"),
            std::string::npos);
  cv::imwrite((d / "one.png").string(), frameImage(0));
  EXPECT_NE(errorOf(d.string()).find("no timestamps: give --fps F"), std::string::npos);
  EXPECT_NE(errorOf((d / "one.png").string()).find("one image is not a sequence"),
            std::string::npos);
  std::ofstream(d / "notes.txt") << "hello";
  EXPECT_NE(errorOf((d / "notes.txt").string()).find("not a folder, an image pattern"),
            std::string::npos);
  EXPECT_NE(errorOf("").find("--input: must name"), std::string::npos);
}

// img-%04d.png starting at 1, ending at the first missing number.
TEST(PatternSource, ReadsFromTheFirstIndexToTheFirstGap) {
  const fs::path d = freshDir("pattern");
  for (int k : {1, 2, 3, 5}) {
    char name[32];
    std::snprintf(name, sizeof name, "img-%04d.png", k);
    cv::imwrite((d / name).string(), frameImage(k));
  }
  SourceOptions o;
  o.fps = 10.0;
  auto s = openSource((d / "img-%04d.png").string(), o);
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].name, "img-0001.png");
  EXPECT_TRUE(sameAs(frames[2].image, frameImage(3)));
  EXPECT_NE(s->describe().find("3 images from index 1"), std::string::npos);
  EXPECT_NE(errorOf((d / "x-%04d.png").string(), o).find("no file matches"), std::string::npos);
  EXPECT_NE(errorOf((d / "x-%s-%d.png").string(), o).find("one %d"), std::string::npos);
}

// A video (OpenCV's own MJPEG writer, so no codec package is needed): every frame, in
// order, at the container's frame rate, within JPEG's loss of the original.
TEST(VideoSource, FramesInOrderAtTheContainersRate) {
  const fs::path d = freshDir("video");
  const std::string file = (d / "clip.avi").string();
  {
    cv::VideoWriter w(file, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0,
                      cv::Size(64, 48), true);
    ASSERT_TRUE(w.isOpened());
    for (int k = 0; k < 12; ++k) {
      cv::Mat bgr;
      cv::merge(std::vector<cv::Mat>(3, frameImage(k)), bgr);  // grey as colour: luma = grey
      w.write(bgr);
    }
  }
  auto s = openSource(file, {});
  const auto frames = readAll(*s);
  ASSERT_EQ(frames.size(), 12u);
  for (size_t k = 0; k < frames.size(); ++k) {
    ASSERT_TRUE(frames[k].ok) << frames[k].error;
    EXPECT_DOUBLE_EQ(frames[k].t, k / 25.0);
    const cv::Mat want = frameImage(static_cast<int>(k));
    double sum = 0.0;
    for (int y = 0; y < want.rows; ++y)
      for (int x = 0; x < want.cols; ++x)
        sum += std::abs(frames[k].image[y][x] - want.at<unsigned char>(y, x));
    EXPECT_LT(sum / (want.rows * want.cols), 8.0) << "frame " << k;  // JPEG's loss
  }
  std::ofstream(d / "broken.mp4") << "not a video";
  EXPECT_NE(errorOf((d / "broken.mp4").string()).find("OpenCV cannot open the video"),
            std::string::npos);
}

// GIVEN a pattern whose %d pads past 32 digits, WHEN opened, THEN it is refused as a bad
// option naming the pattern, before any file is probed (each probe would write the pad).
TEST(PatternSource, AWidthAbove32DigitsIsRefusedNamingThePattern) {
  const fs::path d = freshDir("wide_pattern");
  cv::imwrite((d / "img_0.png").string(), frameImage(0));
  const std::string pattern = (d / "img_%999999999d.png").string();
  try {
    openSource(pattern, {});
    FAIL() << "accepted " << pattern;
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), pattern +
                                         ": the pattern's %999999999d pads the number to "
                                         "999999999 digits: the width must be at most 32 "
                                         "(e.g. img-%06d.png)");
  }
  cv::imwrite((d / ("img_" + std::string(31, '0') + "0.png")).string(), frameImage(0));
  SourceOptions o;  // the widest pattern allowed still reads
  o.fps = 10.0;
  EXPECT_EQ(readAll(*openSource((d / "img_%032d.png").string(), o)).size(), 1u);
}

// GIVEN a PNG whose header claims 60000x60000 px (OpenCV refuses to allocate it, by
// throwing), THEN it is a skipped frame naming the file, and the next frame is read.
/// A copy of an 8x8 PNG whose IHDR claims w x h (its CRC recomputed).
std::string pngClaiming(const fs::path& dir, uint32_t w, uint32_t h) {
  cv::Mat small(8, 8, CV_8UC1, cv::Scalar(0));
  cv::imwrite((dir / "small.png").string(), small);
  std::string png = testing::slurp(dir / "small.png");
  fs::remove(dir / "small.png");
  // IHDR's width and height (bytes 16..23), then its CRC (bytes 29..32) recomputed.
  const auto put32 = [&png](size_t at, uint32_t v) {
    for (int k = 0; k < 4; ++k) png[at + k] = static_cast<char>(v >> (24 - 8 * k));
  };
  put32(16, w);
  put32(20, h);
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 12; i < 29; ++i) {
    c ^= static_cast<unsigned char>(png[i]);
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  put32(29, c ^ 0xFFFFFFFFu);
  return png;
}

// A header claiming more pixels than OpenCV allocates (60000x60000), or fewer but still
// more than a camera frame has (20000x20000: OpenCV would spend seconds and 400 MB on
// it), is a skipped frame naming the file, refused before decoding.
TEST(FolderSource, AHeaderClaimingAHugeImageIsASkippedFrame) {
  for (const uint32_t side : {60000u, 20000u}) {
    const fs::path d = freshDir("huge_header_" + std::to_string(side));
    cv::imwrite((d / "img0.png").string(), frameImage(0));
    cv::imwrite((d / "img2.png").string(), frameImage(2));
    std::ofstream(d / "img1.png", std::ios::binary) << pngClaiming(d, side, side);
    SourceOptions o;
    o.fps = 10.0;
    const auto frames = readAll(*openSource(d.string(), o));
    ASSERT_EQ(frames.size(), 3u);
    EXPECT_TRUE(frames[0].ok);
    EXPECT_FALSE(frames[1].ok);
    EXPECT_NE(frames[1].error.find("cannot decode the image " + (d / "img1.png").string() +
                                   " (its header claims " + std::to_string(side) + "x" +
                                   std::to_string(side)),
              std::string::npos)
        << frames[1].error;
    EXPECT_TRUE(frames[2].ok);
  }
}

// The same for a binary PGM and a JPEG whose frame header claims 20000x20000.
TEST(FolderSource, PgmAndJpegHeadersClaimingAHugeImageAreSkippedFrames) {
  const fs::path d = freshDir("huge_pgm_jpeg");
  std::ofstream(d / "a.pgm", std::ios::binary) << "P5\n20000 20000\n255\n" << std::string(64, '\0');
  cv::imwrite((d / "small.jpg").string(), frameImage(0));
  std::string jpg = testing::slurp(d / "small.jpg");
  fs::remove(d / "small.jpg");
  const size_t sof = jpg.find("\xFF\xC0");
  ASSERT_NE(sof, std::string::npos);
  for (const size_t at : {sof + 5, sof + 7}) {  // height, then width: 20000 = 0x4E20
    jpg[at] = '\x4E';
    jpg[at + 1] = '\x20';
  }
  std::ofstream(d / "b.jpg", std::ios::binary) << jpg;
  SourceOptions o;
  o.fps = 10.0;
  const auto frames = readAll(*openSource(d.string(), o));
  ASSERT_EQ(frames.size(), 2u);
  for (const SourceFrame& f : frames) {
    EXPECT_FALSE(f.ok);
    EXPECT_NE(f.error.find("its header claims 20000x20000"), std::string::npos) << f.error;
  }
}

}  // namespace
}  // namespace tcmpc::replay
