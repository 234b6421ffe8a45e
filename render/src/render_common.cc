// What both backends share: names, the camera, the light, the boxes' alphas, image comparison.
#include <Eigen/Geometry>
#include <charconv>
#include <cmath>

#include "toile/core/validate.h"
#include "toile/processing/colour_map.h"
#include "toile/render/renderer.h"

namespace toile::render {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180;

Result<double> ParseNumber(std::string_view text, std::string_view what) {
  double value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(value))
    return MakeError(ErrorCode::kInvalidArgument, "{} '{}': not a number", what, text);
  return value;
}

}  // namespace

Result<RenderMode> ParseMode(std::string_view name) {
  if (auto mode = EnumFromString<RenderMode>(name)) return *mode;
  return MakeError(ErrorCode::kInvalidArgument, "mode '{}': expected one of {}", name,
                   EnumChoices<RenderMode>());
}

Result<ViewDistance> ParseDistance(std::string_view name) {
  if (auto distance = EnumFromString<ViewDistance>(name)) return *distance;
  return MakeError(ErrorCode::kInvalidArgument, "view '{}': expected one of {}", name,
                   EnumChoices<ViewDistance>());
}

Result<double> ParseAngle(std::string_view text) {
  if (text == "front") return 0.0;
  if (text == "intermediate") return kGrazingDeg / 2;
  if (text == "grazing") return kGrazingDeg;
  TOILE_ASSIGN_OR_RETURN(double deg, ParseNumber(text, "angle"));
  if (deg < 0 || deg > 85)
    return MakeError(ErrorCode::kInvalidArgument,
                     "angle {}: expected front, intermediate, grazing or 0 to 85 degrees", text);
  return deg;
}

Result<Light> ParseLight(std::string_view text) {
  const size_t comma = text.find(',');
  if (comma == std::string_view::npos)
    return MakeError(ErrorCode::kInvalidArgument,
                     "light '{}': expected AZ,EL in degrees, e.g. 135,45", text);
  Light light;
  TOILE_ASSIGN_OR_RETURN(light.azimuth_deg, ParseNumber(text.substr(0, comma), "light azimuth"));
  TOILE_ASSIGN_OR_RETURN(light.elevation_deg,
                         ParseNumber(text.substr(comma + 1), "light elevation"));
  if (light.elevation_deg <= 0 || light.elevation_deg > 90)
    return MakeError(ErrorCode::kInvalidArgument,
                     "light elevation {}: must be in (0, 90] degrees above the canvas",
                     light.elevation_deg);
  return light;
}

Result<Backend> ParseBackend(std::string_view name) {
  if (name == "cpu") return Backend::kCpu;
  if (name == "gl") return Backend::kGl;
  return MakeError(ErrorCode::kInvalidArgument, "backend '{}': expected cpu or gl", name);
}

Status ViewSpec::Validate() const {
  return Check()
      .InRange("angle_deg", angle_deg, 0.0, 85.0)
      .Finite("azimuth_deg", azimuth_deg)
      .InOpenRange("fov_y_deg", fov_y_deg, 1.0, 120.0)
      .Positive("zoom", zoom)
      .Done();
}

Status RenderOptions::Validate() const {
  return Check()
      .Positive("step_texels", step_texels)
      .AtLeast("min_linear_steps", min_linear_steps, 1)
      .That(max_linear_steps >= min_linear_steps, "max_linear_steps", "must be >= min_linear_steps")
      .AtMost("max_linear_steps", max_linear_steps, 4096)
      .InRange("binary_steps", binary_steps, 0, 32)
      .InRange("supersampling", supersampling, 1, 8)
      .InRange("parallax_iterations", parallax_iterations, 0, 16)
      .Nested("blend", blend.Validate())
      .Done();
}

