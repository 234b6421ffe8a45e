#include "toile/calibration/arm.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "figure.h"
#include "statistics.h"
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
    s.limb.push_back(c + *limb * Eigen::Vector2d(std::cos(a), std::sin(a)));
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

Eigen::Vector3d RayOf(const PinholeIntrinsics& camera, const Eigen::Vector2d& pixel) {
  const auto n = camera.PixelToNormalized(pixel);
  if (!n) return Eigen::Vector3d::Zero();
  return Eigen::Vector3d(n->x(), n->y(), 1).normalized();
}

// The angle between a limb ray and the cone of rays tangent to the sphere, in pixels.
struct LimbResidual {
  Eigen::Vector3d ray;
  double radius_mm, focal_px;
  template <typename T>
  bool operator()(const T* center, T* residual) const {
    const Eigen::Matrix<T, 3, 1> c(center[0], center[1], center[2]);
    const Eigen::Matrix<T, 3, 1> u = ray.cast<T>();
    using std::asin;
    using std::atan2;
    const T angle = atan2(u.cross(c).norm(), u.dot(c));
    residual[0] = T(focal_px) * (angle - asin(T(radius_mm) / c.norm()));
    return true;
  }
};

// Where a camera ray meets the sphere and the direction it leaves it, mirrored.
template <typename T>
void MirrorRay(const Eigen::Matrix<T, 3, 1>& u, const Eigen::Matrix<T, 3, 1>& c, double radius,
               Eigen::Matrix<T, 3, 1>& point, Eigen::Matrix<T, 3, 1>& reflected) {
  const T b = u.dot(c);
  T disc = b * b - (c.squaredNorm() - T(radius * radius));
  if (disc < T(1e-9)) disc = T(1e-9);  // a ray past the limb: its grazing point
  using std::sqrt;
  point = (b - sqrt(disc)) * u;
  const Eigen::Matrix<T, 3, 1> n = (point - c) / T(radius);
  reflected = u - T(2) * u.dot(n) * n;
}

// The mirror ray of a highlight against the direction to the model's lamp, scaled to the
// highlight's displacement in pixels (a direction change e moves a convex mirror's highlight by
// about e R / 2 on the sphere).
struct HighlightResidual {
  Eigen::Vector3d ray;
  double radius_mm, scale_px;
  ArmCommand command;
  template <typename T>
  bool operator()(const T* center, const T* rotation, const T* translation, const T* axes,
                  T* residual) const {
    const Eigen::Matrix<T, 3, 1> c(center[0], center[1], center[2]);
    Eigen::Matrix<T, 3, 1> point, reflected;
    MirrorRay<T>(ray.cast<T>(), c, radius_mm, point, reflected);
    const Eigen::Matrix<T, 3, 1> in_arm = LampInArm<T>(axes[0], T(0), axes[1], axes[2], axes[3],
                                                       command.azimuth_deg, command.elevation_deg);
    Eigen::Matrix<T, 3, 1> lamp;
    ceres::AngleAxisRotatePoint(rotation, in_arm.data(), lamp.data());
    lamp += Eigen::Matrix<T, 3, 1>(translation[0], translation[1], translation[2]);
    const Eigen::Matrix<T, 3, 1> to_lamp = (lamp - point).normalized();
    for (int k = 0; k < 3; ++k) residual[k] = T(scale_px) * (reflected[k] - to_lamp[k]);
    return true;
  }
};

// The point nearest to lines (origin, unit direction) in the least-squares sense.
std::optional<Eigen::Vector3d> NearestPoint(
    const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& lines) {
  if (lines.size() < 2) return std::nullopt;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& [o, d] : lines) {
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += p;
    b += p * o;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A);
  if (svd.singularValues()(2) < 1e-6 * svd.singularValues()(0)) return std::nullopt;
  return A.ldlt().solve(b);
}

