// The printed tag bitmaps and the detection sources' names: tag_bitmap.cpp and a header
// are all they need, so this program links libapriltag alone, not ViSP's detector or
// OpenCV (detection_test detects).
#include <gtest/gtest.h>
#include <visp3/core/vpConfig.h>  // VISP_HAVE_APRILTAG_BIG_FAMILY

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "tcmpc/detection/detector.h"
#include "tcmpc/detection/tag_bitmap.h"
#include "test_helpers.h"

namespace tcmpc::detection {
namespace {

using testing::thrownMessage;

// ---------------------------------------------------------------------------------------
// tagBitmap

TEST(TagBitmap, Tag36h11Id0HasWhiteRingBlackBorderAndItsBits) {
  const TagBitmap b = tagBitmap("tag36h11", 0);
  ASSERT_EQ(b.size, 10);
  EXPECT_EQ(b.border_cells, 1);
  EXPECT_EQ(b.quadCells(), 8);
  ASSERT_EQ(b.pixels.size(), 100u);
  for (int i = 0; i < 10; ++i) {  // outer white ring
    EXPECT_EQ(b.at(0, i), 255) << "row 0 col " << i;
    EXPECT_EQ(b.at(9, i), 255) << "row 9 col " << i;
    EXPECT_EQ(b.at(i, 0), 255) << "row " << i << " col 0";
    EXPECT_EQ(b.at(i, 9), 255) << "row " << i << " col 9";
  }
  for (int i = 1; i < 9; ++i) {  // black border ring
    EXPECT_EQ(b.at(1, i), 0) << "row 1 col " << i;
    EXPECT_EQ(b.at(8, i), 0) << "row 8 col " << i;
    EXPECT_EQ(b.at(i, 1), 0) << "row " << i << " col 1";
    EXPECT_EQ(b.at(i, 8), 0) << "row " << i << " col 8";
  }
  // The 6x6 data bits of id 0, printed once from apriltag_to_image (libapriltag 3.3) and
  // kept here so that a change of orientation or bit order is caught (1 = white).
  // Cross-checked once against the family's code 0xd7e00984b laid out by its bit_x, bit_y.
  const char* kData[6] = {"110101", "011101", "011000", "101000", "010110", "000100"};
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c)
      EXPECT_EQ(b.at(r + 2, c + 2), kData[r][c] == '1' ? 255 : 0)
          << "data row " << r << " col " << c;
}

TEST(TagBitmap, EveryFamilyHasItsGeometryAndDistinctIds) {
  struct Expect {
    const char* family;
    int size, border_cells, codes;
  };
  std::vector<Expect> expected{
      {"tag36h11", 10, 1, 587}, {"tag25h9", 9, 1, 35}, {"tag16h5", 8, 1, 30}};
#ifdef VISP_HAVE_APRILTAG_BIG_FAMILY
  expected.push_back({"tagStandard41h12", 9, 2, 2115});
  expected.push_back({"tagStandard52h13", 10, 2, 48714});
#endif
  for (const Expect& e : expected) {
    SCOPED_TRACE(e.family);
    const TagBitmap b0 = tagBitmap(e.family, 0);
    const TagBitmap b1 = tagBitmap(e.family, 1);
    EXPECT_EQ(b0.size, e.size);
    EXPECT_EQ(b0.border_cells, e.border_cells);
    EXPECT_EQ(tagFamilyCodes(e.family), e.codes);
    EXPECT_NE(b0.pixels, b1.pixels);
    EXPECT_NO_THROW(tagBitmap(e.family, e.codes - 1));
  }
  EXPECT_EQ(tagFamilies().size(), expected.size());
}

TEST(TagBitmap, UnknownFamilyAndOutOfRangeIdThrowNamingThem) {
  const std::string fam = thrownMessage([] { tagBitmap("tag99h1", 0); });
  EXPECT_NE(fam.find("tag99h1"), std::string::npos) << fam;
  EXPECT_NE(fam.find("tag36h11"), std::string::npos) << fam;  // lists the choices
  for (int id : {587, -1}) {
    const std::string msg = thrownMessage([id] { tagBitmap("tag36h11", id); });
    EXPECT_NE(msg.find("id " + std::to_string(id)), std::string::npos) << msg;
    EXPECT_NE(msg.find("587 codes"), std::string::npos) << msg;
    EXPECT_NE(msg.find("tag36h11"), std::string::npos) << msg;
  }
  EXPECT_THROW(tagFamilyCodes("nope"), std::invalid_argument);
}

TEST(TagDetectorSettings, SourceNamesAreTheStepsCsvColumnValues) {
  EXPECT_STREQ(common::enumName(Source::kNone), "");
  EXPECT_STREQ(common::enumName(Source::kRoi), "roi");
  EXPECT_STREQ(common::enumName(Source::kFullFrame), "full");
}

}  // namespace
}  // namespace tcmpc::detection
