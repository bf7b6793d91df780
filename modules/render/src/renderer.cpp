#include "tcmpc/render/renderer.h"

#include <mrpt/img/CImage.h>
#include <mrpt/img/TCamera.h>
#include <mrpt/opengl/CFBORender.h>
#include <mrpt/opengl/COpenGLScene.h>
#include <mrpt/opengl/CSetOfTriangles.h>
#include <mrpt/opengl/CTexturedPlane.h>
#include <mrpt/poses/CPose3D.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tcmpc/common/cpu_clones.h"
#include "tcmpc/common/luma.h"

namespace tcmpc::render {
namespace {

// Texels per tag cell: each cell is a block of equal texels, so linear sampling blends
// only across a cell edge, over 1/16 of a cell.
constexpr int kTexelsPerCell = 16;

// OpenGL puts pixel i's centre at window coordinate i + 0.5; the project (and the pinhole
// projection of the geometric camera) at i. Moving MRPT's principal point by half a pixel
// makes a point that projects to (u, v) land on the centre of pixel (u, v). Measured with
// the detector: without it every corner is off by (-0.5, -0.5) px (1.04 px at worst over
// the poses of render_loop_test), with it 0.44 px at worst.
constexpr double kPixelCentre = 0.5;

mrpt::poses::CPose3D toPose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  const std::array<double, 3> xyz{{t.x(), t.y(), t.z()}};
  return mrpt::poses::CPose3D(R, xyz);
}

mrpt::img::CImage tagTexture(const Tag& tag) {
  const int side = tag.cells * kTexelsPerCell;
  mrpt::img::CImage img(side, side, mrpt::img::CH_GRAY);
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      *img(x, y) =
          tag.pixels[static_cast<size_t>((y / kTexelsPerCell) * tag.cells + x / kTexelsPerCell)];
    }
  }
  return img;
}

mrpt::img::CImage checkerTexture(int cells) {
  const int side = cells * 8;
  mrpt::img::CImage img(side, side, mrpt::img::CH_RGB);
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      const bool dark = ((x / 8) + (y / 8)) % 2 == 0;
      uint8_t* p = img(x, y);
      p[0] = dark ? 70 : 110;  // blue-green-red order does not matter for grey
      p[1] = dark ? 95 : 135;
      p[2] = dark ? 75 : 115;
    }
  }
  return img;
}

// The tag plane spans the whole bitmap (white border included); its texture is the
// bitmap upscaled kTexelsPerCell times (blocks of equal texels), upright in the tag frame
// (x right, y down), sampled linearly: the cells stay sharp (the blend spans one texel,
// 1/16 cell) and an edge that falls inside a pixel gets a partial grey, which the
// detector's edge fit needs to place it to a fraction of a pixel. Nearest sampling
// quantises every edge to the pixel grid: 0.59 px corner error at 0.7 m, 0.44 px linear.
mrpt::opengl::CTexturedPlane::Ptr tagPlane(const Tag& t) {
  auto plane = mrpt::opengl::CTexturedPlane::Create();
  const float half = static_cast<float>(0.5 * t.size * t.cells / t.border_cells);
  plane->setPlaneCorners(-half, half, -half, half);
  plane->assignImage(tagTexture(t));
  plane->enableTextureLinearInterpolation(true);
  plane->setPose(toPose(t.w_R_tag, t.w_t_tag));
  return plane;
}

mrpt::opengl::CTexturedPlane::Ptr wallPlane(const Wall& w) {
  mrpt::img::CImage img(w.texture_width, w.texture_height, mrpt::img::CH_GRAY);
  for (int y = 0; y < w.texture_height; ++y)
    for (int x = 0; x < w.texture_width; ++x)
      *img(x, y) = w.texture[static_cast<size_t>(y * w.texture_width + x)];
  auto plane = mrpt::opengl::CTexturedPlane::Create();
  const float hw = static_cast<float>(0.5 * w.width), hh = static_cast<float>(0.5 * w.height);
  plane->setPlaneCorners(-hw, hw, -hh, hh);
  plane->assignImage(img);
  plane->enableTextureLinearInterpolation(true);
  plane->setPose(toPose(w.w_R, w.w_t));
  return plane;
}