// The capture holds enough sphere positions, and its plan enough lamp positions over the
// hemisphere, for the arm's model.
Status CheckCoverage(const ArmCapture& capture, const ArmCalibrationOptions& options) {
  const int lamps = int(capture.plan.size());
  if (int(capture.spheres.size()) < options.min_sphere_positions) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the arm capture has {} sphere position(s); the lamp's distance needs {} at "
                     "least: capture again with the sphere moved between them",
                     capture.spheres.size(), options.min_sphere_positions);
  }
  if (lamps < options.min_lamp_positions) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the arm plan has {} lamp positions, fewer than {}: capture a denser plan",
                     lamps, options.min_lamp_positions);
  }
  double el_lo = 1e9, el_hi = -1e9;
  std::vector<double> az;
  for (const auto& p : capture.plan) {
    el_lo = std::min(el_lo, p.elevation_deg);
    el_hi = std::max(el_hi, p.elevation_deg);
    if (p.elevation_deg < 85) az.push_back(std::fmod(p.azimuth_deg + 720.0, 360.0));
  }
  std::sort(az.begin(), az.end());
  double gap = az.empty() ? 360 : 360 - az.back() + az.front();
  for (size_t i = 1; i < az.size(); ++i) gap = std::max(gap, az[i] - az[i - 1]);
  if (el_hi - el_lo < options.min_elevation_span_deg || 360 - gap < options.min_azimuth_span_deg) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the arm plan spans {:.0f} degrees of elevation and {:.0f} of azimuth; the "
                     "model needs {:.0f} and {:.0f}: capture a plan over the hemisphere",
                     el_hi - el_lo, 360 - gap, options.min_elevation_span_deg,
                     options.min_azimuth_span_deg);
  }
  return Ok();
}

// Each sphere's centre from its limb alone, and the rays of the limb points kept.
struct SphereCentres {
  std::vector<Eigen::Vector3d> centres;
  std::vector<std::vector<Eigen::Vector3d>> limb_used;
};
Result<SphereCentres> FitSphereCentres(const ArmCapture& capture, const PinholeIntrinsics& camera,
                                       const ArmCalibrationOptions& options) {
  const double R = capture.sphere_radius_mm;
  SphereCentres out;
  for (const auto& s : capture.spheres) {
    const int wanted = int(std::ceil(options.min_limb_fraction * options.limb_rays));
    if (int(s.limb.size()) < wanted) {
      return MakeError(ErrorCode::kNotFound,
                       "sphere position {}: its limb was found on {} of {} profiles (at least {} "
                       "needed): light the background around the sphere, keep its shadow and dark "
                       "paint away from it, and capture again",
                       s.index, s.limb.size(), options.limb_rays, wanted);
    }
    if (int(s.highlights.size()) < options.min_lamp_positions) {
      return MakeError(ErrorCode::kNotFound,
                       "sphere position {}: the lamp's highlight was found at {} of {} lamp "
                       "positions (at least {} needed; first: {}): the sphere is in shadow or out "
                       "of the lamp's reach; place it where the whole plan lights it and capture "
                       "again",
                       s.index, s.highlights.size(), capture.plan.size(),
                       options.min_lamp_positions,
                       s.missing.empty() ? std::string("-") : s.missing.front());
    }
    const double angular_radius = s.disc_radius_px / camera.fx;
    Eigen::Vector3d c = RayOf(camera, s.disc_center_px) * (R / std::sin(angular_radius));
    // Limb points off the fitted cone (a shadow's edge, paint) are left out, then it is fitted
    // again.
    std::vector<Eigen::Vector3d> limb_rays;
    for (const auto& p : s.limb) limb_rays.push_back(RayOf(camera, p));
    for (int pass = 0; pass < 2; ++pass) {
      ceres::Problem problem;
      for (const auto& ray : limb_rays) {
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LimbResidual, 1, 3>(
                                     new LimbResidual{ray, R, camera.fx}),
                                 new ceres::HuberLoss(0.5), c.data());
      }
      ceres::Solver::Options so;
      so.max_num_iterations = 100;
      ceres::Solver::Summary summary;
      ceres::Solve(so, &problem, &summary);
      std::erase_if(limb_rays, [&](const Eigen::Vector3d& ray) {
        double r;
        LimbResidual{ray, R, camera.fx}(c.data(), &r);
        return std::abs(r) > options.max_limb_residual_px;
      });
    }
    out.limb_used.push_back(std::move(limb_rays));
    out.centres.push_back(c);
    Logger("calibration")
        ->debug(
            "sphere position {}: disc ({:.2f}, {:.2f}) px, radius {:.3f} px; centre ({:.3f}, "
            "{:.3f}, {:.3f}) mm from {} limb points",
            s.index, s.disc_center_px.x(), s.disc_center_px.y(), s.disc_radius_px, c.x(), c.y(),
            c.z(), out.limb_used.back().size());
  }
  // The sphere must have moved: positions closer than its diameter see the lamps from one place.
  double spread = 0;
  for (size_t a = 0; a < out.centres.size(); ++a)
    for (size_t b = a + 1; b < out.centres.size(); ++b)
      spread = std::max(spread, (out.centres[a] - out.centres[b]).norm());
  if (spread < options.min_sphere_spread_radii * R) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the sphere's positions lie within {:.1f} mm of each other (at least {:.1f} "
                     "needed): the lamps' distances cannot be told; move the sphere by its "
                     "diameter or more between positions and capture again",
                     spread, options.min_sphere_spread_radii * R);
  }
  return out;
}

