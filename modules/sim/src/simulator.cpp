#include "tcmpc/sim/simulator.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "tcmpc/common/angles.h"
#include "tcmpc/common/cpu_clones.h"
#include "tcmpc/common/geometry.h"

namespace tcmpc::sim {
namespace {
using common::kDegToRad;
constexpr double kMinDepth = 0.05;  // m: corners closer than this are not imaged

QuadState initialState(const SimSettings& s, const features::TargetSettings& target) {
  QuadState x;
  x.yaw = s.start_yaw_deg * kDegToRad;
  if (s.scenario == Scenario::kGate) {
    // The start is relative to what the camera servos on at the first gate: the tag, or the
    // gate's opening (tag_behind nearer), so that a gate target starts as far from its goal
    // as a tag does; the offset is along that gate's axes (ahead, right, down).
    const GatePose g = Simulator::gatePoses(s).front();
    const Eigen::Vector3d aim =
        target.gate() ? g.centre : Eigen::Vector3d(g.centre + s.gate.tag_behind * g.forward());
    if (g.yaw == 0.0) {
      x.p = {aim.x() - s.start_offset.x(), aim.y() + s.start_offset.y(),
             aim.z() + s.start_offset.z()};
    } else {
      const Eigen::Vector3d o(-s.start_offset.x(), s.start_offset.y(), s.start_offset.z());
      x.p = aim + g.w_R * o;
      x.yaw += g.yaw;
    }
  } else {
    x.p = {s.start_offset.x(), s.start_offset.y(), -s.start_offset.z()};
  }
  return x;
}

/// The tag axes (x right, y down, z into the tag) in a gate's axes (forward, right, down).
Eigen::Matrix3d tagInGate() {
  Eigen::Matrix3d m;
  m << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  return m;
}

/// The tag's pose in the world (NED) for the scenario: the one place both the projection
/// and the rendered scene take it from.
void tagPose(const SimSettings& s, Eigen::Matrix3d* w_R_tag, Eigen::Vector3d* w_t_tag) {
  if (s.scenario == Scenario::kGate) {
    // On the first gate, facing the approaching drone: for the default gate tag x = east,
    // y = down, z = north (into the tag).
    Simulator::tagPoseOn(Simulator::gatePoses(s).front(), s.gate.tag_behind, w_R_tag, w_t_tag);
  } else {
    // On the ground: tag x = east, y = south, z = down (into the ground).
    *w_R_tag << 0, -1, 0, 1, 0, 0, 0, 0, 1;
    *w_t_tag = Eigen::Vector3d::Zero();
  }
}

std::mt19937_64 imageGenerator(int seed) {
  // A second stream of the same seed: the image draws do not shift the loss draws, so
  // a seed loses the same frames in render and geometric mode.
  std::seed_seq seq{static_cast<std::uint32_t>(seed), 0x696d6167u};
  return std::mt19937_64(seq);
}

// Noise table: unit normals read through a window at a random offset each frame (a
// fresh normal per pixel per frame would cost more than the render).
constexpr size_t kNoiseSlack = 1u << 16;

// The image's pixel loops, apart so that each is built for AVX2 too (cpu_clones.h). Counts
// and pointers are arguments: a store through an unsigned char pointer may alias anything,
// so with members in the loop the compiler reloads them every pixel and cannot vectorise.
TCMPC_AVX2_CLONES void accumulate(const unsigned char* src, float* acc, size_t count) {
  for (size_t i = 0; i < count; ++i) acc[i] += src[i];
}

TCMPC_AVX2_CLONES void averageInto(const float* acc, float inv, unsigned char* dst, size_t count) {
  for (size_t i = 0; i < count; ++i) dst[i] = static_cast<unsigned char>(acc[i] * inv + 0.5f);
}

/// Each pixel times the gain plus sd times its noise draw, rounded and clamped to 0-255.
TCMPC_AVX2_CLONES void exposeWithNoise(float gain, float sd, const float* noise, unsigned char* px,
                                       size_t count) {
  for (size_t i = 0; i < count; ++i) {
    const float v = gain * px[i] + sd * noise[i] + 0.5f;
    px[i] = static_cast<unsigned char>(std::min(std::max(v, 0.0f), 255.0f));
  }
}

}  // namespace

Simulator::Simulator(const SimSettings& sim, const features::TargetSettings& target,
                     const features::CameraIntrinsics& intrinsics,
                     const features::CameraMount& mount, double frame_period,
                     const render::Tag* pattern, const std::vector<render::Tag>& more_patterns,
                     std::shared_ptr<render::OffscreenContext> context)
    : sim_(sim),
      target_(target),
      intrinsics_(intrinsics),
      mount_(mount),
      quad_(sim.quad, initialState(sim, target)),
      rng_(static_cast<std::uint64_t>(sim.seed)),
      frame_period_(frame_period),
      image_rng_(imageGenerator(sim.seed)) {
  if (!(frame_period > 0.0)) throw std::invalid_argument("control.ts must be > 0");
  if (sim.scenario == Scenario::kGate) {
    if (mount.kind != features::MountKind::kForward)
      throw std::invalid_argument("sim.scenario = 'gate' needs camera.mount = forward");
  } else if (mount.kind != features::MountKind::kDownward) {
    throw std::invalid_argument("sim.scenario = 'landing' needs camera.mount = downward");
  }
  if (target.gate() && sim.scenario != Scenario::kGate)
    throw std::invalid_argument("target.kind = 'gate' needs sim.scenario = gate");
  if (!sim.course.empty() && sim.scenario != Scenario::kGate)
    throw std::invalid_argument("sim.course needs sim.scenario = gate");
  gates_ = gatePoses(sim);
  crossings_.assign(gates_.size(), std::nullopt);
  if (sim.scenario == Scenario::kGate) {
    setActiveGate(0);
  } else {
    tagPose(sim, &w_R_tag_, &w_t_tag_);
  }
  if (sim.camera_mode == CameraMode::kRender) {
    if (pattern == nullptr)
      throw std::invalid_argument("sim.camera_mode = 'render' needs the tag's bitmap");
    renderer_ = std::make_unique<render::Renderer>(sceneFor(sim, target, *pattern, more_patterns),
                                                   intrinsics, std::move(context));
    const size_t n = static_cast<size_t>(intrinsics.width) * static_cast<size_t>(intrinsics.height);
    noise_table_.resize(n + kNoiseSlack);
    std::normal_distribution<float> unit(0.0f, 1.0f);
    for (float& x : noise_table_) x = unit(image_rng_);
    accumulator_.resize(n);
  }
}

Simulator::~Simulator() = default;
Simulator::Simulator(Simulator&&) noexcept = default;

std::vector<GatePose> Simulator::gatePoses(const SimSettings& sim) {
  std::vector<GatePose> gates;
  if (sim.course.empty()) {
    GatePose g;
    g.centre = {-sim.gate.tag_behind, 0.0, -sim.tag_height};
    g.width = sim.gate.opening_width;
    g.height = sim.gate.opening_height;
    gates.push_back(g);
    return gates;
  }
  for (size_t i = 0; i + kCourseFields <= sim.course.size(); i += kCourseFields) {
    const double* c = &sim.course[i];
    GatePose g;
    g.centre = {c[0], c[1], -c[2]};
    g.yaw = c[3] * kDegToRad;
    g.w_R = common::rotationFromRpy(0.0, 0.0, g.yaw);
    g.width = g.height = c[4];
    gates.push_back(g);
  }
  return gates;
}

void Simulator::tagPoseOn(const GatePose& g, double tag_behind, Eigen::Matrix3d* w_R_tag,
                          Eigen::Vector3d* w_t_tag) {
  *w_R_tag = g.w_R * tagInGate();
  *w_t_tag = g.centre + tag_behind * g.forward();
}

void Simulator::setActiveGate(size_t i) {
  if (i >= gates_.size())
    throw std::out_of_range("sim: gate " + std::to_string(i) + " of a course of " +
                            std::to_string(gates_.size()));
  active_ = i;
  tagPoseOn(gates_[i], sim_.gate.tag_behind, &w_R_tag_, &w_t_tag_);
  if (target_.gate()) {
    target_corners_ = openingCorners(gates_[i], sim_.gate.depth);
    w_t_tag_ = 0.25 * (target_corners_[0] + target_corners_[1] + target_corners_[2] +
                       target_corners_[3]);
  }
}

namespace {

/// Boxes built axis-aligned about a gate's centre, turned with the gate about it (a gate of
/// yaw 0 keeps its world-aligned boxes exactly).
void turnWithGate(const GatePose& g, std::vector<render::Box>::iterator first,
                  std::vector<render::Box>::iterator last) {
  if (g.yaw == 0.0) return;
  for (auto b = first; b != last; ++b) {
    b->w_R = g.w_R;
    b->w_t = g.centre - g.w_R * g.centre;
  }
}

}  // namespace

std::vector<render::Box> Simulator::gateBoxes(const SimSettings& sim) {
  const GateSettings& s = sim.gate;
  const std::array<float, 3> colour{{static_cast<float>(s.rgb.x()), static_cast<float>(s.rgb.y()),
                                     static_cast<float>(s.rgb.z())}};
  std::vector<render::Box> boxes;
  for (const GatePose& g : gatePoses(sim)) {
    const size_t first = boxes.size();
    const double x0 = g.centre.x() - 0.5 * s.depth, x1 = g.centre.x() + 0.5 * s.depth;
    const double y = g.centre.y(), w = 0.5 * g.width, f = s.frame;
    const double top = g.centre.z() - 0.5 * g.height;     // NED z of the top
    const double bottom = g.centre.z() + 0.5 * g.height;  // and the bottom
    boxes.push_back({{x0, y - w - f, top - f}, {x1, y - w, 0.0}, colour});     // left post
    boxes.push_back({{x0, y + w, top - f}, {x1, y + w + f, 0.0}, colour});     // right post
    boxes.push_back({{x0, y - w - f, top - f}, {x1, y + w + f, top}, colour});  // top bar
    if (bottom < -f)
      boxes.push_back({{x0, y - w, bottom}, {x1, y + w, bottom + f}, colour});  // bottom bar
    turnWithGate(g, boxes.begin() + static_cast<long>(first), boxes.end());
  }
  return boxes;
}

std::array<Eigen::Vector3d, 4> Simulator::openingCorners(const SimSettings& sim) {
  return openingCorners(gatePoses(sim).front(), sim.gate.depth);
}

std::array<Eigen::Vector3d, 4> Simulator::openingCorners(const GatePose& g, double depth) {
  const double x = -0.5 * depth;  // the front face, seen on the approach
  const double w = 0.5 * g.width, h = 0.5 * g.height;
  // Seen from the approach, left is on the left and NED z up is negative.
  const std::array<Eigen::Vector3d, 4> local{
      {{x, -w, -h}, {x, w, -h}, {x, w, h}, {x, -w, h}}};
  std::array<Eigen::Vector3d, 4> out;
  for (int i = 0; i < 4; ++i) out[i] = g.centre + g.w_R * local[i];
  return out;
}

double Simulator::lightLevel(const std::vector<GatePose>& gates, const std::vector<double>& light,
                             const Eigen::Vector3d& p) {
  if (light.empty()) return 1.0;
  if (light.size() != gates.size())
    throw std::invalid_argument("sim.light: one level per gate of the course");
  if (gates.size() == 1) return light.front();
  // The nearest point of the legs from gate to gate; before the first gate's centre and
  // past the last one's the end's level.
  double best = std::numeric_limits<double>::infinity(), level = light.front();
  for (size_t i = 0; i + 1 < gates.size(); ++i) {
    const Eigen::Vector3d a = gates[i].centre, ab = gates[i + 1].centre - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    const double d = (p - (a + t * ab)).norm();
    if (d < best) {
      best = d;
      level = light[i] + t * (light[i + 1] - light[i]);
    }
  }
  return level;
}

namespace {

/// A blotched grey texture: value noise on a coarse grid (cells of `cell` texels), linearly
/// interpolated, plus a finer octave; mean `mean`, about +-`spread` grey levels.
std::vector<std::uint8_t> blotches(std::mt19937_64& rng, int w, int h, int cell, double mean,
                                   double spread) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto grid = [&](int c) {
    const int gw = w / c + 2, gh = h / c + 2;
    std::vector<double> g(static_cast<size_t>(gw * gh));
    for (double& x : g) x = u(rng);
    return std::make_pair(gw, g);
  };
  const auto sample = [&](const std::pair<int, std::vector<double>>& g, int c, int x, int y) {
    const double fx = static_cast<double>(x) / c, fy = static_cast<double>(y) / c;
    const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
    const double ax = fx - ix, ay = fy - iy;
    const auto at = [&](int i, int j) { return g.second[static_cast<size_t>(j * g.first + i)]; };
    return (1 - ay) * ((1 - ax) * at(ix, iy) + ax * at(ix + 1, iy)) +
           ay * ((1 - ax) * at(ix, iy + 1) + ax * at(ix + 1, iy + 1));
  };
  const auto coarse = grid(cell), fine = grid(std::max(1, cell / 4));
  std::vector<std::uint8_t> t(static_cast<size_t>(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double v = mean + spread * (0.7 * sample(coarse, cell, x, y) +
                                         0.3 * sample(fine, std::max(1, cell / 4), x, y));
      t[static_cast<size_t>(y * w + x)] = static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0));
    }
  return t;
}

