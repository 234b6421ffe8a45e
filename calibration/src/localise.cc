#include "toile/calibration/localise.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "projection.h"
#include "toile/core/log.h"
#include "toile/processing/raster.h"

namespace toile::calibration {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// The map's points on the projector's pixel grid: each quad of the camera grid whose corners are
// valid and close together (no occlusion edge) gives two triangles, rasterised in projector
// pixels with the points interpolated; where several cover a projector pixel the nearest to the
// projector wins (the one it lit).
Image<float> MapOnProjectorGrid(const processing::Map3D& map, const RigCalibration& c,
                                double max_step_mm) {
  const PinholeIntrinsics& k = *c.projector;
  const auto& pfc = *c.projector_from_camera;
  const int w = map.width(), h = map.height();
  Image<float> at(w, h, 5, kNaN);  // projector column, row, point x, y, z (camera frame)
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (!map.valid(x, y)) continue;
      const Eigen::Vector3d p(map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2));
      const auto q = k.Project((pfc * Point3<frame::Camera>(p)).xyz);
      if (!q) continue;
      float* o = at.view().pixel(x, y);
      o[0] = float(q->x());
      o[1] = float(q->y());
      for (int i = 0; i < 3; ++i) o[2 + i] = float(p(i));
    }
  const Eigen::Vector3d projector_centre = pfc.Inverse().translation();
  Image<float> grid(k.width, k.height, 3, kNaN);
  Image<float> depth(k.width, k.height, 1, std::numeric_limits<float>::infinity());
  const float step2 = float(max_step_mm * max_step_mm);
  auto close = [&](const float* a, const float* b) {
    const float dx = a[2] - b[2], dy = a[3] - b[3], dz = a[4] - b[4];
    return dx * dx + dy * dy + dz * dz <= step2;
  };
  auto raster = [&](const float* a, const float* b, const float* cc) {
    if (!close(a, b) || !close(b, cc) || !close(a, cc)) return;
    processing::ForEachGridPointInTriangle(
        a, b, cc, k.width, k.height, [&](int i, int j, float wa, float wb, float wc) {
          Eigen::Vector3f p;
          for (int m = 0; m < 3; ++m) p(m) = wa * a[2 + m] + wb * b[2 + m] + wc * cc[2 + m];
          const float dist = (p.cast<double>() - projector_centre).cast<float>().norm();
          if (dist >= depth(i, j)) return;
          depth(i, j) = dist;
          for (int m = 0; m < 3; ++m) grid(i, j, m) = p(m);
        });
  };
  for (int y = 0; y + 1 < h; ++y)
    for (int x = 0; x + 1 < w; ++x) {
      const float* p00 = at.view().pixel(x, y);
      const float* p10 = at.view().pixel(x + 1, y);
      const float* p01 = at.view().pixel(x, y + 1);
      const float* p11 = at.view().pixel(x + 1, y + 1);
      processing::ForEachQuadTriangle(p00, p10, p01, p11, std::isfinite(p00[2]),
                                      std::isfinite(p10[2]), std::isfinite(p01[2]),
                                      std::isfinite(p11[2]), raster);
    }
  return grid;
}

struct ViewResidual {
  std::array<double, 9> k;  // fx fy cx cy k1 k2 p1 p2 k3
  Eigen::Vector3d point;    // camera frame of the reference scan
  Eigen::Vector2d pixel;
  template <typename T>
  bool operator()(const T* view_from_camera, T* r) const {
    T q[3];
    TransformPoint(view_from_camera, point.data(), q);
    PixelResidual(k.data(), q, pixel, r);
    return true;
  }
};

}  // namespace

Status LocaliseOptions::Validate() const {
  return Check()
      .AtLeast("ransac_points", ransac_points, 10)
      .AtLeast("ransac_iterations", ransac_iterations, 10)
      .Positive("ransac_threshold_px", ransac_threshold_px)
      .Positive("huber_px", huber_px)
      .Positive("max_step_mm", max_step_mm)
      .AtLeast("min_inliers", min_inliers, 6)
      .Done();
}