// What the arm's refinement moves: the spheres' centres and the arm.
struct ArmState {
  std::vector<Eigen::Vector3d> centers;
  Eigen::Vector3d aa, translation;
  double axes[4];  // reach, elevation offset, azimuth and elevation scale
};

// A physical arm reaches outwards and turns its joints the way it is commanded: a minimum with a
// negative reach or scale fits the highlights by mirroring the arm, and is no arm.
bool Physical(const ArmState& st) { return st.axes[0] > 0 && st.axes[2] > 0 && st.axes[3] > 0; }

// The starting points of the refinement: the lamps triangulated from the mirror rays, and lamps
// along the mean mirror directions at reaches from 15 cm to 2.5 m (small spheres close together
// triangulate poorly), each the arm as a similarity onto the plan's unit directions.
Result<std::vector<ArmState>> StartingStates(const ArmCapture& capture,
                                             const PinholeIntrinsics& camera,
                                             const std::vector<Eigen::Vector3d>& centres,
                                             const ArmCalibrationOptions& options,
                                             int& triangulated) {
  const double R = capture.sphere_radius_mm;
  std::vector<std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>> rays(capture.plan.size());
  for (size_t k = 0; k < capture.spheres.size(); ++k) {
    for (const auto& h : capture.spheres[k].highlights) {
      Eigen::Vector3d point, reflected;
      MirrorRay<double>(RayOf(camera, h.pixel), centres[k], R, point, reflected);
      rays[size_t(h.lamp)].push_back({point, reflected.normalized()});
    }
  }
  std::vector<Eigen::Vector3d> model_points, lamp_points, directions;
  Eigen::Vector3d cluster = Eigen::Vector3d::Zero();
  for (const auto& c : centres) cluster += c / double(centres.size());
  for (size_t l = 0; l < capture.plan.size(); ++l) {
    auto p = NearestPoint(rays[l]);
    if (!p) continue;
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (const auto& ray : rays[l]) d += ray.second;
    model_points.push_back(LampInArm<double>(1.0, 0.0, 0.0, 1.0, 1.0, capture.plan[l].azimuth_deg,
                                             capture.plan[l].elevation_deg));
    lamp_points.push_back(*p);
    directions.push_back(d.normalized());
  }
  triangulated = int(lamp_points.size());
  if (int(lamp_points.size()) < options.min_lamp_positions) {
    return MakeError(ErrorCode::kNotFound,
                     "only {} lamp positions showed their highlight on two sphere positions (at "
                     "least {} needed): move the sphere so that each position sees the whole plan",
                     lamp_points.size(), options.min_lamp_positions);
  }
  auto start_from = [&](const std::vector<Eigen::Vector3d>& points) {
    Eigen::Matrix3Xd src(3, model_points.size()), dst(3, points.size());
    for (size_t i = 0; i < model_points.size(); ++i) {
      src.col(Eigen::Index(i)) = model_points[i];
      dst.col(Eigen::Index(i)) = points[i];
    }
    const Eigen::Matrix4d similarity = Eigen::umeyama(src, dst, true);
    ArmState st;
    st.centers = centres;
    const double reach = similarity.topLeftCorner<3, 3>().col(0).norm();
    const Eigen::AngleAxisd a(Eigen::Matrix3d(similarity.topLeftCorner<3, 3>() / reach));
    st.aa = a.axis() * a.angle();
    st.translation = similarity.topRightCorner<3, 1>();
    st.axes[0] = reach;
    st.axes[1] = 0;
    st.axes[2] = st.axes[3] = 1;
    return st;
  };
  std::vector<ArmState> starts{start_from(lamp_points)};
  for (double reach : {150.0, 250.0, 400.0, 650.0, 1000.0, 1600.0, 2500.0}) {
    std::vector<Eigen::Vector3d> along;
    for (const auto& d : directions) along.push_back(cluster + reach * d);
    starts.push_back(start_from(along));
  }
  return starts;
}