// The boxes as one unlit triangle set, each face shaded by a fixed factor of its
// direction so that faces stay apart. MRPT's lit shader cost llvmpipe 1.5 ms a frame
// (3.2 ms a frame with it, 1.7 ms without, measured on the default scene).
mrpt::opengl::CSetOfTriangles::Ptr boxTriangles(const std::vector<Box>& boxes) {
  auto set = mrpt::opengl::CSetOfTriangles::Create();
  set->reserve(boxes.size() * 12);
  using P = mrpt::math::TPoint3Df;
  for (const Box& b : boxes) {
    const float x[2] = {static_cast<float>(b.min.x()), static_cast<float>(b.max.x())};
    const float y[2] = {static_cast<float>(b.min.y()), static_cast<float>(b.max.y())};
    const float z[2] = {static_cast<float>(b.min.z()), static_cast<float>(b.max.z())};
    const bool placed = !b.w_R.isIdentity(0.0) || !b.w_t.isZero(0.0);
    const auto toWorld = [&](const P& p) {
      if (!placed) return p;  // the world-aligned boxes stay exactly as they were
      const Eigen::Vector3d w = b.w_R * Eigen::Vector3d(p.x, p.y, p.z) + b.w_t;
      return P(static_cast<float>(w.x()), static_cast<float>(w.y()), static_cast<float>(w.z()));
    };
    const auto corner = [&](int i, int j, int k) { return toWorld(P(x[i], y[j], z[k])); };
    const auto quad = [&](const P& a, const P& b2, const P& c, const P& d,
                          const mrpt::math::TVector3Df& n_box) {
      mrpt::math::TVector3Df n = n_box;
      if (placed) {
        const Eigen::Vector3d w = b.w_R * Eigen::Vector3d(n_box.x, n_box.y, n_box.z);
        n = {static_cast<float>(w.x()), static_cast<float>(w.y()), static_cast<float>(w.z())};
      }
      // Light from above (-z, NED) and a little from the south-west.
      const float shade = 0.65f + 0.3f * std::max(0.0f, -n.z) + 0.12f * (n.x < 0 ? 1.0f : 0.0f) +
                          0.06f * (n.y < 0 ? 1.0f : 0.0f);
      const auto channel = [&](float c) {
        return static_cast<uint8_t>(std::clamp(255.0f * c * shade, 0.0f, 255.0f));
      };
      const mrpt::img::TColor colour(channel(b.rgb[0]), channel(b.rgb[1]), channel(b.rgb[2]));
      mrpt::opengl::TTriangle t1(a, b2, c, n, n, n), t2(a, c, d, n, n, n);
      t1.setColor(colour);
      t2.setColor(colour);
      set->insertTriangle(t1);
      set->insertTriangle(t2);
    };
    // A flat box (zero extent along an axis) is drawn as its min-side face only: its two
    // faces there would coincide, and their different shades fight in the depth test.
    const bool flat_x = x[0] == x[1], flat_y = y[0] == y[1], flat_z = z[0] == z[1];
    quad(corner(0, 0, 0), corner(0, 1, 0), corner(0, 1, 1), corner(0, 0, 1), {-1, 0, 0});
    if (!flat_x)
      quad(corner(1, 0, 0), corner(1, 0, 1), corner(1, 1, 1), corner(1, 1, 0), {1, 0, 0});
    quad(corner(0, 0, 0), corner(0, 0, 1), corner(1, 0, 1), corner(1, 0, 0), {0, -1, 0});
    if (!flat_y)
      quad(corner(0, 1, 0), corner(1, 1, 0), corner(1, 1, 1), corner(0, 1, 1), {0, 1, 0});
    quad(corner(0, 0, 0), corner(1, 0, 0), corner(1, 1, 0), corner(0, 1, 0), {0, 0, -1});
    if (!flat_z)
      quad(corner(0, 0, 1), corner(0, 1, 1), corner(1, 1, 1), corner(1, 0, 1), {0, 0, 1});
  }
  set->enableLight(false);
  return set;
}

// MRPT's exceptions carry a banner, the failed assertion over several lines and a call
// stack: keep the assertion's first line.
std::string firstMessageLine(const std::string& what) {
  std::string text = what;
  const size_t m = text.find("Message:");
  if (m != std::string::npos) text = text.substr(m + 8);
  const size_t a = text.find_first_not_of(" \t\n");
  if (a == std::string::npos) return "unknown error";
  text = text.substr(a);
  return text.substr(0, text.find('\n'));
}

void checkTag(const Tag& t) {
  if (t.cells < 3 || t.border_cells < 1 || t.border_cells > t.cells ||
      (t.cells - t.border_cells) % 2 != 0) {
    throw std::invalid_argument("render: tag bitmap of " + std::to_string(t.cells) +
                                " cells with a " + std::to_string(t.border_cells) +
                                "-cell black square is not a fiducial");
  }
  if (t.pixels.size() != static_cast<size_t>(t.cells * t.cells))
    throw std::invalid_argument("render: tag bitmap has the wrong number of pixels");
  if (!(t.size > 0.0)) throw std::invalid_argument("render: tag size and ground sizes must be > 0");
}

void checkScene(const Scene& s) {
  if (s.draw_tag) checkTag(s.tag);
  for (const Tag& t : s.more_tags)
    if (s.draw_tag) checkTag(t);
  if (!(s.ground_extent > 0.0) || !(s.ground_cell > 0.0))
    throw std::invalid_argument("render: tag size and ground sizes must be > 0");
  for (const Wall& w : s.walls) {
    if (!(w.width > 0.0) || !(w.height > 0.0) || w.texture_width < 1 || w.texture_height < 1 ||
        w.texture.size() != static_cast<size_t>(w.texture_width * w.texture_height))
      throw std::invalid_argument("render: a wall needs sizes > 0 and a texture of its size");
  }
}

}  // namespace