render::Wall wall(const Eigen::Matrix3d& R, const Eigen::Vector3d& centre, double width,
                  double height, std::mt19937_64& rng, double mean) {
  render::Wall w;
  w.w_R = R;
  w.w_t = centre;
  w.width = width;
  w.height = height;
  w.texture_width = 256;
  w.texture_height = 128;
  w.texture = blotches(rng, w.texture_width, w.texture_height, 16, mean, 25.0);
  return w;
}

/// An aspect ratio (width / height) at least 35 % away from a square's: the distractors are
/// rectangles the gate detector must reject by their shape.
double distractorAspect(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double a = 1.35 + 1.0 * u(rng);
  return u(rng) < 0.5 ? a : 1.0 / a;
}

/// Luma (BT.601) of a colour, [0, 1].
double luma(double r, double g, double b) { return 0.299 * r + 0.587 * g + 0.114 * b; }

/// A random colour whose grey stays kCamouflageGap from the gate's: where a bar and what is
/// behind it have one grey there is no edge to see in a grey image, and a detector can only
/// say it is unsure; the distractors test the shape tests, not camouflage.
constexpr double kCamouflageGap = 0.12;  // of full scale (30 grey levels)
std::array<float, 3> distractorColour(std::mt19937_64& rng, const Eigen::Vector3d& gate) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double gate_grey = luma(gate.x(), gate.y(), gate.z());
  for (;;) {
    const double r = 0.1 + 0.85 * u(rng), g = 0.1 + 0.85 * u(rng), b = 0.1 + 0.85 * u(rng);
    // Faces facing the camera are drawn at 0.65-0.95 of their colour (renderer's shading).
    const double grey = luma(r, g, b);
    if (std::abs(0.77 * grey - 0.77 * gate_grey) >= kCamouflageGap &&
        std::abs(0.71 * grey - 0.77 * gate_grey) >= kCamouflageGap)
      return {{static_cast<float>(r), static_cast<float>(g), static_cast<float>(b)}};
  }
}

}  // namespace