// The refinement of everything on the highlights used and every limb point kept.
class ArmRefinement {
 public:
  struct Used {
    size_t sphere;
    size_t highlight;
  };

  ArmRefinement(const ArmCapture& capture, const PinholeIntrinsics& camera,
                const SphereCentres& limbs)
      : capture_(capture), camera_(camera), limbs_(limbs) {
    const double R = capture.sphere_radius_mm;
    highlight_rays_.resize(capture.spheres.size());
    for (size_t k = 0; k < capture.spheres.size(); ++k) {
      for (size_t i = 0; i < capture.spheres[k].highlights.size(); ++i) {
        highlight_rays_[k].push_back(RayOf(camera, capture.spheres[k].highlights[i].pixel));
        used_.push_back({k, i});
      }
      scale_.push_back(camera.fx * R / (2 * limbs.centres[k].norm()));
    }
  }

  const std::vector<Used>& used() const { return used_; }
  // Keeps the used highlights within `limit` px of `st`'s model; how many it left out.
  int Keep(const ArmState& st, double limit) {
    std::vector<Used> kept;
    for (const Used& u : used_)
      if (Residual(st, u) <= limit) kept.push_back(u);
    const int rejected = int(used_.size() - kept.size());
    used_ = std::move(kept);
    return rejected;
  }
  double Residual(const ArmState& st, const Used& u) const {
    double r[3];
    Term(u)(st.centers[u.sphere].data(), st.aa.data(), st.translation.data(), st.axes, r);
    return std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  }
  // Refines `st` in place; its final cost.
  Result<double> Refine(ArmState& st) const {
    const double R = capture_.sphere_radius_mm;
    ceres::Problem problem;
    for (const auto& u : used_) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<HighlightResidual, 3, 3, 3, 3, 4>(
                                   new HighlightResidual(Term(u))),
                               new ceres::HuberLoss(1.0), st.centers[u.sphere].data(), st.aa.data(),
                               st.translation.data(), st.axes);
    }
    for (size_t k = 0; k < capture_.spheres.size(); ++k)
      for (const auto& ray : limbs_.limb_used[k])
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LimbResidual, 1, 3>(
                                     new LimbResidual{ray, R, camera_.fx}),
                                 new ceres::HuberLoss(0.5), st.centers[k].data());
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_SCHUR;
    so.max_num_iterations = 200;
    so.function_tolerance = 1e-12;
    so.parameter_tolerance = 1e-12;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    Logger("calibration")->debug("arm refinement: {}", summary.BriefReport());
    if (!summary.IsSolutionUsable())
      return MakeError(ErrorCode::kInternal, "the arm refinement failed: {}", summary.message);
    return summary.final_cost;
  }

 private:
  HighlightResidual Term(const Used& u) const {
    const auto& h = capture_.spheres[u.sphere].highlights[u.highlight];
    return HighlightResidual{highlight_rays_[u.sphere][u.highlight], capture_.sphere_radius_mm,
                             scale_[u.sphere], capture_.plan[size_t(h.lamp)]};
  }

  const ArmCapture& capture_;
  const PinholeIntrinsics& camera_;
  const SphereCentres& limbs_;
  std::vector<std::vector<Eigen::Vector3d>> highlight_rays_;
  std::vector<double> scale_;
  std::vector<Used> used_;
};

