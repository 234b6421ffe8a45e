// The hybrid renderer of a digital copy (the paper's section 5): one interface, two backends —
// the CPU reference (the oracle, multithreaded, mesh mode ray-traced with Embree) and OpenGL 4.5
// through EGL (Mesa's llvmpipe without a GPU). Both evaluate the same maths (render/src/shading.h
// and its GLSL twin), so that their images agree.
//
// Everything is in the copy's frame (mm; x right, y up, z out of the canvas). The light is a
// distant lamp of irradiance pi (a white Lambertian texel facing it renders at 1), no cast shadows.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "toile/core/config.h"
#include "toile/core/error.h"
#include "toile/core/image.h"
#include "toile/processing/copy/digital_copy.h"

namespace toile::render {

using processing::BlendDefaults;
using processing::BlendRatio;
using processing::DigitalCopy;

enum class RenderMode {
  kMesh,      // the full heightfield as triangles: the reference
  kBump,      // the plane at the bump height, bump mapped
  kRelief,    // relief mapping over the whole plane
  kHybrid,    // the bump plane + every box by relief mapping
  kAdaptive,  // the bump plane + each box blended in by its alpha
};
inline constexpr RenderMode kAllModes[] = {RenderMode::kMesh, RenderMode::kBump,
                                           RenderMode::kRelief, RenderMode::kHybrid,
                                           RenderMode::kAdaptive};
enum class ViewDistance { kClose, kFramed, kFar };

}  // namespace toile::render

template <>
struct toile::EnumNames<toile::render::RenderMode> {
  static constexpr std::pair<toile::render::RenderMode, std::string_view> kValues[] = {
      {toile::render::RenderMode::kMesh, "mesh"},
      {toile::render::RenderMode::kBump, "bump"},
      {toile::render::RenderMode::kRelief, "relief"},
      {toile::render::RenderMode::kHybrid, "hybrid"},
      {toile::render::RenderMode::kAdaptive, "adaptive"}};
};
template <>
struct toile::EnumNames<toile::render::ViewDistance> {
  static constexpr std::pair<toile::render::ViewDistance, std::string_view> kValues[] = {
      {toile::render::ViewDistance::kClose, "close"},
      {toile::render::ViewDistance::kFramed, "framed"},
      {toile::render::ViewDistance::kFar, "far"}};
};

namespace toile::render {

inline std::string_view ModeName(RenderMode mode) { return EnumToString(mode); }
Result<RenderMode> ParseMode(std::string_view name);
inline std::string_view DistanceName(ViewDistance distance) { return EnumToString(distance); }
Result<ViewDistance> ParseDistance(std::string_view name);

// A camera aimed at the copy's centre. framed: the whole copy fills the image; close: a fifth
// of that distance; far: three times it. angle_deg from the canvas normal (0 front, 70
// grazing), the camera on the side given by azimuth_deg (270: below the painting, looking up).
struct ViewSpec {
  ViewDistance distance = ViewDistance::kFramed;
  double angle_deg = 0;
  double azimuth_deg = 270;
  double fov_y_deg = 40;
  double zoom = 1;  // the distance divided by this (the viewer's wheel)

  Status Validate() const;
};
inline constexpr double kGrazingDeg = 70;
Result<double> ParseAngle(std::string_view text);  // front | grazing | intermediate | DEG

// The camera's axes in the copy frame: towards the target, right, and up on the image.
struct CameraBasis {
  Eigen::Vector3d forward, right, up;
};

// The rays through a camera's pixels, its basis and field computed once.
class PixelRays {
 public:
  PixelRays(const CameraBasis& basis, double tan_x, double tan_y, int width, int height)
      : basis_(basis), tan_x_(tan_x), tan_y_(tan_y), width_(width), height_(height) {}
  // The unit ray through pixel (x, y)'s centre, y = 0 at the top row.
  Eigen::Vector3d Direction(double x, double y) const {
    const double sx = (2 * (x + 0.5) / width_ - 1) * tan_x_,
                 sy = (1 - 2 * (y + 0.5) / height_) * tan_y_;
    return (basis_.forward + sx * basis_.right + sy * basis_.up).normalized();
  }

 private:
  CameraBasis basis_;
  double tan_x_, tan_y_;
  int width_, height_;
};

struct Camera {
  Eigen::Vector3d eye{0, 0, 100}, target{0, 0, 0}, up{0, 1, 0};
  double fov_y_deg = 40;
  int width = 640, height = 480;
  double near_mm = 1, far_mm = 1000;