void Simulator::addRoom(const SimSettings& sim, render::Scene* scene) {
  const SceneSettings& r = sim.scene;
  std::mt19937_64 rng(static_cast<std::uint64_t>(r.seed));
  const double gate_x = -sim.gate.tag_behind;
  const double back = gate_x + r.room_depth, front = gate_x - 10.0, half = 0.5 * r.room_width;
  Eigen::Matrix3d back_R, side_R, floor_R;
  back_R << 0, 0, 1, 1, 0, 0, 0, 1, 0;   // x east, y down, facing south
  side_R << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // x north, y down
  floor_R.setIdentity();
  if (r.walls) {
    scene->walls.push_back(wall(back_R, {back, 0.0, -0.5 * r.room_height}, r.room_width,
                                r.room_height, rng, 190.0));
    for (double side : {-half, half})
      scene->walls.push_back(wall(side_R, {0.5 * (front + back), side, -0.5 * r.room_height},
                                  back - front, r.room_height, rng, 180.0));
  }
  if (r.textured_ground)
    scene->walls.push_back(wall(floor_R, {0.5 * (front + back), 0.0, -0.002}, back - front,
                                r.room_width, rng, 65.0));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < r.distractors; ++i) {
    const double aspect = distractorAspect(rng);
    const double longest = 0.4 + 1.4 * u(rng);
    const double w = aspect >= 1.0 ? longest : longest * aspect;
    const double h = aspect >= 1.0 ? longest / aspect : longest;
    const int where = static_cast<int>(3.0 * u(rng));  // back wall, west wall, east wall
    const double along = u(rng), up = u(rng);
    const bool window = u(rng) < 0.5;
    const std::array<float, 3> colour = distractorColour(rng, sim.gate.rgb);
    const double z_top = -(0.1 + h + up * std::max(0.0, r.room_height - h - 0.2));
    const auto place = [&](double inset, double shrink, const std::array<float, 3>& rgb) {
      render::Box b;
      b.rgb = rgb;
      b.min.z() = z_top + shrink;
      b.max.z() = z_top + h - shrink;
      if (where == 0) {
        const double y0 = -half + 0.2 + along * std::max(0.0, r.room_width - w - 0.4);
        b.min = {back - inset, y0 + shrink, b.min.z()};
        b.max = {back - inset, y0 + w - shrink, b.max.z()};
      } else {
        const double x0 = front + 2.0 + along * std::max(0.0, back - front - w - 2.2);
        const double y = where == 1 ? -half + inset : half - inset;
        b.min = {x0 + shrink, y, b.min.z()};
        b.max = {x0 + w - shrink, y, b.max.z()};
      }
      scene->boxes.push_back(b);
    };
    // Each 2 mm nearer the room than the one before: overlapping ones must not
    // share a depth (they would fight in the depth test).
    const double inset = 0.01 + 0.002 * i;
    place(inset, 0.0, colour);
    if (window) {
      // A pane inside a frame a tenth of the shorter side wide: the pane has the outer
      // rectangle's aspect pushed further from square.
      const double f = 0.1 * std::min(w, h);
      const std::array<float, 3> pane{{0.2f * colour[0], 0.2f * colour[1], 0.25f * colour[2]}};
      place(inset + 0.001, f, pane);
    }
  }
}