// The calibration of the refined state, with each highlight's and each sphere's residuals;
// refused where a sphere's highlights disagree with the others' or fit beyond the limit.
Result<ArmResult> ArmResultOf(const ArmState& best, const ArmRefinement& refinement,
                              const ArmCapture& capture, const PinholeIntrinsics& camera,
                              const SphereCentres& limbs, int rejected,
                              const ArmCalibrationOptions& options) {
  const double R = capture.sphere_radius_mm;
  ArmResult result;
  ArmCalibration& arm = result.arm;
  arm.camera_from_arm = Rigid3<frame::Camera, frame::Arm>::FromRodrigues(best.aa, best.translation);
  arm.axes.radius_mm = best.axes[0];
  arm.axes.lamp_offset_mm = 0;
  arm.axes.azimuth_offset_deg = 0;
  arm.axes.elevation_offset_deg = best.axes[1];
  arm.axes.azimuth_scale = best.axes[2];
  arm.axes.elevation_scale = best.axes[3];
  arm.sphere_radius_mm = R;
  arm.lamp_positions = int(capture.plan.size());
  arm.highlights_rejected = rejected;
  result.highlight_residuals_px.resize(capture.spheres.size());
  for (size_t k = 0; k < capture.spheres.size(); ++k)
    result.highlight_residuals_px[k].assign(capture.spheres[k].highlights.size(), -1);
  double sum = 0;
  std::vector<double> sphere_sum(capture.spheres.size(), 0);
  std::vector<int> sphere_n(capture.spheres.size(), 0);
  for (const auto& u : refinement.used()) {
    const double r = refinement.Residual(best, u);
    result.highlight_residuals_px[u.sphere][u.highlight] = r;
    sum += r * r;
    sphere_sum[u.sphere] += r * r;
    ++sphere_n[u.sphere];
  }
  arm.rms_px = std::sqrt(sum / double(std::max<size_t>(1, refinement.used().size())));
  for (size_t k = 0; k < capture.spheres.size(); ++k) {
    ArmSphereFit fit;
    fit.center_mm = best.centers[k];
    fit.highlights = sphere_n[k];
    fit.rms_px = std::sqrt(sphere_sum[k] / std::max(1, sphere_n[k]));
    double limb = 0;
    for (const auto& ray : limbs.limb_used[k]) {
      double r;
      LimbResidual{ray, R, camera.fx}(best.centers[k].data(), &r);
      limb += r * r;
    }
    fit.silhouette_rms_px =
        std::sqrt(limb / double(std::max<size_t>(1, limbs.limb_used[k].size())));
    arm.spheres.push_back(fit);
  }
  for (size_t k = 0; k < arm.spheres.size(); ++k) {
    const ArmSphereFit& fit = arm.spheres[k];
    const int found = int(capture.spheres[k].highlights.size());
    if (2 * fit.highlights < found) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "sphere position {}: {} of its {} highlights disagree with the other "
                       "positions': the sphere moved during its capture; capture it again",
                       capture.spheres[k].index, found - fit.highlights, found);
    }
    if (fit.rms_px > options.max_rms_px || fit.silhouette_rms_px > options.max_rms_px) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "sphere position {}: its highlights fit the arm model to {:.2f} px RMS and "
                       "its limb to {:.2f} px (limit {:.2f}): the sphere moved during its capture, "
                       "or the arm did not reach the plan's positions; capture it again",
                       capture.spheres[k].index, fit.rms_px, fit.silhouette_rms_px,
                       options.max_rms_px);
    }
  }
  return result;
}

}  // namespace

