// The light arm's calibration, its second half: each sphere's centre from its limb, then the
// arm (pivot, reach, joint offsets and scales) refined on every highlight's mirror ray and every
// limb point (arm_detection.cc finds them).
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>

#include "statistics.h"
#include "toile/calibration/arm.h"
#include "toile/core/log.h"

namespace toile::calibration {
namespace {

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
      rays[size_t(h.lamp)].emplace_back(point, reflected.normalized());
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
    for (const auto& d : directions) along.emplace_back(cluster + reach * d);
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

}  // namespace toile::calibration