render::Scene Simulator::sceneFor(const SimSettings& sim, const features::TargetSettings& target,
                                  const render::Tag& pattern,
                                  const std::vector<render::Tag>& more_patterns) {
  render::Scene scene;
  scene.tag = pattern;
  scene.tag.size = target.tag_size;
  const double tag_side = target.tag_size * pattern.cells / pattern.border_cells;
  tagPose(sim, &scene.tag.w_R_tag, &scene.tag.w_t_tag);
  if (sim.scenario == Scenario::kGate) {
    scene.boxes = gateBoxes(sim);
    scene.draw_tag = sim.gate.tag;
    const std::vector<GatePose> gates = gatePoses(sim);
    for (size_t i = 0; sim.gate.tag && i < gates.size(); ++i) {
      // Each gate's tag, its board (behind the tag plane) and its stand.
      const GatePose& g = gates[i];
      Eigen::Matrix3d w_R_tag;
      Eigen::Vector3d t;
      tagPoseOn(g, sim.gate.tag_behind, &w_R_tag, &t);
      if (i > 0) {
        render::Tag more = i - 1 < more_patterns.size() ? more_patterns[i - 1] : pattern;
        more.size = target.tag_size;
        more.w_R_tag = w_R_tag;
        more.w_t_tag = t;
        scene.more_tags.push_back(std::move(more));
      }
      const double b = 0.5 * tag_side + 0.05;
      const std::array<float, 3> board{{0.85f, 0.85f, 0.82f}}, stand{{0.35f, 0.35f, 0.38f}};
      const size_t first = scene.boxes.size();
      // In the gate's axes about its centre: t.x() is the tag's distance along them.
      const double tx = g.centre.x() + sim.gate.tag_behind, ty = g.centre.y();
      scene.boxes.push_back(
          {{tx + 0.004, ty - b, t.z() - b}, {tx + 0.03, ty + b, t.z() + b}, board});
      scene.boxes.push_back(
          {{tx + 0.03, ty - 0.03, t.z() + b}, {tx + 0.06, ty + 0.03, 0.0}, stand});
      turnWithGate(g, scene.boxes.begin() + static_cast<long>(first), scene.boxes.end());
    }
    addRoom(sim, &scene);
  } else {
    // A grey pad under the tag, 3 mm below it; the ground 1 cm below.
    const double b = 0.5 * tag_side + 0.25;
    scene.boxes.push_back({{-b, -b, 0.003}, {b, b, 0.01}, {{0.45f, 0.45f, 0.48f}}});
    scene.ground_z = 0.01;
  }
  return scene;
}