struct OffscreenContext::Impl {
  std::unique_ptr<mrpt::opengl::CFBORender> fbo;
};

OffscreenContext::OffscreenContext(int width, int height)
    : width_(width), height_(height), impl_(std::make_unique<Impl>()) {
  if (width < 1 || height < 1)
    throw std::invalid_argument("render: the image size must be at least 1 x 1 px");
  mrpt::opengl::CFBORender::Parameters p(static_cast<unsigned>(width),
                                         static_cast<unsigned>(height));
  try {
    impl_->fbo = std::make_unique<mrpt::opengl::CFBORender>(p);
  } catch (const std::exception& e) {
    throw std::runtime_error(
        "render: no offscreen OpenGL context: no usable EGL device was found. Install Mesa's "
        "EGL (scripts/setup.sh: libegl1 libegl-mesa0 libgl1-mesa-dri) or use --camera-mode "
        "geometric. (MRPT: " +
        firstMessageLine(e.what()) + ")");
  }
}

OffscreenContext::~OffscreenContext() = default;

struct Renderer::Impl {
  mrpt::opengl::COpenGLScene scene;
  std::shared_ptr<OffscreenContext> context;
  mrpt::img::CImage rgb;
  mrpt::opengl::CFBORender& fbo() { return *context->impl_->fbo; }
};

Renderer::Renderer(const Scene& scene, const features::CameraIntrinsics& k,
                   std::shared_ptr<OffscreenContext> context)
    : impl_(std::make_unique<Impl>()) {
  checkScene(scene);
  if (context && (context->width() != k.width || context->height() != k.height))
    throw std::invalid_argument("render: the offscreen context is " +
                                std::to_string(context->width()) + " x " +
                                std::to_string(context->height()) + " px, the camera " +
                                std::to_string(k.width) + " x " + std::to_string(k.height));
  auto& gl = impl_->scene;
  auto vp = gl.getViewport();
  vp->setCustomBackgroundColor({scene.background[0], scene.background[1], scene.background[2]});
  vp->lightParameters().ambient = {0.55f, 0.55f, 0.55f, 1.0f};

  if (scene.ground) {
    auto ground = mrpt::opengl::CTexturedPlane::Create();
    const float e = static_cast<float>(scene.ground_extent);
    ground->setPlaneCorners(-e, e, -e, e);
    const int cells = std::max(2, static_cast<int>(std::lround(2.0 * e / scene.ground_cell)));
    ground->assignImage(checkerTexture(std::min(cells, 256)));
    ground->setLocation(0.0, 0.0, scene.ground_z);
    gl.insert(ground);
  }
  for (const Wall& w : scene.walls) gl.insert(wallPlane(w));
  if (!scene.boxes.empty()) {
    gl.insert(boxTriangles(scene.boxes));
  }
  if (scene.draw_tag) {
    gl.insert(tagPlane(scene.tag));
    for (const Tag& more : scene.more_tags) gl.insert(tagPlane(more));
  }

  impl_->context = context ? std::move(context)
                            : std::make_shared<OffscreenContext>(k.width, k.height);
  mrpt::img::TCamera cam;
  cam.ncols = static_cast<uint32_t>(k.width);
  cam.nrows = static_cast<uint32_t>(k.height);
  cam.fx(k.px);
  cam.fy(k.py);
  cam.cx(k.u0 + kPixelCentre);
  cam.cy(k.v0 + kPixelCentre);
  mrpt::opengl::CCamera& c = impl_->fbo().getCamera(gl);
  c.setProjectiveFromPinhole(cam);
  c.set6DOFMode(true);
}

Renderer::~Renderer() = default;

namespace {

// The grey of a BGR row (CImage keeps BGR). Plain x86-64 keeps this loop scalar, 0.3 ms a
// frame (15 % of a render); the AVX2 build 0.07 ms. Integer arithmetic: the same bytes.
TCMPC_AVX2_CLONES void lumaRow(const uint8_t* src, unsigned char* dst, unsigned width) {
  for (unsigned x = 0; x < width; ++x, src += 3) dst[x] = common::luma601(src[2], src[1], src[0]);
}

}  // namespace

void Renderer::render(const Eigen::Matrix3d& w_R_c, const Eigen::Vector3d& w_p_c,
                      vpImage<unsigned char>* out) {
  mrpt::opengl::CCamera& c = impl_->fbo().getCamera(impl_->scene);
  c.setPose(toPose(w_R_c, w_p_c));
  impl_->fbo().render_RGB(impl_->scene, impl_->rgb);
  const mrpt::img::CImage& rgb = impl_->rgb;
  const unsigned w = static_cast<unsigned>(rgb.getWidth()),
                 h = static_cast<unsigned>(rgb.getHeight());
  out->resize(h, w);
  for (unsigned y = 0; y < h; ++y) lumaRow(rgb.ptrLine<uint8_t>(y), (*out)[y], w);
}

}  // namespace tcmpc::render
