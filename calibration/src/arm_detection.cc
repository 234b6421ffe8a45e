// The light arm's calibration, its first half: what each frame of the arm stream shows — the
// chrome sphere's disc and limb, each lamp position's highlight — and the figures of it
// (arm_fit.cc fits the arm to them).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "figure.h"
#include "statistics.h"
#include "toile/calibration/arm.h"
#include "toile/core/files.h"
#include "toile/core/log.h"

namespace toile::calibration {
namespace {

// A frame as one float channel whose pixel (x, y) lies at camera pixel (x, y) + offset: raw Bayer
// mosaics (one channel) are averaged over each 2 x 2 quad (one of every filter), which puts the
// result half a pixel down and right; other frames are the mean of their channels.
struct Luminance {
  Image<float> image;
  Image<float> raw;  // the mean of the channels, before the 2 x 2 average (empty: `image` is it)
  double offset = 0;
  double full_scale = 0;  // of the raw values

  const Image<float>& Raw() const { return raw.empty() ? image : raw; }
};

Luminance ToLuminance(const AnyImage& frame, bool bayer, int bit_depth) {
  Luminance out;
  out.full_scale = double((1 << bit_depth) - 1);
  std::visit(
      [&](const auto& im) {
        Image<float> mean(im.width(), im.height(), 1);
        for (int y = 0; y < im.height(); ++y)
          for (int x = 0; x < im.width(); ++x) {
            float sum = 0;
            for (int c = 0; c < im.channels(); ++c) sum += float(im(x, y, c));
            mean(x, y, 0) = sum / float(im.channels());
          }
        if (!bayer) {
          out.image = std::move(mean);
          return;
        }
        out.image = Image<float>(im.width() - 1, im.height() - 1, 1);
        for (int y = 0; y + 1 < im.height(); ++y)
          for (int x = 0; x + 1 < im.width(); ++x)
            out.image(x, y, 0) = 0.25f * (mean(x, y, 0) + mean(x + 1, y, 0) + mean(x, y + 1, 0) +
                                          mean(x + 1, y + 1, 0));
        out.raw = std::move(mean);
        out.offset = 0.5;
      },
      frame);
  return out;
}

// The darkest round blob of the silhouette: the sphere's disc, coarse.
Status FindDisc(SphereObservation& s, const std::string& where) {
  const Image<float>& im = s.silhouette;
  std::vector<float> values(im.values().begin(), im.values().end());
  const size_t lo_i = values.size() / 100, mid_i = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + lo_i, values.end());
  const float lo = values[lo_i];
  std::nth_element(values.begin(), values.begin() + mid_i, values.end());
  const float median = values[mid_i];
  cv::Mat dark(im.height(), im.width(), CV_8U);
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x)
      dark.at<uint8_t>(y, x) = im(x, y, 0) < lo + 0.3f * (median - lo) ? 255 : 0;
  cv::morphologyEx(dark, dark, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(dark, labels, stats, centroids, 8);
  double best = 0;
  for (int i = 1; i < n; ++i) {
    const double area = stats.at<int>(i, cv::CC_STAT_AREA);
    const double w = stats.at<int>(i, cv::CC_STAT_WIDTH), h = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    if (area < 200) continue;
    const double fill = area / (std::numbers::pi * 0.25 * std::max(w, h) * std::max(w, h));
    const double score = area * fill * fill;
    if (score > best) {
      best = score;
      s.disc_center_px = {centroids.at<double>(i, 0), centroids.at<double>(i, 1)};
      s.disc_radius_px = std::sqrt(area / std::numbers::pi);
    }
  }
  if (best == 0) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: no dark round disc in the silhouette frames: is the chrome sphere in the "
                     "camera's field, with lit background around it? Place it and capture again",
                     where);
  }
  return Ok();
}