void Simulator::cameraPose(const QuadState& s, Eigen::Matrix3d* w_R_c,
                           Eigen::Vector3d* w_p_c) const {
  const Eigen::Matrix3d w_R_b = common::rotationFromRpy(s.roll, s.pitch, s.yaw);
  *w_R_c = w_R_b * mount_.b_R_c;
  *w_p_c = s.p + w_R_b * mount_.b_t_c;
}

features::Desired Simulator::desired() const { return features::desiredFor(target_, mount_.kind); }

bool Simulator::projectCorners(const QuadState& s, features::Corners* normalized) const {
  Eigen::Matrix3d w_R_c;
  Eigen::Vector3d w_p_c;
  cameraPose(s, &w_R_c, &w_p_c);
  if (target_.gate()) {
    features::Corners out;
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d c = w_R_c.transpose() * (target_corners_[i] - w_p_c);
      if (c.z() < kMinDepth) return false;
      out[i] = c.head<2>() / c.z();
    }
    *normalized = out;
    return true;
  }
  const Eigen::Matrix3d c_R_tag = w_R_c.transpose() * w_R_tag_;
  const Eigen::Vector3d c_t_tag = w_R_c.transpose() * (w_t_tag_ - w_p_c);
  const double h = 0.5 * target_.tag_size;
  const double corner_xy[4][2] = {{-h, -h}, {h, -h}, {h, h}, {-h, h}};
  for (const auto& xy : corner_xy) {
    const Eigen::Vector3d c = c_t_tag + c_R_tag * Eigen::Vector3d(xy[0], xy[1], 0.0);
    if (c.z() < kMinDepth) return false;
  }
  *normalized = features::projectTag(c_R_tag, c_t_tag, target_.tag_size);
  return true;
}

