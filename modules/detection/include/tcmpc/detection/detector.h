// AprilTag detection for the pipeline (docs/design.md, docs/paper.md, docs/results.md): ViSP's
// vpDetectorAprilTag, the project's corner order, tag selection by id, and a region of
// interest around the corners predicted from the previous frame.
#pragma once

#include <visp3/core/vpImage.h>
#include <visp3/core/vpRGBa.h>

#include <array>
#include <memory>
#include <optional>
#include <string>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"
#include "tcmpc/detection/tag_bitmap.h"
#include "tcmpc/features/features.h"

namespace tcmpc::detection {

/// Config section `detection`. Decimation trades corner-finding speed for range: the
/// quads are found on the image decimated by this factor, then (refine_edges) the edges
/// are refit on the full-resolution image.
struct DetectorSettings {
  std::string family{"tag36h11"};  // one of tagFamilies()
  double quad_decimate{2.0};       // full-frame decimation, [1, 8]
  double roi_decimate{0.0};        // decimation inside the ROI, [1, 8]; 0: automatic, the
                                   // largest factor (at most 4) that keeps the predicted
                                   // tag's shortest edge >= 24 px after decimation
  int threads{1};                  // detector threads, [1, 16]
  bool refine_edges{true};         // refit the quad edges on the full-resolution image
  double quad_sigma{0.8};          // Gaussian blur before quad finding, px, [0, 10]: with sensor
                                   // noise (2 grey levels) the unblurred segmentation finds
                                   // thousands of spurious edges (full frame 6.1 ms, 2.5 ms with
                                   // 0.8); the corners are refit on the sharp image (refine_edges)
  bool roi{true};                  // search a region around the predicted corners first
  double roi_margin{0.6};          // ROI = predicted bounding box grown by this fraction of its
                                   // size on each side, [0, 10]
  int roi_min_px{48};              // smallest ROI side, px, [8, 4096]

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"family", "", Rule::any()}, s.family);
    v({"quad_decimate", "", Rule::range(1, 8)}, s.quad_decimate);
    v({"roi_decimate", "", Rule::range(0, 8)}, s.roi_decimate);
    v.require(s.roi_decimate == 0.0 || s.roi_decimate >= 1.0, "roi_decimate",
              "must be 0 (automatic) or in [1, 8]");
    v({"threads", "", Rule::range(1, 16)}, s.threads);
    v({"refine_edges", "", Rule::any()}, s.refine_edges);
    v({"quad_sigma", "px", Rule::range(0, 10)}, s.quad_sigma);
    v({"roi", "", Rule::any()}, s.roi);
    v({"roi_margin", "", Rule::range(0, 10)}, s.roi_margin);
    v({"roi_min_px", "px", Rule::range(8, 4096)}, s.roi_min_px);
    bool known = false;
    std::string names;
    for (const auto& f : tagFamilies()) {
      known |= f == s.family;
      names += (names.empty() ? "" : ", ") + f;
    }
    v.require(known, "family", "'" + s.family + "' must be one of " + names);
  }
};

/// Where the wanted tag was found (steps.csv column `detect_source`: "", "roi", "full").
enum class Source { kNone, kRoi, kFullFrame };

/// The outcome of one detect() call. Not finding the tag is a value, not an error.
struct Detection {
  bool found{false};
  /// Corners in px (pixel (u, v) integer = pixel centre), in the project's tag order
  /// (features::Corners: 0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left of the
  /// printed tag, as features::projectTag numbers them). Zero when !found.
  features::Corners pixels{features::zeroCorners()};
  int id{-1};                    // id of the tag found, -1 when !found
  Source source{Source::kNone};  // which search found it
  bool roi_tried{false};         // an ROI was searched (found or not)
  int tags_seen{0};       // tags of the family detected in the last image searched (the ROI if
                          // it gave the result, else the full frame)
  double detect_us{0.0};  // wall-clock time of this call, us (steady_clock)
  bool unsure{false};     // gate detector: more than one candidate passed, none reported
};

/// AprilTag detector for one tag (or the largest one) of one family.
///
/// detect() searches, when settings.roi and a prediction is given, the bounding box of the
/// predicted corners grown by roi_margin (at least roi_min_px a side, aligned to a 16 px
/// grid so that the ROI sees the same pixel tiles as the full frame) first, and the full
/// frame when the wanted tag is not in it. A prediction with a non-finite corner, a box
/// entirely outside the image, or an ROI that would cover the whole image goes straight to
/// the full frame. One ViSP detector serves both searches (each sets its decimation) and is
/// created once with the ROI buffer, which is re-allocated only when the ROI size changes.
class TagDetector {
 public:
  /// tag_id -1: the largest tag of the family by image area; else only that id.
  /// @throws std::invalid_argument listing every bad setting ("detection.threads = 0: must
  /// be in [1, 16]") or a tag_id outside [-1, codes of the family).
  TagDetector(const DetectorSettings& s, int tag_id);
  ~TagDetector();
  TagDetector(TagDetector&&) noexcept;
  TagDetector& operator=(TagDetector&&) noexcept;
  TagDetector(const TagDetector&) = delete;
  TagDetector& operator=(const TagDetector&) = delete;

  /// Finds the tag in a grey image. `predicted`: corners (px, any order) expected in this
  /// frame, e.g. from the previous detection or the filter's prediction.
  Detection detect(const vpImage<unsigned char>& image,
                   const std::optional<features::Corners>& predicted = std::nullopt);
  /// The same for a colour image (converted to grey, luma, into a reused buffer; the
  /// conversion is inside detect_us).
  Detection detect(const vpImage<vpRGBa>& image,
                   const std::optional<features::Corners>& predicted = std::nullopt);

  const DetectorSettings& settings() const { return settings_; }
  int tagId() const { return tag_id_; }
  /// Servo on another tag from the next detection on (a course: the next gate's).
  void setTagId(int id) { tag_id_ = id; }

 private:
  struct Impl;
  DetectorSettings settings_{};
  int tag_id_{-1};
  std::unique_ptr<Impl> impl_;
};

}  // namespace tcmpc::detection

namespace tcmpc::common {
template <>
struct EnumTable<detection::Source> {
  static constexpr std::array<EnumEntry<detection::Source>, 3> entries{
      {{detection::Source::kNone, ""},
       {detection::Source::kRoi, "roi"},
       {detection::Source::kFullFrame, "full"}}};
};
}  // namespace tcmpc::common