// Sub-pixel limb points on radial profiles from the disc's centre: where the profile crosses
// halfway from the sphere's level to the background's, nearest the disc's radius and within
// `band` of it, dark before and bright after. Profiles whose background is dark there (a shadow,
// dark paint) give none.
void FindLimb(SphereObservation& s, const ArmCalibrationOptions& options, double band) {
  const Image<float>& im = s.silhouette;
  const double r = s.disc_radius_px;
  const Eigen::Vector2d c = s.disc_center_px;
  constexpr double kStep = 0.25;
  const int rays = options.limb_rays;
  const double rho0 = 0.5 * r, rho1 = 1.6 * r;
  const auto index = [&](double rho) { return size_t(std::lround((rho - rho0) / kStep)); };
  std::vector<std::vector<float>> profiles(static_cast<size_t>(rays));
  std::vector<double> inner, outer;
  for (int i = 0; i < rays; ++i) {
    const double a = 2 * std::numbers::pi * i / rays;
    const Eigen::Vector2d d(std::cos(a), std::sin(a));
    for (double rho = rho0; rho <= rho1; rho += kStep) {
      const Eigen::Vector2d p = c + rho * d;
      const float v = BilinearSample(im, p.x(), p.y(), 0);
      profiles[size_t(i)].push_back(v);
      if (rho < 0.75 * r) inner.push_back(v);
      if (rho > 1.2 * r && rho < 1.5 * r) outer.push_back(v);
    }
  }
  const double sphere_level = Median(inner), background = Median(outer);
  s.limb.clear();
  for (int i = 0; i < rays; ++i) {
    const auto& prof = profiles[size_t(i)];
    // The background just outside the limb band, on this profile.
    std::vector<double> own_outer;
    for (double rho = r + band + 2; rho < r + band + 8 && index(rho) < prof.size(); rho += kStep)
      own_outer.push_back(prof[index(rho)]);
    const double b = Median(own_outer);
    if (b - sphere_level < options.min_limb_contrast * (background - sphere_level)) continue;
    const double half = 0.5 * (sphere_level + b);
    std::optional<double> limb;
    for (double rho = std::max(rho0 + kStep, r - band); rho <= r + band; rho += kStep) {
      const size_t j = index(rho);
      if (j >= prof.size()) break;
      if (prof[j - 1] < half && prof[j] >= half) {
        const double at = rho - kStep + kStep * (half - prof[j - 1]) / (prof[j] - prof[j - 1]);
        if (!limb || std::abs(at - r) < std::abs(*limb - r)) limb = at;
      }
    }
    if (!limb) continue;
    // Dark for 2 px before the crossing, bright for 2 px after it.
    bool clean = true;
    for (double rho = *limb - 2; rho < *limb - 0.5 && clean; rho += kStep)
      clean = index(rho) < prof.size() && prof[index(rho)] < half;
    for (double rho = *limb + 0.75; rho < *limb + 2.5 && clean; rho += kStep)
      clean = index(rho) < prof.size() && prof[index(rho)] > half;
    if (!clean) continue;
    const double a = 2 * std::numbers::pi * i / rays;
    s.limb.emplace_back(c + *limb * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  // Re-centre on the limb points (the least-squares circle through them) for the next pass.
  if (s.limb.size() >= 3) {
    Eigen::MatrixXd A(s.limb.size(), 3);
    Eigen::VectorXd b(s.limb.size());
    for (size_t i = 0; i < s.limb.size(); ++i) {
      A.row(Eigen::Index(i)) << s.limb[i].x(), s.limb[i].y(), 1;
      b(Eigen::Index(i)) = -s.limb[i].squaredNorm();
    }
    const Eigen::Vector3d x = A.colPivHouseholderQr().solve(b);
    const Eigen::Vector2d centre(-x(0) / 2, -x(1) / 2);
    const double radius2 = centre.squaredNorm() - x(2);
    if (radius2 > 0) {
      s.disc_center_px = centre;
      s.disc_radius_px = std::sqrt(radius2);
    }
  }
}

// The lamp's highlight inside the disc: its brightest pixel, the intensity centroid of a window
// around it above the disc's median; nullopt with the reason when there is none.
std::variant<SphereHighlight, std::string> FindHighlight(const Luminance& lum,
                                                         const SphereObservation& s,
                                                         const ArmCalibrationOptions& options) {
  const Image<float>& im = lum.image;
  const double r = 0.95 * s.disc_radius_px;
  const Eigen::Vector2d c = s.disc_center_px - Eigen::Vector2d::Constant(lum.offset);
  std::vector<double> disc;
  int px = -1, py = -1;
  float peak = -1;
  for (int y = std::max(0, int(c.y() - r)); y <= std::min(im.height() - 1, int(c.y() + r)); ++y)
    for (int x = std::max(0, int(c.x() - r)); x <= std::min(im.width() - 1, int(c.x() + r)); ++x) {
      if ((Eigen::Vector2d(x, y) - c).squaredNorm() > r * r) continue;
      const float v = im(x, y, 0);
      disc.push_back(v);
      if (v > peak) {
        peak = v;
        px = x;
        py = y;
      }
    }
  if (disc.size() < 50) return std::string("the sphere's disc is outside the frame");
  const double level = Median(disc);
  std::vector<double> deviations;
  for (double v : disc) deviations.push_back(std::abs(v - level));
  const double noise = std::max(1.4826 * Median(deviations), 0.5);
  const double snr = (peak - level) / noise;
  if (snr < options.min_highlight_snr)
    return fmt::format(
        "no highlight on the sphere (peak {:.1f} x its noise): the sphere is in "
        "shadow or the lamp's reflection is hidden",
        snr);
  const int w = options.highlight_window_px;
  // Saturation in the raw pixels under the centroid's window (a 2 x 2 average covers one more).
  const Image<float>& raw = lum.Raw();
  const int extra = raw.width() > im.width() ? 1 : 0;
  float raw_peak = 0;
  for (int y = std::max(0, py - w); y <= std::min(raw.height() - 1, py + w + extra); ++y)
    for (int x = std::max(0, px - w); x <= std::min(raw.width() - 1, px + w + extra); ++x)
      raw_peak = std::max(raw_peak, raw(x, y, 0));
  if (raw_peak >= options.saturation_fraction * lum.full_scale)
    return std::string("the highlight saturates: lower the lamp power or the exposure");
  double sum = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (int y = std::max(0, py - w); y <= std::min(im.height() - 1, py + w); ++y)
    for (int x = std::max(0, px - w); x <= std::min(im.width() - 1, px + w); ++x) {
      const double v = std::max(0.0, double(im(x, y, 0)) - level);
      sum += v;
      centroid += v * Eigen::Vector2d(x, y);
    }
  SphereHighlight h;
  h.pixel = centroid / sum + Eigen::Vector2d::Constant(lum.offset);
  return h;
}

}  // namespace

Result<ArmCapture> ReadArmCapture(const Recording& rec, const ArmCalibrationOptions& options,
                                  const std::function<void(int, int)>& progress) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  const std::string where = fmt::format("recording '{}'", rec.directory.string());
  const DescriptorDoc* stream = rec.FindStream("arm");
  if (!stream) {
    return MakeError(
        ErrorCode::kNotFound,
        "{}: no 'arm' stream: record the arm's calibration (toile sim scan --plan arm, "
        "or the daemon's arm plan)",
        where);
  }
  const nlohmann::json& config = stream->configuration;
  ArmCapture capture;
  capture.sphere_radius_mm = config.value("sphere_radius_mm", 0.0);
  if (!(capture.sphere_radius_mm > 0)) {
    return MakeError(ErrorCode::kCorrupt, "{}: the arm stream does not give the sphere's radius",
                     where);
  }
  if (!config.contains("lamp_positions") || !config["lamp_positions"].is_array()) {
    return MakeError(ErrorCode::kCorrupt, "{}: the arm stream does not list its lamp positions",
                     where);
  }
  for (const auto& p : config["lamp_positions"])
    capture.plan.push_back({p.value("azimuth_deg", 0.0), p.value("elevation_deg", 0.0)});

  std::map<int, std::vector<const EventDoc*>> silhouettes;
  std::map<int, std::map<int, const EventDoc*>> highlights;
  for (const auto& e : rec.events) {
    if (e.stream != "arm") continue;
    const int sphere = e.data.value("sphere_index", -1);
    const std::string kind = e.data.value("kind", "");
    if (sphere < 0 || (kind != "silhouette" && kind != "highlight")) {
      return MakeError(ErrorCode::kCorrupt,
                       "{}: event {} (step '{}') lacks its sphere_index or kind", where, e.seq_num,
                       e.step_id);
    }
    if (kind == "silhouette") {
      silhouettes[sphere].push_back(&e);
      continue;
    }
    const int lamp = e.data.value("light_index", -1);
    if (lamp < 0 || lamp >= int(capture.plan.size())) {
      return MakeError(ErrorCode::kCorrupt,
                       "{}: event {} (step '{}'): light_index {} is not in "
                       "the plan of {} positions",
                       where, e.seq_num, e.step_id, lamp, capture.plan.size());
    }
    highlights[sphere][lamp] = &e;
  }
  int total = 0, done = 0;
  for (const auto& [k, frames] : silhouettes) total += int(frames.size() + highlights[k].size());
  auto load = [&](const EventDoc& e) -> Result<Luminance> {
    TOILE_ASSIGN_OR_RETURN(AnyImage image, rec.LoadFrame(e));
    const bool bayer =
        ColourLayoutOf(image, e.data.value("pixel_format", "")) == ColourLayout::kMosaic;
    const int bits = e.data.value("bit_depth", DepthOf(image) == PixelDepth::kU8 ? 8 : 16);
    if (capture.camera_width == 0) {
      capture.camera_width = WidthOf(image);
      capture.camera_height = HeightOf(image);
    } else if (WidthOf(image) != capture.camera_width || HeightOf(image) != capture.camera_height) {
      return MakeError(ErrorCode::kInvalidArgument, "{}: frame '{}' is {}x{}, the others {}x{}",
                       where, e.frame, WidthOf(image), HeightOf(image), capture.camera_width,
                       capture.camera_height);
    }
    if (progress) progress(++done, total);
    return ToLuminance(image, bayer, bits);
  };
  for (const auto& [k, frames] : silhouettes) {
    const std::string sphere_where = fmt::format("{}, sphere position {}", where, k);
    SphereObservation s;
    s.index = k;
    double offset = 0;
    for (const EventDoc* e : frames) {
      auto lum = load(*e);
      if (!lum)
        return std::unexpected(lum.error().WithContext(fmt::format("sphere position {}", k)));
      offset = lum->offset;
      if (s.silhouette.empty()) {
        s.silhouette = std::move(lum->image);
      } else {
        for (size_t i = 0; i < s.silhouette.values().size(); ++i)
          s.silhouette.values()[i] = std::max(s.silhouette.values()[i], lum->image.values()[i]);
      }
    }
    TOILE_RETURN_IF_ERROR(FindDisc(s, sphere_where));
    FindLimb(s, options, 0.3 * s.disc_radius_px);
    FindLimb(s, options, 4);  // again, near the limb's own circle
    FindLimb(s, options, 2);
    for (auto& p : s.limb) p += Eigen::Vector2d::Constant(offset);
    s.disc_center_px += Eigen::Vector2d::Constant(offset);
    for (const auto& [lamp, e] : highlights[k]) {
      auto lum = load(*e);
      if (!lum)
        return std::unexpected(lum.error().WithContext(fmt::format("sphere position {}", k)));
      auto found = FindHighlight(*lum, s, options);
      if (auto* h = std::get_if<SphereHighlight>(&found)) {
        h->lamp = lamp;
        s.highlights.push_back(*h);
      } else {
        s.missing.push_back(fmt::format("lamp position {} (azimuth {:.1f}, elevation {:.1f}): {}",
                                        lamp, capture.plan[size_t(lamp)].azimuth_deg,
                                        capture.plan[size_t(lamp)].elevation_deg,
                                        std::get<std::string>(found)));
      }
    }
    capture.spheres.push_back(std::move(s));
  }
  if (capture.spheres.empty())
    return MakeError(ErrorCode::kNotFound, "{}: the arm stream holds no silhouette frame", where);
  return capture;
}