Status ArmCalibrationOptions::Validate() const {
  return Check()
      .AtLeast("limb_rays", limb_rays, 16)
      .InRange("min_limb_contrast", min_limb_contrast, 0.0, 1.0)
      .InRange("min_limb_fraction", min_limb_fraction, 0.05, 1.0)
      .Positive("max_limb_residual_px", max_limb_residual_px)
      .InRange("highlight_window_px", highlight_window_px, 1, 20)
      .Positive("min_highlight_snr", min_highlight_snr)
      .InRange("saturation_fraction", saturation_fraction, 0.5, 1.0)
      .AtLeast("min_sphere_positions", min_sphere_positions, 2)
      .Positive("min_sphere_spread_radii", min_sphere_spread_radii)
      .AtLeast("min_lamp_positions", min_lamp_positions, 6)
      .InRange("min_elevation_span_deg", min_elevation_span_deg, 0.0, 90.0)
      .InRange("min_azimuth_span_deg", min_azimuth_span_deg, 0.0, 360.0)
      .Positive("max_highlight_residual_px", max_highlight_residual_px)
      .Positive("max_rms_px", max_rms_px)
      .Done();
}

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

Result<ArmResult> CalibrateArm(const ArmCapture& capture, const PinholeIntrinsics& camera,
                               const ArmCalibrationOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  auto log = Logger("calibration");
  TOILE_RETURN_IF_ERROR(CheckCoverage(capture, options));
  TOILE_ASSIGN_OR_RETURN(const SphereCentres limbs, FitSphereCentres(capture, camera, options));
  int triangulated = 0;
  TOILE_ASSIGN_OR_RETURN(std::vector<ArmState> starts,
                         StartingStates(capture, camera, limbs.centres, options, triangulated));
  ArmRefinement refinement(capture, camera, limbs);
  ArmState best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (ArmState& st : starts) {
    TOILE_ASSIGN_OR_RETURN(const double cost, refinement.Refine(st));
    if (cost < best_cost && Physical(st)) {
      best_cost = cost;
      best = st;
    }
  }
  if (!std::isfinite(best_cost))
    return MakeError(ErrorCode::kInvalidArgument,
                     "the arm model fits the highlights only with a negative reach or joint "
                     "scale from each of its {} starting points: the plan's lamp positions are "
                     "not the arm's, or too few of them were seen; capture it again",
                     starts.size());
  log->info("arm: reach {:.1f} mm from {} starting points ({} lamps triangulated)", best.axes[0],
            starts.size(), triangulated);
  // Outliers out, then once more.
  std::vector<double> all;
  for (const auto& u : refinement.used()) all.push_back(refinement.Residual(best, u));
  const int rejected =
      refinement.Keep(best, std::max(options.max_highlight_residual_px, 4 * Median(all)));
  TOILE_RETURN_IF_ERROR(refinement.Refine(best));
  if (!Physical(best))
    return MakeError(ErrorCode::kInvalidArgument,
                     "the arm model, refitted without its {} outlying highlights, has a negative "
                     "reach or joint scale (reach {:.1f} mm, scales {:.4f} / {:.4f}): capture it "
                     "again",
                     rejected, best.axes[0], best.axes[2], best.axes[3]);
  TOILE_ASSIGN_OR_RETURN(ArmResult result,
                         ArmResultOf(best, refinement, capture, camera, limbs, rejected, options));
  const ArmCalibration& arm = result.arm;
  log->info(
      "arm: {} highlights at {:.3f} px RMS ({} rejected), reach {:.2f} mm, elevation offset "
      "{:.3f} deg, scales {:.5f} / {:.5f}",
      refinement.used().size(), arm.rms_px, rejected, arm.axes.radius_mm,
      arm.axes.elevation_offset_deg, arm.axes.azimuth_scale, arm.axes.elevation_scale);
  return result;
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