  CameraBasis Basis() const;
  // OpenGL's matrices (column vectors, right-handed, depth to [-1, 1]).
  Eigen::Matrix4d ViewFromWorld() const;
  Eigen::Matrix4d ClipFromView() const;
  PixelRays Rays() const;
};
Camera MakeCamera(const DigitalCopy& copy, const ViewSpec& view, int width, int height);

struct Light {
  double azimuth_deg = 135, elevation_deg = 45;  // from the canvas's +x, towards +y; above it
  Eigen::Vector3d Direction() const;             // towards the lamp
};
Result<Light> ParseLight(std::string_view text);  // "AZ,EL" in degrees

struct RenderOptions {
  RenderMode mode = RenderMode::kAdaptive;
  // Relief mapping's linear search takes one step per `step_texels` of the ray's footprint in the
  // texture, between min_linear_steps and max_linear_steps, then binary_steps halvings.
  double step_texels = 0.5;
  int min_linear_steps = 8;
  int max_linear_steps = 256;
  int binary_steps = 6;
  // The bump plane's look-ups moved along the view ray to the height found there, this many
  // times (parallax mapping); 0 is the plain bump-mapped plane.
  int parallax_iterations = 3;
  BlendDefaults blend;      // K, eps_min, eps_max (the copy's defaults unless set)
  bool show_boxes = false;  // tint every drawn box by its alpha (green 0 -> red 1)
  // s x s rays a pixel, box filtered: without it the canvas's weave and brush marks alias at
  // framed and far views, and two renderings differ by where their samples fall.
  int supersampling = 3;

  Status Validate() const;
};

// Linear RGB, row 0 at the top; coverage 255 where the copy was drawn.
struct Frame {
  Image<float> rgb;
  Image<uint8_t> coverage;
  size_t boxes_drawn = 0;   // alpha > 0
  size_t boxes_opaque = 0;  // alpha = 1
};

class Renderer {
 public:
  virtual ~Renderer() = default;
  virtual std::string Name() const = 0;  // "cpu", "gl (llvmpipe ...)"
  virtual Result<Frame> Render(const Camera& camera, const Light& light,
                               const RenderOptions& options) = 0;
  // Seconds per frame over `frames` frames drawn back to back (no read-back on the GL backend).
  virtual Result<double> TimeFrames(const Camera& camera, const Light& light,
                                    const RenderOptions& options, int frames) = 0;
};

enum class Backend { kCpu, kGl };
Result<Backend> ParseBackend(std::string_view name);

Result<std::unique_ptr<Renderer>> MakeCpuRenderer(std::shared_ptr<const DigitalCopy> copy);
// kUnsupported, saying why, where EGL or OpenGL 4.5 cannot start.
Result<std::unique_ptr<Renderer>> MakeGlRenderer(std::shared_ptr<const DigitalCopy> copy);
Result<std::unique_ptr<Renderer>> MakeRenderer(Backend backend,
                                               std::shared_ptr<const DigitalCopy> copy);

// Every box's alpha for this camera: 1 in hybrid mode, the adaptive blend otherwise.
std::vector<float> BoxAlphas(const DigitalCopy& copy, const Camera& camera, RenderMode mode,
                             const BlendDefaults& blend);
// r for a box seen from `eye` (processing::BlendRatio says what it measures).
double BlendRatioOf(const DigitalCopy& copy, const processing::ReliefBox& box,
                    const Eigen::Vector3d& eye, BlendRatio measure);

// PSNR (dB) of the sRGB-encoded images, over the pixels either image covers; +inf if equal.
double Psnr(const Frame& a, const Frame& b);
// Mean absolute sRGB difference over the pixels either covers (frame-to-frame change).
double MeanAbsoluteDifference(const Frame& a, const Frame& b);
// The largest mean absolute sRGB difference over any `block` x `block` tile: a local change such
// as a box popping in, which a mean over the frame would dilute.
double MaxBlockDifference(const Frame& a, const Frame& b, int block = 8);
// Pixels brighter than every one of their 8 neighbours, in any colour channel (sRGB, 0 to 1):
// a sparkle, one texel whose lobe or normal no sample held, stands alone where a highlight
// spreads over its neighbours. Only pixels whose neighbours are all covered count.
struct IsolatedPixels {
  double max_excess = 0;       // the most that a pixel stands above the brightest of its neighbours
  int max_x = -1, max_y = -1;  // where that pixel is
  size_t count = 0;            // pixels that stand above them by more than the threshold
};
IsolatedPixels FindIsolatedPixels(const Frame& frame, double threshold);
// 8-bit sRGB picture, R G B (as WriteImage takes it).
Image<uint8_t> ToPicture(const Frame& frame);

}  // namespace toile::render
