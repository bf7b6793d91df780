// The run's MRPT rawlog (docs/replay.md, docs/outputs.md): run.rawlog, written frame by frame and
// flushed after each one, readable by MRPT's own tools (rawlog-edit, RawLogViewer)
// because it holds MRPT built-in observation classes only.
//
// Format: an "observations only" rawlog (MRPT rawlog format #2): a plain, uncompressed
// sequence of serialised mrpt::obs::CObservation objects. Not gzip: MRPT's
// CFileGZOutputStream cannot be flushed, so a gz rawlog is unreadable until closed.
//
//   1. CObservationComment "config"   (once, first) the effective config.yaml text.
//      (MRPT 2.5 does not serialise a CObservationComment's sensorLabel: on disk a
//      comment is the config when it is the first object, a features line (5) otherwise.)
//   Then per frame, in this order, all stamped mrpt::Clock::fromDouble(t) (t = s since the
//   run start, so 1970-01-01T00:00:00 + t: deterministic, never the wall clock):
//   2. CObservationIMU "command"      IMU_X_VEL, IMU_Y_VEL, IMU_Z_VEL = body vx, vy, vz (m/s),
//                                     IMU_YAW_VEL = body wz (rad/s); every other field
//                                     absent. (MRPT documents the *_VEL fields as
//                                     navigation frame; ours are body FRD, see config.)
//   3. CObservationRobotPose "truth"  (simulation only) mean = CPose3D(x, y, z, yaw, pitch,
//                                     roll), world NED, m and rad; zero covariance.
//   4. CObservationImage "camera"     (only with an images folder and an image) grey
//                                     CImage, external storage "img_%06d.png" (frame)
//                                     relative to the images folder; cameraParams = the
//                                     intrinsics and their lens model (plumb_bob, or
//                                     equidistant as kannala_brandt; none otherwise).
//   5. CObservationComment "features" one text line that also closes the frame:
//        frame <n> t <t> detected <0|1> corners <u0> <v0> <u1> <v1> <u2> <v2> <u3> <v3>
//        q_valid <0|1> q <x_n> <y_n> <a_n> <theta> truth <0|1> [<x> <y> <z> <roll> <pitch>
//        <yaw>]
//      Corners in px, tag order (features::Corners). Numbers are the shortest text that
//      reads back to the same double (std::to_chars, independent of the C locale). The
//      truth is repeated here because CPose3D stores a rotation matrix, not the angles,
//      so the pose in (3) gives the angles back only to rounding (and wrapped to pi).
//
// A frame is complete when its "features" comment has been read: a crash or a cut file
// loses at most the frame being written.
#pragma once

#include <visp3/core/vpImage.h>

#include <Eigen/Core>
#include <fstream>
#include <memory>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/features/features.h"

namespace tcmpc::io {

/// Body pose, world NED: position in m, Z-Y-X Euler angles in rad (simulation truth).
struct RawlogPose {
  double x{0}, y{0}, z{0};           // m
  double roll{0}, pitch{0}, yaw{0};  // rad
};

/// What one frame of the run writes.
struct RawlogFrame {
  double t{0};  // s since the run start
  int frame{0};
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};  // command sent: body vx, vy, vz (m/s), wz (rad/s)
  bool detected{false};
  features::Corners pixels{features::zeroCorners()};  // detected corners, px (when detected)
  bool q_valid{false};
  Eigen::Vector4d q{
      Eigen::Vector4d::Zero()};     // features (x_n, y_n, a_n, theta) used (m, m, m, rad)
  std::optional<RawlogPose> truth;  // simulation only
  /// Roll and pitch (rad) the virtual camera used, when known without a full pose (live:
  /// the autopilot's ATTITUDE at the capture time). Written as "attitude 1 r p".
  std::optional<std::array<double, 2>> attitude;
  const vpImage<unsigned char>* image{nullptr};  // stored when non-null and the writer has an
                                                 // images folder (--save-images); not owned
};

/// The MRPT convention for a rawlog's external images, `<folder>/<stem>_Images` (run.rawlog
/// -> run_Images). MRPT 2.5.8's CRawlog::detectImagesDirectory drops the '/' before the
/// stem, so its tools find this folder only when given the rawlog as a bare file name (run
/// them from the run folder).
std::string imagesDirFor(const std::string& rawlog_path);

/// Writes run.rawlog as the run goes (see the format above). Not copyable.
///
/// I/O errors inside the loop do not throw from write(): the first one is kept, writing
/// stops, and close() throws it (ok() tells the loop early). Set-up errors throw from the
/// constructor.
class RawlogWriter {
 public:
  /// Opens (truncates) `path`. `images_dir`: folder for the PNG images, created if
  /// missing, "" = no images (use imagesDirFor(path) so that readers find them).
  /// @throws std::runtime_error naming the path when the rawlog cannot be opened or the
  /// images folder cannot be created.
  RawlogWriter(const std::string& path, const std::string& images_dir,
               const features::CameraIntrinsics& intrinsics);
  ~RawlogWriter();  // closes; never throws (call close() to see errors)
  RawlogWriter(const RawlogWriter&) = delete;
  RawlogWriter& operator=(const RawlogWriter&) = delete;