SimFrame Simulator::capture() {
  SimFrame f;
  const QuadState& s = quad_.state();
  f.t = t_;
  f.roll = s.roll;
  f.pitch = s.pitch;
  f.truth.p = s.p;
  f.truth.yaw = s.yaw;
  f.truth.roll = s.roll;
  f.truth.pitch = s.pitch;
  f.truth.v_body = quad_.bodyVelocity();
  f.truth.yaw_rate = s.yaw_rate;
  features::Corners normalized = features::zeroCorners();
  // Draw the noise whether or not the tag is visible, so that the random stream (and so
  // every later frame) does not depend on visibility.
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::Matrix<double, 2, 4> n;
  for (int i = 0; i < 8; ++i) n(i % 2, i / 2) = sim_.pixel_noise * noise(rng_);
  // Loss draws, also made every frame: chain transition, outlier, its corner and direction.
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double u_chain = unit(rng_), u_outlier = unit(rng_), u_corner = unit(rng_),
               u_dir = unit(rng_);
  const LossSettings& loss = sim_.loss;
  f.lost = lostThisFrame(u_chain);
  if (projectCorners(s, &normalized)) {
    f.truth.corners_valid = true;
    f.truth.corners = normalized;
    f.capture_corners_valid = true;
    f.capture_corners = normalized;
    const features::Corners clean = features::toPixels(normalized, intrinsics_);
    f.truth.tag_in_fov = features::insideImage(clean, intrinsics_);
    for (int i = 0; i < 4; ++i) f.pixels[i] = clean[i] + n.col(i);
    if (u_outlier < loss.outlier_rate) {
      const int corner = std::min(3, static_cast<int>(u_corner * 4.0));
      const double a = 2.0 * common::kPi * u_dir;
      f.outlier_corner = corner;
      f.outlier_shift = loss.outlier_px * Eigen::Vector2d(std::cos(a), std::sin(a));
      f.pixels[corner] += f.outlier_shift;
      f.outlier = true;
    }
    double shortest_edge = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 4; ++i)
      shortest_edge = std::min(shortest_edge, (clean[(i + 1) % 4] - clean[i]).norm());
    f.detected =
        features::insideImage(f.pixels, intrinsics_) && shortest_edge >= sim_.min_tag_px && !f.lost;
  }
  if (renderer_) {
    // The rendered image is of its mid-exposure instant: its truth is the pose then.
    f.capture_corners_valid =
        projectCorners(movedBack(s, 0.5 * sim_.render.exposure_s), &f.capture_corners);
    f.detected = false;  // the front end's detector decides
    f.pixels = features::zeroCorners();
    renderInto(&f);
  }
  return delivered(std::move(f));
}