Result<Localisation> Localise(const processing::Map3D& map,
                              const processing::ProjectorCoordinates& view,
                              const RigCalibration& calibration, const LocaliseOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_RETURN_IF_ERROR(calibration.Validate());
  if (!calibration.has_projector()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "localisation needs the projector's calibration (toile calibrate projector)");
  }
  if (view.width() != calibration.camera.width || view.height() != calibration.camera.height) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the view's frames are {}x{}, the calibrated camera {}x{}", view.width(),
                     view.height(), calibration.camera.width, calibration.camera.height);
  }
  auto log = Logger("calibration");
  const Image<float> grid = MapOnProjectorGrid(map, calibration, options.max_step_mm);
  // Each decoded view pixel -> the map point at its projector coordinates (bilinear, where the
  // four grid points around it are all there and close together).
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  const int gw = grid.width(), gh = grid.height();
  const double step2 = options.max_step_mm * options.max_step_mm;
  for (int y = 0; y < view.height(); ++y)
    for (int x = 0; x < view.width(); ++x) {
      if (!view.valid(x, y)) continue;
      const double c = view.column(x, y), r = view.row(x, y);
      const int i = int(std::floor(c)), j = int(std::floor(r));
      if (i < 0 || j < 0 || i + 1 >= gw || j + 1 >= gh) continue;
      Eigen::Vector3d corner[4];
      bool ok = true;
      for (int m = 0; m < 4 && ok; ++m) {
        const int gi = i + (m & 1), gj = j + (m >> 1);
        corner[m] = {grid(gi, gj, 0), grid(gi, gj, 1), grid(gi, gj, 2)};
        ok = corner[m].allFinite();
      }
      if (!ok) continue;
      for (int m = 1; m < 4 && ok; ++m) ok = (corner[m] - corner[0]).squaredNorm() <= step2;
      if (!ok) continue;
      const double fx = c - i, fy = r - j;
      points.emplace_back((1 - fy) * ((1 - fx) * corner[0] + fx * corner[1]) +
                          fy * ((1 - fx) * corner[2] + fx * corner[3]));
      pixels.emplace_back(x, y);
    }
  Localisation out;
  out.correspondences = points.size();
  if (int(points.size()) < options.min_inliers) {
    return MakeError(ErrorCode::kNotFound,
                     "only {} decoded pixels of the view match the map (at least {} needed): is "
                     "the camera looking at the scanned painting, lit by the codes, with the "
                     "projector where the geometry scan had it?",
                     points.size(), options.min_inliers);
  }
  // RANSAC PnP on a random subset.
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  {
    std::vector<size_t> order(points.size());
    std::iota(order.begin(), order.end(), size_t(0));
    std::mt19937_64 rng(1);
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(std::min(order.size(), size_t(options.ransac_points)));
    for (size_t i : order) {
      object.emplace_back(points[i].x(), points[i].y(), points[i].z());
      image.emplace_back(pixels[i].x(), pixels[i].y());
    }
  }
  const PinholeIntrinsics& k = calibration.camera;
  const cv::Mat K = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const auto d = k.distortion.AsArray();
  const cv::Mat D = (cv::Mat_<double>(1, 5) << d[0], d[1], d[2], d[3], d[4]);
  cv::Mat rvec, tvec, inliers;
  const bool found =
      cv::solvePnPRansac(object, image, K, D, rvec, tvec, false, options.ransac_iterations,
                         float(options.ransac_threshold_px), 0.999, inliers, cv::SOLVEPNP_EPNP);
  if (!found || inliers.rows < options.min_inliers) {
    return MakeError(
        ErrorCode::kNotFound,
        "no pose fits the view's correspondences ({} inliers of {}, at least {} needed)",
        inliers.rows, object.size(), options.min_inliers);
  }
  // The refinement on every correspondence, robustly.
  std::array<double, 6> pose = {rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2),
                                tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)};
  const std::array<double, 9> kk = {k.fx, k.fy, k.cx, k.cy, d[0], d[1], d[2], d[3], d[4]};
  ceres::Problem problem;
  for (size_t i = 0; i < points.size(); ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ViewResidual, 2, 6>(
                                 new ViewResidual{kk, points[i], pixels[i]}),
                             new ceres::HuberLoss(options.huber_px), pose.data());
  }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = 100;
  solver.num_threads = 2;
  solver.function_tolerance = 1e-14;
  solver.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  if (!summary.IsSolutionUsable()) {
    return MakeError(ErrorCode::kInvalidArgument, "the pose refinement failed: {}",
                     summary.message);
  }
  out.view_from_camera = Rigid3<frame::View, frame::Camera>::FromRodrigues(
      {pose[0], pose[1], pose[2]}, {pose[3], pose[4], pose[5]});
  double squares = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    double r[2];
    ViewResidual{kk, points[i], pixels[i]}(pose.data(), r);
    const double e2 = r[0] * r[0] + r[1] * r[1];
    if (e2 > options.ransac_threshold_px * options.ransac_threshold_px) continue;
    ++out.inliers;
    squares += e2;
  }
  out.rms_px = out.inliers ? std::sqrt(squares / double(out.inliers)) : 0;
  if (int(out.inliers) < options.min_inliers) {
    return MakeError(ErrorCode::kNotFound,
                     "the refined pose keeps {} inliers of {} (at least {} needed)", out.inliers,
                     points.size(), options.min_inliers);
  }
  log->info("localised: {} correspondences, {} inliers, RMS {:.3f} px", out.correspondences,
            out.inliers, out.rms_px);
  return out;
}

}  // namespace toile::calibration