  /// The effective config (YAML text) as the first object. At most once, before any frame.
  /// @throws std::logic_error when called twice, after write() or after close().
  void writeConfig(const std::string& yaml_text);

  /// Appends one frame (objects 2-5 above) in one write, then flushes it to the OS.
  /// @throws std::logic_error after close(); std::invalid_argument when f.image is stored
  /// and its size differs from the intrinsics' width x height.
  void write(const RawlogFrame& f);

  /// False once a write (rawlog or PNG) has failed; error() then names the file and why.
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }

  /// Closes the file. Idempotent.
  /// @throws std::runtime_error naming the file on the first write error of the run.
  void close();

 private:
  void append(const std::string& bytes);
  void fail(const std::string& message);

  std::string path_;
  std::string images_dir_;
  features::CameraIntrinsics intrinsics_;
  std::ofstream out_;
  bool wrote_anything_{false};
  bool closed_{false};
  std::string error_;  // first write error, "" while none
};

/// How a rawlog is read: ours, or one written by another program through MRPT (either
/// rawlog format: observations only, or CActionCollection / CSensoryFrame pairs).
struct RawlogReadOptions {
  /// Where relative external image names resolve first; "" = imagesDirFor(path). A name
  /// that is not there is looked for relative to the rawlog's own folder.
  std::string images_dir{};
  /// The sensorLabel of the image observations that make the frames; "" = every image
  /// observation (rawlogImageSensors lists them, so the caller can choose).
  std::string sensor_label{};
  /// CObservationStereoImages: the right image and camera instead of the left.
  bool stereo_right{false};
  /// false: inline images are not converted to grey (listing only: faster).
  bool pixels{true};
};

/// One sensor whose observations carry images.
struct RawlogImageSensor {
  std::string label;  // sensorLabel, "" when the writer set none
  std::string kind;   // "CObservationImage" or "CObservationStereoImages"
  long count{0};      // observations
};

/// The image sensors of a rawlog, in the order they first appear (a scan of the whole file).
/// @throws std::runtime_error as RawlogReader does.
std::vector<RawlogImageSensor> rawlogImageSensors(const std::string& path);

/// Everything one frame's objects give back.
struct RawlogRecord {
  double t{0};  // s, exact
  int frame{0};
  Eigen::Vector4d u{Eigen::Vector4d::Zero()};  // body vx, vy, vz (m/s), wz (rad/s)
  bool detected{false};
  features::Corners pixels{features::zeroCorners()};  // px
  bool q_valid{false};
  Eigen::Vector4d q{Eigen::Vector4d::Zero()};  // (x_n, y_n, a_n, theta)
  std::optional<RawlogPose> truth;
  std::optional<std::array<double, 2>> attitude;  // roll, pitch, rad (live recordings)
  std::string image_file;  // absolute path of the frame's PNG, "" when none was stored
  /// The image stored inside the rawlog (grey; colour through common::luma601), null when
  /// it is external (image_file) or there is none.
  std::shared_ptr<const vpImage<unsigned char>> image;
  std::string image_error;   // why the frame's image cannot be had ("" = it can)
  std::string sensor_label;  // the image observation's
  std::string sensor_kind;   // its class: "CObservationImage", "CObservationStereoImages"
  bool features_line{false};  // closed by our "features" comment (commands, features read)
  std::optional<features::CameraIntrinsics> intrinsics;  // from the image's cameraParams
  /// cameraParams' lens distortion: "none", "plumb_bob" (dist = k1 k2 p1 p2 k3 k4 k5 k6)
  /// or "kannala_brandt" (dist = k1 k2 . . k3 k4).
  std::string distortion{"none"};
  std::array<double, 8> dist{};
};

/// Reads a rawlog written by RawlogWriter, one frame at a time (plain or gzip-compressed,
/// e.g. after rawlog-edit). Objects of other classes or labels are skipped.
class RawlogReader {
 public:
  /// Opens `path` and reads its first object. `images_dir`: where relative image names
  /// resolve, "" = imagesDirFor(path).
  /// @throws std::runtime_error naming the path when it is missing, unreadable or not an
  /// MRPT rawlog (its first object cannot be read). An empty file is an empty rawlog.
  explicit RawlogReader(const std::string& path, const std::string& images_dir = "");
  /// The same, with the sensor to read and where its images are (see RawlogReadOptions).
  RawlogReader(const std::string& path, const RawlogReadOptions& options);
  ~RawlogReader();
  RawlogReader(const RawlogReader&) = delete;
  RawlogReader& operator=(const RawlogReader&) = delete;

  /// The "config" comment's text ("" if none).
  const std::string& config() const { return config_; }

  /// The next complete frame into *r; false at the end. Ours: the objects up to a
  /// "features" comment. Another program's: one image observation of the sensor (the
  /// objects around it that are ours, when present, are read too). A last frame cut
  /// short (a truncated object, or ours without the closing "features" comment) ends the
  /// read without throwing and sets truncated().
  /// @throws std::runtime_error naming the path for a damaged object that is not at the
  /// end of the file, or a malformed "features" line.
  bool next(RawlogRecord* r);

  /// True when the file ended inside a frame.
  bool truncated() const { return truncated_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string config_;
  bool truncated_{false};
};

}  // namespace tcmpc::io
