// AprilTag bit patterns from libapriltag's family tables (docs/design.md: the synthetic
// camera draws these; tests render them through a homography).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tcmpc::detection {

/// One tag as printed: `size` x `size` cells, row-major, row 0 at the top, column 0 at the
/// left, 0 = black, 255 = white (libapriltag's `apriltag_to_image`). `size` is the family's
/// total_width and includes the outer white ring, e.g. 10 for tag36h11. The detected quad
/// (the four corners a detector reports, whose side is the project's tag size) is the
/// square of width_at_border cells that starts `border_cells` cells in from every edge:
/// for tag36h11 width_at_border = 8 and border_cells = 1 (the black border ring is cells
/// 1 and 8 of every row and column); for tagStandard41h12 (9 cells, quad of 5) it is 2.
struct TagBitmap {
  int size{0};                         // cells per side, incl. the white border
  std::vector<std::uint8_t> pixels{};  // size * size, row-major, 0 black / 255 white
  int border_cells{0};                 // cells from the bitmap edge to the detected quad

  /// Cells per side of the detected quad (the family's width_at_border).
  int quadCells() const { return size - 2 * border_cells; }
  std::uint8_t at(int row, int col) const {
    return pixels[static_cast<std::size_t>(row) * static_cast<std::size_t>(size) +
                  static_cast<std::size_t>(col)];
  }
};

/// The families this build supports (libapriltag has their bits and ViSP's detector finds
/// them), e.g. for messages and config validation: tag36h11, tag25h9, tag16h5, and
/// tagStandard41h12, tagStandard52h13 only when ViSP was built with its big families
/// (VISP_HAVE_APRILTAG_BIG_FAMILY; Debian's ViSP 3.5 is not).
std::vector<std::string> tagFamilies();

/// Number of codes (valid ids 0 .. n-1) in a family, e.g. 587 for tag36h11.
/// @throws std::invalid_argument naming the family if it is not one of tagFamilies().
int tagFamilyCodes(const std::string& family);

/// The printed pattern of tag `id` of `family`.
/// @throws std::invalid_argument naming the family if it is not one of tagFamilies(), or
/// naming the id and the family's number of codes if id is out of range.
TagBitmap tagBitmap(const std::string& family, int id);

}  // namespace tcmpc::detection
