#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "tcmpc/common/angles.h"
#include "tcmpc/common/geometry.h"
#include "tcmpc/render/renderer.h"

namespace tcmpc::render {
namespace {

using common::kDegToRad;

// A 10-cell test fiducial: white outer ring, black 8-cell square, and inside it a white
// 2x2 block in the top-left data cell (so an upside-down or mirrored draw is visible).
Tag testTag() {
  Tag t;
  t.cells = 10;
  t.border_cells = 8;
  t.pixels.assign(100, 0);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x)
      if (x == 0 || y == 0 || x == 9 || y == 9) t.pixels[y * 10 + x] = 255;
  for (int y = 2; y < 4; ++y)
    for (int x = 2; x < 4; ++x) t.pixels[y * 10 + x] = 255;
  t.size = 0.3;
  return t;
}

features::CameraIntrinsics camera() { return features::CameraIntrinsics{}; }

struct Pose {
  Eigen::Matrix3d c_R_tag;
  Eigen::Vector3d c_t_tag;
};

// Pixel of a tag-frame point (in cells from the tag centre) seen from pose p.
Eigen::Vector2d pixelOf(const Pose& p, double cx, double cy, const Tag& t) {
  const double cell = t.size / t.border_cells;
  const Eigen::Vector3d c = p.c_t_tag + p.c_R_tag * Eigen::Vector3d(cx * cell, cy * cell, 0.0);
  const features::CameraIntrinsics k = camera();
  return {k.u0 + k.px * c.x() / c.z(), k.v0 + k.py * c.y() / c.z()};
}

unsigned char at(const vpImage<unsigned char>& I, const Eigen::Vector2d& px) {
  const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
  EXPECT_TRUE(u >= 0 && v >= 0 && u < static_cast<int>(I.getWidth()) &&
              v < static_cast<int>(I.getHeight()));
  return I[v][u];
}

// Renders the tag seen from the camera at the world origin looking along +z (the world
// frame of this test is the camera's own at identity).
vpImage<unsigned char> renderAt(const Pose& p, Scene scene = {}) {
  scene.tag = testTag();
  scene.tag.w_R_tag = p.c_R_tag;
  scene.tag.w_t_tag = p.c_t_tag;
  scene.ground = false;
  Renderer r(scene, camera());
  vpImage<unsigned char> I;
  r.render(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), &I);
  return I;
}

Pose poseOf(double distance, double yaw_deg, double roll_deg, double pitch_deg, double x = 0.0,
            double y = 0.0) {
  Pose p;
  p.c_R_tag = (Eigen::AngleAxisd(roll_deg * kDegToRad, Eigen::Vector3d::UnitZ()) *
               Eigen::AngleAxisd(yaw_deg * kDegToRad, Eigen::Vector3d::UnitY()) *
               Eigen::AngleAxisd(pitch_deg * kDegToRad, Eigen::Vector3d::UnitX()))
                  .toRotationMatrix();
  p.c_t_tag = {x, y, distance};
  return p;
}

TEST(Renderer, ImageHasTheIntrinsicsSize) {
  const vpImage<unsigned char> I = renderAt(poseOf(1.5, 0, 0, 0));
  EXPECT_EQ(I.getWidth(), 640u);
  EXPECT_EQ(I.getHeight(), 480u);
}

// The black square, the white ring and the white data block land where the pinhole
// projection puts them, upright, for tilted and distant tags.
TEST(Renderer, TagCellsLandWhereTheProjectionPutsThem) {
  const Pose poses[] = {poseOf(0.7, 0, 0, 0), poseOf(1.5, 30, 0, 0, 0.2, -0.1),
                        poseOf(2.5, -40, 10, 0, -0.3), poseOf(4.0, 0, 15, -15, 0.4, 0.3),
                        poseOf(1.0, 20, -15, 10)};
  const Tag t = testTag();
  for (const Pose& p : poses) {
    const vpImage<unsigned char> I = renderAt(p);
    // cells are centred at half-integers: the black ring is between 3 and 4 cells from
    // the centre, the white ring between 4 and 5
    for (const auto& c :
         {Eigen::Vector2d(-3.5, 0), Eigen::Vector2d(3.5, 0), Eigen::Vector2d(0, -3.5),
          Eigen::Vector2d(0, 3.5), Eigen::Vector2d(1.5, 1.5)}) {
      EXPECT_LT(at(I, pixelOf(p, c.x(), c.y(), t)), 60) << "black cell " << c.transpose();
    }
    for (const auto& c :
         {Eigen::Vector2d(-4.5, 0), Eigen::Vector2d(4.5, 0), Eigen::Vector2d(0, -4.5),
          Eigen::Vector2d(0, 4.5), Eigen::Vector2d(-2, -2)}) {
      EXPECT_GT(at(I, pixelOf(p, c.x(), c.y(), t)), 200) << "white cell " << c.transpose();
    }
  }
}

TEST(Renderer, BackgroundFillsTheRestOfTheImage) {
  Scene scene;
  scene.background = {0.5f, 0.5f, 0.5f};
  const vpImage<unsigned char> I = renderAt(poseOf(2.0, 0, 0, 0), scene);
  EXPECT_NEAR(I[10][10], 127, 2);
  EXPECT_NEAR(I[470][630], 127, 2);
}

TEST(Renderer, SamePoseGivesTheSameBytes) {
  Scene scene;
  scene.tag = testTag();
  scene.tag.w_t_tag = {0.1, 0.0, 1.8};
  scene.boxes.push_back(Box{{-1.0, -0.2, 2.0}, {-0.9, 0.8, 2.1}, {{0.9f, 0.3f, 0.1f}}});
  Renderer r(scene, camera());
  vpImage<unsigned char> a, b;
  const Eigen::Matrix3d R = common::rotationFromRpy(0.1, -0.05, 0.2);
  r.render(R, Eigen::Vector3d(0.05, 0.02, -0.1), &a);
  r.render(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), &b);
  r.render(R, Eigen::Vector3d(0.05, 0.02, -0.1), &b);
  EXPECT_TRUE(a == b);
}

TEST(Renderer, BoxesAreDrawn) {
  Scene scene;
  scene.background = {0.0f, 0.0f, 0.0f};
  scene.boxes.push_back(Box{{-0.2, -0.2, 3.0}, {0.2, 0.2, 3.2}, {{1.0f, 1.0f, 1.0f}}});
  const vpImage<unsigned char> I = renderAt(poseOf(1.0, 0, 0, 0, 50.0), scene);  // tag away
  EXPECT_GT(I[240][320], 60);  // the box face at the image centre is drawn
  EXPECT_EQ(I[10][10], 0);     // black background beside it
}

TEST(Renderer, MalformedTagIsRejected) {
  Scene scene;
  scene.tag = testTag();
  scene.tag.pixels.resize(99);
  EXPECT_THROW(Renderer(scene, camera()), std::invalid_argument);
  scene.tag = testTag();
  scene.tag.border_cells = 7;  // odd margin: no centred black square
  EXPECT_THROW(Renderer(scene, camera()), std::invalid_argument);
  scene.tag = testTag();
  scene.tag.size = 0.0;
  EXPECT_THROW(Renderer(scene, camera()), std::invalid_argument);
}

}  // namespace
}  // namespace tcmpc::render