Eigen::Vector3d Light::Direction() const {
  const double az = azimuth_deg * kDeg, el = elevation_deg * kDeg;
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

Camera MakeCamera(const DigitalCopy& copy, const ViewSpec& view, int width, int height) {
  const auto& m = copy.manifest;
  Camera c;
  c.width = width;
  c.height = height;
  c.fov_y_deg = view.fov_y_deg;
  c.target = Eigen::Vector3d(m.WidthMm() / 2, m.HeightMm() / 2, m.bump_plane_mm);
  const double tan_y = std::tan(view.fov_y_deg * kDeg / 2), tan_x = tan_y * width / double(height);
  const double framed =
      1.05 * std::max(m.WidthMm() / 2 / tan_x, m.HeightMm() / 2 / tan_y) + m.max_height_mm;
  const double factor = view.distance == ViewDistance::kClose ? 0.2
                        : view.distance == ViewDistance::kFar ? 3.0
                                                              : 1.0;
  const double distance = framed * factor / view.zoom;
  const double a = view.angle_deg * kDeg, az = view.azimuth_deg * kDeg;
  const Eigen::Vector3d to_eye(std::sin(a) * std::cos(az), std::sin(a) * std::sin(az), std::cos(a));
  c.eye = c.target + distance * to_eye;
  c.up = std::abs(to_eye.y()) > 0.99 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY();
  c.near_mm = std::max(0.05, 0.02 * distance);
  c.far_mm = distance + 2 * (m.WidthMm() + m.HeightMm()) + 100;
  return c;
}

CameraBasis Camera::Basis() const {
  const Eigen::Vector3d f = (target - eye).normalized(), r = f.cross(up).normalized();
  return {f, r, r.cross(f)};
}

Eigen::Matrix4d Camera::ViewFromWorld() const {
  const auto [f, r, u] = Basis();
  Eigen::Matrix4d v = Eigen::Matrix4d::Identity();
  v.block<1, 3>(0, 0) = r.transpose();
  v.block<1, 3>(1, 0) = u.transpose();
  v.block<1, 3>(2, 0) = -f.transpose();
  v(0, 3) = -r.dot(eye);
  v(1, 3) = -u.dot(eye);
  v(2, 3) = f.dot(eye);
  return v;
}

Eigen::Matrix4d Camera::ClipFromView() const {
  const double t = 1 / std::tan(fov_y_deg * kDeg / 2), aspect = width / double(height);
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = t / aspect;
  p(1, 1) = t;
  p(2, 2) = -(far_mm + near_mm) / (far_mm - near_mm);
  p(2, 3) = -2 * far_mm * near_mm / (far_mm - near_mm);
  p(3, 2) = -1;
  return p;
}

PixelRays Camera::Rays() const {
  const double tan_y = std::tan(fov_y_deg * kDeg / 2), tan_x = tan_y * width / double(height);
  return PixelRays(Basis(), tan_x, tan_y, width, height);
}

double BlendRatioOf(const DigitalCopy& copy, const processing::ReliefBox& box,
                    const Eigen::Vector3d& eye, BlendRatio measure) {
  const double above = box.hmax_mm - copy.manifest.bump_plane_mm;
  if (!(above > 0)) return 0;
  const Eigen::Vector3d i(box.umax * copy.manifest.pitch_mm, box.vmax * copy.manifest.pitch_mm,
                          box.hmax_mm);
  const Eigen::Vector3d ci = i - eye;
  const double ci_length = ci.norm(), cos_theta = -ci.z() / ci_length;
  if (cos_theta <= 1e-9) return std::numeric_limits<double>::infinity();  // seen from below
  const double ib = above / cos_theta;
  if (measure == BlendRatio::kIbOverCi) return ib / ci_length;
  return ib * std::sqrt(std::max(0.0, 1 - cos_theta * cos_theta)) / ci_length;
}

std::vector<float> BoxAlphas(const DigitalCopy& copy, const Camera& camera, RenderMode mode,
                             const BlendDefaults& blend) {
  std::vector<float> alphas(copy.boxes.size(), 0.f);
  if (mode != RenderMode::kHybrid && mode != RenderMode::kAdaptive) return alphas;
  for (size_t b = 0; b < copy.boxes.size(); ++b) {
    if (mode == RenderMode::kHybrid) {
      alphas[b] = 1;
      continue;
    }
    const double kr = blend.k * BlendRatioOf(copy, copy.boxes[b], camera.eye, blend.r);
    alphas[b] = float(std::clamp((kr - blend.eps_min) / (blend.eps_max - blend.eps_min), 0.0, 1.0));
  }
  return alphas;
}

namespace {
template <typename F>
void ForCovered(const Frame& a, const Frame& b, F f) {
  for (int y = 0; y < a.rgb.height(); ++y)
    for (int x = 0; x < a.rgb.width(); ++x) {
      if (!a.coverage(x, y) && !b.coverage(x, y)) continue;
      for (int c = 0; c < 3; ++c)
        f(processing::SrgbEncode(a.rgb(x, y, c)) - processing::SrgbEncode(b.rgb(x, y, c)));
    }
}
}  // namespace

double Psnr(const Frame& a, const Frame& b) {
  if (a.rgb.width() != b.rgb.width() || a.rgb.height() != b.rgb.height()) return 0;
  double sum = 0;
  size_t n = 0;
  ForCovered(a, b, [&](double d) {
    sum += d * d;
    ++n;
  });
  if (n == 0 || sum == 0) return std::numeric_limits<double>::infinity();
  return 10 * std::log10(double(n) / sum);
}

double MeanAbsoluteDifference(const Frame& a, const Frame& b) {
  double sum = 0;
  size_t n = 0;
  ForCovered(a, b, [&](double d) {
    sum += std::abs(d);
    ++n;
  });
  return n ? sum / double(n) : 0;
}

double MaxBlockDifference(const Frame& a, const Frame& b, int block) {
  double worst = 0;
  const int w = a.rgb.width(), h = a.rgb.height();
  if (w != b.rgb.width() || h != b.rgb.height() || block < 1)
    return std::numeric_limits<double>::infinity();
  for (int y0 = 0; y0 < h; y0 += block)
    for (int x0 = 0; x0 < w; x0 += block) {
      double sum = 0;
      int n = 0;
      for (int y = y0; y < std::min(h, y0 + block); ++y)
        for (int x = x0; x < std::min(w, x0 + block); ++x, ++n)
          for (int c = 0; c < 3; ++c)
            sum += std::abs(processing::SrgbEncode(a.rgb(x, y, c)) -
                            processing::SrgbEncode(b.rgb(x, y, c))) /
                   3;
      worst = std::max(worst, sum / n);
    }
  return worst;
}

IsolatedPixels FindIsolatedPixels(const Frame& frame, double threshold) {
  IsolatedPixels out;
  const int w = frame.rgb.width(), h = frame.rgb.height();
  auto covered = [&](int x, int y) {
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if (!frame.coverage(x + dx, y + dy)) return false;
    return true;
  };
  for (int y = 1; y + 1 < h; ++y)
    for (int x = 1; x + 1 < w; ++x) {
      if (!covered(x, y)) continue;
      double excess = -1;
      for (int c = 0; c < 3; ++c) {
        double neighbours = -1;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx)
            if (dx || dy) neighbours = std::max(neighbours, double(frame.rgb(x + dx, y + dy, c)));
        excess = std::max(excess, processing::SrgbEncode(frame.rgb(x, y, c)) -
                                      processing::SrgbEncode(float(neighbours)));
      }
      if (excess > out.max_excess) {
        out.max_excess = excess;
        out.max_x = x;
        out.max_y = y;
      }
      if (excess > threshold) ++out.count;
    }
  return out;
}

Image<uint8_t> ToPicture(const Frame& frame) {
  Image<uint8_t> out(frame.rgb.width(), frame.rgb.height(), 3);
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x)
      for (int c = 0; c < 3; ++c)
        out(x, y, c) = uint8_t(std::lround(255 * processing::SrgbEncode(frame.rgb(x, y, c))));
  return out;
}

Result<std::unique_ptr<Renderer>> MakeRenderer(Backend backend,
                                               std::shared_ptr<const DigitalCopy> copy) {
  if (backend == Backend::kCpu) return MakeCpuRenderer(std::move(copy));
  return MakeGlRenderer(std::move(copy));
}

}  // namespace toile::render
