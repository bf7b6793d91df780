// The synthetic camera's image maker (docs/design.md): an MRPT opengl scene (boxes, a
// textured ground, the tag) rendered offscreen with CFBORender through EGL, at the
// camera's pinhole intrinsics, into a grey image. No X server is needed: Mesa's llvmpipe
// renders in software.
#pragma once

#include <visp3/core/vpImage.h>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "tcmpc/features/features.h"

namespace tcmpc::render {

/// A box, axis-aligned in its own frame (gate posts, top bar, a landing pad), m, placed in
/// the world by (w_R, w_t): a point x of the box is w_R x + w_t in the world (identity: the
/// box is axis-aligned in the world; a course's yawed gates turn theirs).
struct Box {
  Eigen::Vector3d min{Eigen::Vector3d::Zero()};
  Eigen::Vector3d max{Eigen::Vector3d::Zero()};
  std::array<float, 3> rgb{{0.8f, 0.8f, 0.8f}};  // [0, 1]
  Eigen::Matrix3d w_R{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d w_t{Eigen::Vector3d::Zero()};
};

/// A square fiducial: its printed bitmap and its pose. The tag frame has x to the right
/// and y down as printed (bitmap row 0 at the top), z into the tag: the frame of
/// features::projectTag, so corner i of the projection is corner i of the bitmap's black
/// square (top-left, top-right, bottom-right, bottom-left).
struct Tag {
  int cells{10};                     // bitmap side in cells, white border included
  int border_cells{8};               // side of the black square in cells
  std::vector<std::uint8_t> pixels;  // cells x cells, row-major, 0 black .. 255 white
  double size{0.3};                  // side of the black square, m
  Eigen::Matrix3d w_R_tag{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d w_t_tag{Eigen::Vector3d::Zero()};
};

/// A textured rectangle (a wall, a floor): its grey texture stretched over width x height
/// m of its own x-y plane, centred on its pose.
struct Wall {
  Eigen::Matrix3d w_R{Eigen::Matrix3d::Identity()};
  Eigen::Vector3d w_t{Eigen::Vector3d::Zero()};
  double width{1.0}, height{1.0};    // m, > 0
  int texture_width{0}, texture_height{0};
  std::vector<std::uint8_t> texture;  // texture_width x texture_height grey, row-major
};

/// What to draw. World frame NED (z down): the ground is the plane z = 0.
struct Scene {
  Tag tag{};
  bool draw_tag{true};  // false: the tag is left out (a scene without a marker)
  /// More tags, each with its own bitmap and pose (a course: one tag per gate); drawn when
  /// draw_tag is.
  std::vector<Tag> more_tags{};
  std::vector<Box> boxes{};  // a box of zero extent along an axis is drawn as one face
  std::vector<Wall> walls{};
  bool ground{true};           // a textured (checker) ground
  double ground_z{0.0};        // its height (NED z, so positive is below the origin), m
  double ground_extent{30.0};  // half side of the ground square, m
  double ground_cell{0.5};     // checker cell, m
  std::array<float, 3> background{{0.55f, 0.62f, 0.70f}};  // sky / walls, [0, 1]
};

/// An offscreen OpenGL context and framebuffer of one image size (EGL, Mesa's llvmpipe):
/// what a Renderer draws into. Opening one loads and starts the software rasteriser, a
/// good part of a rendered run's start-up, so a process that renders many scenes of the
/// same size (a compare worker) opens one and hands it to each Renderer. One thread at a
/// time may render into it.
class OffscreenContext {
 public:
  /// @throws std::runtime_error when no EGL display can be opened (with what to install).
  OffscreenContext(int width, int height);
  ~OffscreenContext();
  OffscreenContext(const OffscreenContext&) = delete;
  OffscreenContext& operator=(const OffscreenContext&) = delete;
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  friend class Renderer;
  struct Impl;
  int width_, height_;
  std::unique_ptr<Impl> impl_;
};

class Renderer {
 public:
  /// @param context where to draw, of the intrinsics' image size; null: the renderer opens
  /// its own. @throws std::runtime_error when no EGL display can be opened (with what to
  /// install), std::invalid_argument for a malformed scene (tag bitmap size, non-positive
  /// sizes) or a context of another size.
  Renderer(const Scene& scene, const features::CameraIntrinsics& intrinsics,
           std::shared_ptr<OffscreenContext> context = nullptr);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders the scene as seen by a camera at (w_R_c, w_p_c) (camera axes x right, y
  /// down, z forward) into `out` (resized to the intrinsics' width x height), grey.
  void render(const Eigen::Matrix3d& w_R_c, const Eigen::Vector3d& w_p_c,
              vpImage<unsigned char>* out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tcmpc::render