bool Simulator::lostThisFrame(double u_chain) {
  const LossSettings& loss = sim_.loss;
  if (loss.dropout_rate > 0.0) {
    const double r = std::min(1.0, frame_period_ / loss.mean_burst);
    const double p = std::min(1.0, r * loss.dropout_rate / (1.0 - loss.dropout_rate));
    if (burst_) {
      burst_len_ += frame_period_;
      if (u_chain < r || burst_len_ >= loss.max_burst - 1e-9) burst_ = false;
    } else if (u_chain < p) {
      burst_ = true;
      burst_len_ = 0.0;
    }
  }
  bool occluded = false;
  for (size_t i = 0; i + 1 < loss.occlusions.size(); i += 2)
    occluded |= t_ >= loss.occlusions[i] && t_ < loss.occlusions[i + 1];
  return burst_ || occluded;
}

SimFrame Simulator::delivered(SimFrame f) {
  if (sim_.latency_frames == 0) return f;
  // The camera delivers the frame captured latency_frames ago; the truth is the vehicle
  // now. Until the first frame arrives there is nothing to see.
  delayed_.push_back(f);
  SimFrame out;
  if (delayed_.size() > static_cast<size_t>(sim_.latency_frames)) {
    out = std::move(delayed_.front());
    delayed_.pop_front();
  } else {
    out.t = f.t;
    out.roll = f.roll;
    out.pitch = f.pitch;
  }
  out.truth = f.truth;
  return out;
}

void Simulator::watchCrossing(size_t gate, const Eigen::Vector3d& before,
                              const Eigen::Vector3d& after, double t, double dt) {
  // The gate's plane, in its axes: ahead of it along the direction flown through.
  const GatePose& g = gates_[gate];
  const double s0 = (before - g.centre).dot(g.forward()), s1 = (after - g.centre).dot(g.forward());
  if (!(s0 < 0.0 && s1 >= 0.0)) return;
  const double a = -s0 / (s1 - s0);
  const Eigen::Vector3d d = before + a * (after - before) - g.centre;
  GateCrossing c;
  c.t = t + a * dt;
  c.lateral = d.dot(g.w_R.col(1));
  c.vertical = d.dot(g.w_R.col(2));
  const double clearance = sim_.gate.clearance;
  c.inside = std::abs(c.lateral) <= 0.5 * g.width - clearance &&
             std::abs(c.vertical) <= 0.5 * g.height - clearance;
  crossings_[gate] = c;
}

