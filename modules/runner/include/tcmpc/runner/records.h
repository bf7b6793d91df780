// Run records: steps.csv, one row per frame (docs/outputs.md). Numbers are printed with a
// fixed format, so the same run gives the same bytes.
#pragma once

#include <visp3/core/vpImage.h>

#include <array>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/detection/detector.h"
#include "tcmpc/features/features.h"
#include "tcmpc/pipeline/pipeline.h"

namespace tcmpc::runner {

/// Ground truth columns, written by the simulator front end only.
struct TruthRow {
  bool valid{false};
  double x{0.0}, y{0.0}, z{0.0};                    // body position, world NED, m
  double yaw{0.0};                                  // rad
  double roll{0.0}, pitch{0.0};                     // rad
  Eigen::Vector3d v_body{Eigen::Vector3d::Zero()};  // velocity, yaw-frame FRD axes, m/s
  double yaw_rate{0.0};                             // rad/s
  bool tag_in_fov{false};
  bool outlier{false};  // the simulator displaced a corner of this frame's detection
  /// (z - q_true)' R^-1 (z - q_true) for this frame's measurement z and the covariance R
  /// the estimator was given: the measurement model's consistency (mean 4 when R is
  /// right), NaN when there was no measurement or no R.
  double meas_nees{std::numeric_limits<double>::quiet_NaN()};
  /// Detected minus true corner pixels (u, v per corner, tag order) of a clean detection
  /// (no planted outlier), against the projection at capture time.
  bool corner_error_valid{false};
  Eigen::Matrix<double, 2, 4> corner_error{Eigen::Matrix<double, 2, 4>::Zero()};
  bool e_valid{false};  // the true feature error is defined (tag in front of the camera)
  Eigen::Vector4d e{Eigen::Vector4d::Zero()};  // true q - q* (noise-free features of the
                                               // true pose), (m, m, m, rad)
};

/// What an image front end's detector did at a frame (empty for corner sources).
struct DetectionRow {
  bool ran{false};                                     // the detector looked at an image this frame
  detection::Source source{detection::Source::kNone};  // where it found the tag
  double detect_us{0.0};  // its wall-clock time, us (0 with --no-timing)
  int tags_seen{0};       // tags of the family it saw
};

/// The autopilot link at a frame (live, replay --px4): when the image was taken, when
/// the pipeline got it and when its command left the socket.
struct LinkRow {
  bool valid{false};
  double image_age_ms{0.0};  // capture -> the pipeline starts on it, ms
  double latency_ms{0.0};    // capture -> its setpoint left the socket, ms
  bool sent{false};          // a setpoint left (false once the link has stopped)
  bool attitude{false};      // ATTITUDE gave roll and pitch at the capture time
};

/// What the source delivered at a frame, for run.rawlog: the corners the pipeline was
/// given and, with --save-images, the image they were found in.
struct SourceFrame {
  bool detected{false};
  features::Corners pixels{features::zeroCorners()};  // px, tag order
  const vpImage<unsigned char>* image{nullptr};
  std::optional<std::array<double, 2>> attitude;  // roll, pitch (rad) used (live: ATTITUDE)
};

/// Everything one steps.csv row is made of.
struct StepRow {
  const pipeline::StepRecord& r;
  const TruthRow& truth;
  const DetectionRow& det;
  const LinkRow& link;
  bool timing;  // false: the wall-clock columns are written as 0
};

/// One column of steps.csv: its name, unit ("" for none), meaning, and how its cell is
/// printed (appended to the line; nothing for an undefined value). The list of columns
/// (stepColumns()) is the one place a column is described: the header, the rows and
/// docs/outputs.md come from it.
struct StepColumn {
  const char* name;
  const char* unit;
  const char* meaning;
  void (*cell)(const StepRow& row, std::string* out);
};

/// The columns of steps.csv, in file order.
const std::vector<StepColumn>& stepColumns();

/// The columns as markdown table rows (`| column | unit | meaning |`), for docs/outputs.md.
std::string stepColumnsMarkdown();

class StepsCsvWriter {
 public:
  /// @throws std::runtime_error naming the path when it cannot be created.
  explicit StepsCsvWriter(const std::string& path, bool record_timing);
  ~StepsCsvWriter();
  StepsCsvWriter(const StepsCsvWriter&) = delete;
  StepsCsvWriter& operator=(const StepsCsvWriter&) = delete;

  /// One row; `truth` invalid (the default) leaves the simulation columns empty.
  void write(const pipeline::StepRecord& r, const TruthRow& truth, const DetectionRow& det,
             const LinkRow& link = {});
  /// Flushes and closes. @throws std::runtime_error on a write error (disk full).
  void close();
  /// "" while every row reached the file's buffer; else the path and why it failed.
  const std::string& error() const { return error_; }

  /// The header line (with its newline).
  static std::string header();

 private:
  std::FILE* f_{nullptr};
  std::string path_;
  bool timing_{true};
  std::string line_;  // reused for every row
  std::string error_;
};

}  // namespace tcmpc::runner
