#include "tcmpc/detection/tag_bitmap.h"

// libapriltag's headers carry their own extern "C" guards; only the C symbols of
// libapriltag are used here (ViSP's bundled copy exports C++-mangled names, no clash).
#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagStandard41h12.h>
#include <apriltag/tagStandard52h13.h>
#include <visp3/core/vpConfig.h>  // VISP_HAVE_APRILTAG_BIG_FAMILY

#include <cstdlib>
#include <memory>
#include <stdexcept>

namespace tcmpc::detection {
namespace {

struct FamilyEntry {
  const char* name;
  apriltag_family_t* (*create)();
  void (*destroy)(apriltag_family_t*);
};

// Only families ViSP's detector can find: Debian's ViSP 3.5 is built without
// VISP_HAVE_APRILTAG_BIG_FAMILY, and its vpDetectorAprilTag then prints "TAG_STANDARD41h12
// ... are disabled" and finds nothing (measured).
constexpr FamilyEntry kFamilies[] = {
    {"tag36h11", tag36h11_create, tag36h11_destroy},
    {"tag25h9", tag25h9_create, tag25h9_destroy},
    {"tag16h5", tag16h5_create, tag16h5_destroy},
#ifdef VISP_HAVE_APRILTAG_BIG_FAMILY
    {"tagStandard41h12", tagStandard41h12_create, tagStandard41h12_destroy},
    {"tagStandard52h13", tagStandard52h13_create, tagStandard52h13_destroy},
#endif
};

std::string choices() {
  std::string out;
  for (const auto& f : kFamilies) {
    if (!out.empty()) out += ", ";
    out += f.name;
  }
  return out;
}

/// Debian's libapriltag 3.3 does not export image_u8_destroy; this is its body (the
/// image and its buffer are two calloc blocks, apriltag common/image_u8.c).
void freeImage(image_u8_t* im) {
  if (!im) return;
  std::free(im->buf);
  std::free(im);
}

/// The family's tables, destroyed with the family's own destroy function.
struct FamilyDeleter {
  void (*destroy)(apriltag_family_t*);
  void operator()(apriltag_family_t* f) const { destroy(f); }
};
using FamilyPtr = std::unique_ptr<apriltag_family_t, FamilyDeleter>;

FamilyPtr openFamily(const std::string& family) {
  for (const auto& f : kFamilies)
    if (family == f.name) return FamilyPtr(f.create(), FamilyDeleter{f.destroy});
  throw std::invalid_argument("unknown AprilTag family '" + family + "': must be one of " +
                              choices());
}

}  // namespace

std::vector<std::string> tagFamilies() {
  std::vector<std::string> out;
  for (const auto& f : kFamilies) out.emplace_back(f.name);
  return out;
}

int tagFamilyCodes(const std::string& family) {
  return static_cast<int>(openFamily(family)->ncodes);
}

TagBitmap tagBitmap(const std::string& family, int id) {
  const FamilyPtr fam = openFamily(family);
  // apriltag_to_image only asserts the range (compiled out in a release libapriltag).
  if (id < 0 || static_cast<std::uint32_t>(id) >= fam->ncodes)
    throw std::invalid_argument("AprilTag id " + std::to_string(id) + " is out of range for " +
                                family + ": it has " + std::to_string(fam->ncodes) +
                                " codes (ids 0.." + std::to_string(fam->ncodes - 1) + ")");
  std::unique_ptr<image_u8_t, void (*)(image_u8_t*)> im(apriltag_to_image(fam.get(), id),
                                                        freeImage);
  if (!im || im->width != im->height || im->width != fam->total_width)
    throw std::runtime_error("apriltag_to_image returned an unexpected image for " + family);
  TagBitmap out;
  out.size = im->width;
  out.border_cells = (fam->total_width - fam->width_at_border) / 2;
  out.pixels.resize(static_cast<std::size_t>(out.size) * static_cast<std::size_t>(out.size));
  for (int r = 0; r < out.size; ++r)
    for (int c = 0; c < out.size; ++c)
      out.pixels[static_cast<std::size_t>(r * out.size + c)] = im->buf[r * im->stride + c];
  return out;
}

}  // namespace tcmpc::detection