QuadState Simulator::movedBack(const QuadState& s, double tau) {
  // Along the velocity and the yaw rate; roll and pitch held (a few ms of exposure).
  QuadState back = s;
  back.p -= s.v * tau;
  back.yaw -= s.yaw_rate * tau;
  return back;
}

void Simulator::renderInto(SimFrame* f) {
  const QuadState& s = quad_.state();
  const RenderSettings& rs = sim_.render;
  Eigen::Matrix3d w_R_c;
  Eigen::Vector3d w_p_c;
  cameraPose(s, &w_R_c, &w_p_c);
  // Image motion during the exposure: rotation sweeps px * rate * T pixels, translation
  // px * speed / depth * T at the tag's depth.
  const double depth = std::max(0.3, (w_t_tag_ - w_p_c).norm());
  const double motion =
      intrinsics_.px * rs.exposure_s * (std::abs(s.yaw_rate) + s.v.norm() / depth);
  const int renders = std::clamp(static_cast<int>(std::ceil(motion / rs.blur_threshold_px)), 1,
                                 rs.max_blur_renders);
  auto image = std::make_shared<vpImage<unsigned char>>();
  if (renders == 1) {
    // A sharp image is still of its mid-exposure instant, like the blurred ones below:
    // the image's time does not jump when the motion crosses the blur threshold.
    const QuadState mid = movedBack(s, 0.5 * rs.exposure_s);
    cameraPose(mid, &w_R_c, &w_p_c);
    renderer_->render(w_R_c, w_p_c, image.get());
  } else {
    // Sub-frame renders over the exposure, the vehicle moved back along its velocity
    // and yaw rate (roll and pitch held), averaged.
    const size_t count = accumulator_.size();
    float* const acc = accumulator_.data();
    std::fill(acc, acc + count, 0.0f);
    for (int j = 0; j < renders; ++j) {
      cameraPose(movedBack(s, rs.exposure_s * j / (renders - 1)), &w_R_c, &w_p_c);
      renderer_->render(w_R_c, w_p_c, &scratch_);
      accumulate(scratch_.bitmap, acc, count);
    }
    image->resize(scratch_.getHeight(), scratch_.getWidth());
    averageInto(acc, 1.0f / static_cast<float>(renders), image->bitmap, count);
    f->blur_renders = renders;
  }
  // Exposure change and sensor noise, two draws per frame whatever the settings.
  std::normal_distribution<double> unit(0.0, 1.0);
  std::uniform_int_distribution<size_t> offset(0, kNoiseSlack - 1);
  // sim.light: the level where the vehicle is along the course scales what it sees.
  const double gain = std::clamp(1.0 + rs.exposure_jitter * unit(image_rng_), 0.5, 1.5) *
                      lightLevel(gates_, sim_.light, s.p);
  const size_t o = offset(image_rng_);
  if (gain != 1.0 || rs.noise_std > 0.0)
    exposeWithNoise(static_cast<float>(gain), static_cast<float>(rs.noise_std),
                    noise_table_.data() + o, image->bitmap, accumulator_.size());
  f->image = std::move(image);
}

void Simulator::apply(const Eigen::Vector4d& u, double duration) {
  const int steps = sim_.physicsSteps(duration);
  const double dt = duration / steps;
  for (int i = 0; i < steps; ++i) {
    const Eigen::Vector3d before = quad_.state().p;
    quad_.step(u, dt);
    const Eigen::Vector3d after = quad_.state().p;
    // The gates up to the active one: the mission moves on when the traverse command has
    // flown its distance, and the vehicle, lagging its command, may pass the plane after.
    for (size_t g = 0; sim_.scenario == Scenario::kGate && g <= active_; ++g)
      if (!crossings_[g]) watchCrossing(g, before, after, t_ + i * dt, dt);
  }
  t_ += duration;
}

}  // namespace tcmpc::sim