Status WriteArmFigures(const std::filesystem::path& directory, const ArmCapture& capture,
                       const PinholeIntrinsics& camera, const ArmResult& result) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  const double R = capture.sphere_radius_mm;
  for (size_t k = 0; k < capture.spheres.size(); ++k) {
    const SphereObservation& s = capture.spheres[k];
    cv::Mat grey;
    cv::normalize(ToMat(s.silhouette), grey, 0, 255, cv::NORM_MINMAX, CV_8U);
    cv::Mat picture;
    cv::cvtColor(grey, picture, cv::COLOR_GRAY2BGR);
    for (const auto& p : s.limb)
      cv::circle(picture, cv::Point2d(p.x(), p.y()), 1, {0, 200, 0}, cv::FILLED, cv::LINE_AA);
    if (k < result.arm.spheres.size()) {
      // The fitted sphere's outline: the tangent cone's rays, projected.
      const Eigen::Vector3d c = result.arm.spheres[k].center_mm;
      const double d = c.norm(), along = (d * d - R * R) / d,
                   across = R * std::sqrt(d * d - R * R) / d;
      const Eigen::Vector3d w = c / d, a = w.unitOrthogonal(), b = w.cross(a);
      std::vector<cv::Point> outline;
      for (int i = 0; i < 180; ++i) {
        const double t = 2 * std::numbers::pi * i / 180;
        const auto p = camera.Project(along * w + across * (std::cos(t) * a + std::sin(t) * b));
        if (p) outline.emplace_back(int(std::lround(p->x())), int(std::lround(p->y())));
      }
      cv::polylines(picture, outline, true, {0, 0, 255}, 1, cv::LINE_AA);
    }
    for (size_t i = 0; i < s.highlights.size(); ++i) {
      const bool kept =
          k < result.highlight_residuals_px.size() && result.highlight_residuals_px[k][i] >= 0;
      const cv::Point2d q(s.highlights[i].pixel.x(), s.highlights[i].pixel.y());
      const cv::Scalar colour = kept ? cv::Scalar(0, 255, 255) : cv::Scalar(255, 0, 255);
      cv::line(picture, q - cv::Point2d(2, 0), q + cv::Point2d(2, 0), colour, 1, cv::LINE_AA);
      cv::line(picture, q - cv::Point2d(0, 2), q + cv::Point2d(0, 2), colour, 1, cv::LINE_AA);
    }
    std::string label = fmt::format("sphere {}: {} limb points, {} highlights", s.index,
                                    s.limb.size(), s.highlights.size());
    if (k < result.arm.spheres.size())
      label += fmt::format(", RMS {:.3f} px", result.arm.spheres[k].rms_px);
    cv::putText(picture, label, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 255, 255}, 1,
                cv::LINE_AA);
    TOILE_RETURN_IF_ERROR(
        WriteBgrPicture(directory / fmt::format("arm_sphere{:02d}.png", s.index), picture));
  }
  return Ok();
}

}  // namespace toile::calibration
