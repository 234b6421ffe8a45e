#include "toile/calibration/calibrate.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <map>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "device_fit.h"
#include "figure.h"
#include "lens_models.h"
#include "projection.h"
#include "statistics.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/processing/structured_light/scan_decode.h"

namespace toile::calibration {
namespace {

constexpr int kIntrinsics = 9;  // fx fy cx cy k1 k2 p1 p2 k3

std::array<double, kIntrinsics> Pack(const PinholeIntrinsics& k) {
  const auto d = k.distortion.AsArray();
  return {k.fx, k.fy, k.cx, k.cy, d[0], d[1], d[2], d[3], d[4]};
}

PinholeIntrinsics Unpack(const std::array<double, kIntrinsics>& p, int width, int height) {
  PinholeIntrinsics k;
  k.width = width;
  k.height = height;
  k.fx = p[0];
  k.fy = p[1];
  k.cx = p[2];
  k.cy = p[3];
  k.distortion = BrownConrady::FromArray({p[4], p[5], p[6], p[7], p[8]});
  return k;
}

struct CameraResidual {
  Eigen::Vector3d point;  // board frame
  Eigen::Vector2d observed;
  template <typename T>
  bool operator()(const T* k, const T* camera_from_board, T* r) const {
    T c[3];
    TransformPoint(camera_from_board, point.data(), c);
    PixelResidual(k, c, observed, r);
    return true;
  }
};

// The projector sees the board through projector_from_camera * camera_from_board.
struct ProjectorResidual {
  Eigen::Vector3d point;  // board frame
  Eigen::Vector2d observed;
  template <typename T>
  bool operator()(const T* k, const T* camera_from_board, const T* projector_from_camera,
                  T* r) const {
    T c[3], p[3];
    TransformPoint(camera_from_board, point.data(), c);
    TransformPoint(projector_from_camera, c, p);
    PixelResidual(k, p, observed, r);
    return true;
  }
};

// A decoded pixel on the board: a board point (free, 2 parameters) that the camera sees at the
// pixel and the projector at the decoded coordinates.
struct DenseResidual {
  Eigen::Vector2d pixel, decoded;
  template <typename T>
  bool operator()(const T* camera_k, const T* camera_from_board, const T* projector_k,
                  const T* projector_from_camera, const T* point, T* r) const {
    const T board[3] = {point[0], point[1], T(0)};
    T c[3], p[3];
    TransformPoint(camera_from_board, board, c);
    TransformPoint(projector_from_camera, c, p);
    PixelResidual(camera_k, c, pixel, r);
    PixelResidual(projector_k, p, decoded, r + 2);
    return true;
  }
};

// A decoded board pixel's column and how far it lies from where the calibration puts it.
struct ColumnSample {
  double decoded, error;
};

// Where the projector sees the board point on the camera ray through `pixel`.
std::optional<double> PredictedColumn(const RigCalibration& c,
                                      const Rigid3<frame::Camera, frame::Board>& camera_from_board,
                                      const Eigen::Vector2d& pixel) {
  const auto ray = c.camera.PixelToNormalized(pixel);
  if (!ray) return std::nullopt;
  const Eigen::Vector3d d(ray->x(), ray->y(), 1);
  const Eigen::Vector3d n = camera_from_board.rotation() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d& t = camera_from_board.translation();
  const Point3<frame::Camera> on_board(d * (n.dot(t) / n.dot(d)));
  const auto q = c.projector->Project((*c.projector_from_camera * on_board).xyz);
  if (!q) return std::nullopt;
  return q->x();
}

// The ripple's harmonics (RigCalibration::projector_column_ripple_px) by least squares over
// the samples within 0.25 px (the rest: decoding outliers).
std::vector<double> FitColumnRipple(const std::vector<ColumnSample>& samples, int harmonics) {
  if (harmonics <= 0) return {};
  const int n = 2 * harmonics;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  size_t used = 0;
  for (const ColumnSample& s : samples) {
    if (std::abs(s.error) > 0.25) continue;
    const double f = s.decoded - std::floor(s.decoded);
    Eigen::VectorXd row(n);
    for (int h = 0; h < harmonics; ++h) {
      row[2 * h] = std::sin(2 * std::numbers::pi * (h + 1) * f);
      row[2 * h + 1] = std::cos(2 * std::numbers::pi * (h + 1) * f);
    }
    a += row * row.transpose();
    b += row * s.error;
    ++used;
  }
  if (used < 50 * size_t(n)) return {};
  const Eigen::VectorXd x = a.ldlt().solve(b);
  Logger("calibration")
      ->info("projector column ripple over {} decoded board pixels: first harmonic {:.4f} px", used,
             std::hypot(x[0], x[1]));
  return std::vector<double>(x.data(), x.data() + n);
}

double Rms(const std::vector<double>& squares) {
  double s = 0;
  for (double v : squares) s += v;
  return squares.empty() ? -1 : std::sqrt(s / double(squares.size()));
}

// The joint refinement's unknowns: both intrinsics, projector_from_camera, each board pose.
struct JointState {
  std::array<double, kIntrinsics> camera_k, projector_k;
  std::array<double, 6> projector_from_camera;
  std::vector<std::array<double, 6>> board_poses;  // camera_from_board per refined view
};

// One board pose in the refinement: its corners in both devices, its decoded structured light.
struct RefinedView {
  const Correspondences* camera;
  const Correspondences* projector;
  const processing::ProjectorCoordinates* decoded;
};

// A decoded board pixel of the refinement: a free point on the board.
struct DensePoint {
  size_t view;  // into the refined views
  Eigen::Vector2d pixel, decoded;
  std::array<double, 2> board;
};

struct JointFit {
  JointState state;
  std::vector<DensePoint> dense;
  ceres::Solver::Summary summary;
};

// A subsample of every decoded board pixel inside the corners' hull, `per_view` a pose, each
// started where the camera ray meets the board: the projector is seen all over the board, not
// only at its corners, which pins its principal point down.
std::vector<DensePoint> SampleDensePoints(const std::vector<RefinedView>& views,
                                          const JointState& start, int per_view) {
  std::vector<DensePoint> dense;
  if (per_view <= 0) return dense;
  const PinholeIntrinsics k0 = Unpack(start.camera_k, 0, 0);
  for (size_t u = 0; u < views.size(); ++u) {
    const auto& d = *views[u].decoded;
    std::vector<cv::Point2f> hull;
    cv::convexHull(views[u].camera->pixels, hull);
    const cv::Rect box = cv::boundingRect(hull);
    const double area = cv::contourArea(hull);
    const int step = std::max(1, int(std::sqrt(area / per_view)));
    const auto pose = PoseToRigid<frame::Camera, frame::Board>(start.board_poses[u]);
    const Eigen::Vector3d n = pose.rotation() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d& t = pose.translation();
    for (int y = std::max(0, box.y); y < std::min(d.height(), box.y + box.height); y += step)
      for (int x = std::max(0, box.x); x < std::min(d.width(), box.x + box.width); x += step) {
        if (!d.valid(x, y) ||
            cv::pointPolygonTest(hull, cv::Point2f(float(x), float(y)), true) < step)
          continue;
        const auto ray = k0.PixelToNormalized({double(x), double(y)});
        if (!ray) continue;
        const Eigen::Vector3d dir(ray->x(), ray->y(), 1);
        const Eigen::Vector3d on_board =
            pose.Inverse().rotation() * (dir * (n.dot(t) / n.dot(dir)) - t);
        dense.push_back({u,
                         {double(x), double(y)},
                         {d.column(x, y), d.row(x, y)},
                         {on_board.x(), on_board.y()}});
      }
  }
  return dense;
}

// The joint refinement (Ceres, sparse Schur) from `start`, the terms the models leave out held
// at 0: the corners in both devices and `dense_per_view` decoded board pixels a pose.
Result<JointFit> RefineJointly(const std::vector<RefinedView>& views, JointState start,
                               const LensModels& models, int dense_per_view) {
  JointFit fit{std::move(start), {}, {}};
  JointState& x = fit.state;
  const auto fixed_camera = FixedTerms(models.camera),
             fixed_projector = FixedTerms(models.projector);
  for (int i : fixed_camera) x.camera_k[size_t(i)] = 0;  // a start may hold a term left out
  for (int i : fixed_projector) x.projector_k[size_t(i)] = 0;
  fit.dense = SampleDensePoints(views, x, dense_per_view);
  ceres::Problem problem;
  for (size_t u = 0; u < views.size(); ++u) {
    const Correspondences& camera = *views[u].camera;
    const Correspondences& projector = *views[u].projector;
    for (size_t m = 0; m < camera.points.size(); ++m) {
      const Eigen::Vector3d p(camera.points[m].x, camera.points[m].y, camera.points[m].z);
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CameraResidual, 2, kIntrinsics, 6>(
                                   new CameraResidual{p, {camera.pixels[m].x, camera.pixels[m].y}}),
                               nullptr, x.camera_k.data(), x.board_poses[u].data());
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<ProjectorResidual, 2, kIntrinsics, 6, 6>(
              new ProjectorResidual{p, {projector.pixels[m].x, projector.pixels[m].y}}),
          nullptr, x.projector_k.data(), x.board_poses[u].data(), x.projector_from_camera.data());
    }
  }
  for (auto& q : fit.dense) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<DenseResidual, 4, kIntrinsics, 6, kIntrinsics, 6, 2>(
            new DenseResidual{q.pixel, q.decoded}),
        new ceres::HuberLoss(0.2), x.camera_k.data(), x.board_poses[q.view].data(),
        x.projector_k.data(), x.projector_from_camera.data(), q.board.data());
  }
  for (const auto& [k, fixed] :
       {std::pair{x.camera_k.data(), fixed_camera}, {x.projector_k.data(), fixed_projector}})
    if (!fixed.empty()) problem.SetManifold(k, new ceres::SubsetManifold(kIntrinsics, fixed));
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::SPARSE_SCHUR;
  solver.max_num_iterations = 200;
  solver.function_tolerance = 1e-14;
  solver.parameter_tolerance = 1e-14;
  solver.num_threads = 2;
  ceres::Solve(solver, &problem, &fit.summary);
  if (!fit.summary.IsSolutionUsable())
    return MakeError(ErrorCode::kInvalidArgument,
                     "the joint camera-projector refinement failed: {}", fit.summary.message);
  return fit;
}

// The refinement again with each fold of poses left out (those of LensModelSelection), at
// most 1500 decoded pixels a pose: the spread the jackknife reads.
Result<std::vector<FoldRig>> RefineEachFold(const std::vector<RefinedView>& views,
                                            const JointState& start, const LensModels& models,
                                            const CalibrationOptions& options) {
  const size_t folds = size_t(std::min<int>(options.lens_models.folds, int(views.size())));
  std::vector<FoldRig> out;
  for (size_t f = 0; f < folds; ++f) {
    std::vector<RefinedView> kept;
    JointState from = start;
    from.board_poses.clear();
    for (size_t u = 0; u < views.size(); ++u) {
      if (u % folds == f) continue;
      kept.push_back(views[u]);
      from.board_poses.push_back(start.board_poses[u]);
    }
    TOILE_ASSIGN_OR_RETURN(JointFit fit,
                           RefineJointly(kept, std::move(from), models,
                                         std::min(options.dense_points_per_view, 1500)));
    out.push_back({Unpack(fit.state.camera_k, 0, 0), Unpack(fit.state.projector_k, 0, 0),
                   PoseToRigid<frame::Projector, frame::Camera>(fit.state.projector_from_camera)});
  }
  return out;
}

}  // namespace

Status CalibrationOptions::Validate() const {
  return Check()
      .Nested("detection", detection.Validate())
      .Nested("camera_distortion", camera_distortion.Validate())
      .Nested("projector_distortion", projector_distortion.Validate())
      .Nested("lens_models", lens_models.Validate())
      .AtLeast("min_views", min_views, 3)
      .InRange("min_tilt_spread_deg", min_tilt_spread_deg, 0.0, 90.0)
      .Positive("max_view_rms_px", max_view_rms_px)
      .InRange("homography_window_px", homography_window_px, 3, 100)
      .AtLeast("min_homography_points", min_homography_points, 8)
      .Positive("max_homography_residual_px", max_homography_residual_px)
      .InRange("dense_points_per_view", dense_points_per_view, 0, 1000000)
      .InRange("column_ripple_harmonics", column_ripple_harmonics, 0, 8)
      .Done();
}

Result<CalibrationCapture> ReadCalibrationCapture(const Recording& rec, bool decode,
                                                  const processing::DecodeOptions& decode_options,
                                                  const std::function<void(int, int)>& progress) {
  const std::string where = fmt::format("recording '{}'", rec.directory.string());
  const DescriptorDoc* stream = rec.FindStream("calibration");
  if (!stream) {
    return MakeError(
        ErrorCode::kNotFound,
        "{}: no 'calibration' stream: record a calibration scan (toile sim scan --plan "
        "calibration, or the daemon's calibration plan)",
        where);
  }
  CalibrationCapture capture;
  if (!stream->configuration.contains("board")) {
    return MakeError(ErrorCode::kCorrupt, "{}: the calibration stream does not describe its board",
                     where);
  }
  TOILE_ASSIGN_OR_RETURN(ConfigNode board_node,
                         ConfigNode::FromJson(stream->configuration["board"], where + ", board"));
  TOILE_ASSIGN_OR_RETURN(capture.board, ReadConfig<BoardSpec>(board_node));
  if (!stream->configuration.contains("patterns")) {
    return MakeError(ErrorCode::kCorrupt,
                     "{}: the calibration stream does not describe its patterns", where);
  }
  TOILE_ASSIGN_OR_RETURN(
      processing::PatternDescriptor patterns,
      processing::PatternDescriptor::FromJson(stream->configuration["patterns"]));
  capture.projector_width = patterns.options.width;
  capture.projector_height = patterns.options.height;
  const int white = patterns.Find(processing::PatternKind::kWhite);
  if (white < 0)
    return MakeError(ErrorCode::kCorrupt, "{}: the calibration patterns have no white frame",
                     where);
  // pose -> exposure_us -> the white frame's event
  std::map<int, std::map<double, const EventDoc*>> whites;
  for (const auto& e : rec.events) {
    if (e.stream != "calibration") continue;
    if (!e.data.contains("pose_index") || !e.data["pose_index"].is_number_integer()) {
      return MakeError(ErrorCode::kCorrupt, "{}: event {} (step '{}') lacks its pose_index", where,
                       e.seq_num, e.step_id);
    }
    if (e.data.value("pattern_index", -1) == white)
      whites[e.data["pose_index"]][e.data.value("exposure_us", 0.0)] = &e;
  }
  if (whites.empty())
    return MakeError(ErrorCode::kNotFound, "{}: the calibration stream holds no white frame",
                     where);
  for (const auto& [pose, by_exposure] : whites) {
    BoardView view;
    view.pose = pose;
    // The longest exposure whose brightest pixels stay below 95 % of full scale.
    for (auto it = by_exposure.rbegin(); it != by_exposure.rend(); ++it) {
      TOILE_ASSIGN_OR_RETURN(AnyImage image, rec.LoadFrame(*it->second));
      const int bits =
          it->second->data.value("bit_depth", DepthOf(image) == PixelDepth::kU8 ? 8 : 16);
      const double full = double((1 << bits) - 1);
      const double top = std::visit(
          [](const auto& im) {
            std::vector<float> v(im.values().begin(), im.values().end());
            if (v.empty()) return 0.0;
            std::nth_element(v.begin(), v.begin() + v.size() * 999 / 1000, v.end());
            return double(v[v.size() * 999 / 1000]);
          },
          image);
      view.white = std::move(image);
      if (top < 0.95 * full) break;
    }
    if (capture.camera_width == 0) {
      capture.camera_width = WidthOf(view.white);
      capture.camera_height = HeightOf(view.white);
    } else if (WidthOf(view.white) != capture.camera_width ||
               HeightOf(view.white) != capture.camera_height) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{}: pose {}'s frames are {}x{}, the others {}x{}", where, pose,
                       WidthOf(view.white), HeightOf(view.white), capture.camera_width,
                       capture.camera_height);
    }
    if (decode) {
      auto decoded = processing::DecodeStructuredLightStream(
          rec, "calibration",
          [pose](const EventDoc& e) { return e.data.value("pose_index", -1) == pose; },
          decode_options);
      if (!decoded)
        return std::unexpected(decoded.error().WithContext(fmt::format("board pose {}", pose)));
      view.decoded = std::move(decoded->merged);
    }
    capture.views.push_back(std::move(view));
    if (progress) progress(int(capture.views.size()), int(whites.size()));
  }
  return capture;
}

BoardObservation ProjectorCorners(const BoardObservation& camera,
                                  const processing::ProjectorCoordinates& decoded,
                                  const CalibrationOptions& options) {
  BoardObservation out;
  const int r = options.homography_window_px, w = decoded.width(), h = decoded.height();
  for (size_t i = 0; i < camera.size(); ++i) {
    const Eigen::Vector2d c = camera.pixels[i];
    std::vector<cv::Point2d> from, to;
    const int x0 = std::max(0, int(std::floor(c.x())) - r),
              x1 = std::min(w - 1, int(std::ceil(c.x())) + r);
    const int y0 = std::max(0, int(std::floor(c.y())) - r),
              y1 = std::min(h - 1, int(std::ceil(c.y())) + r);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        if (decoded.valid(x, y)) {
          from.emplace_back(x - c.x(), y - c.y());  // about the corner, for conditioning
          to.emplace_back(decoded.column(x, y), decoded.row(x, y));
        }
    if (int(from.size()) < options.min_homography_points) continue;
    cv::Mat inliers;
    cv::Mat H = cv::findHomography(from, to, cv::RANSAC, options.max_homography_residual_px,
                                   inliers, 2000, 0.999);
    if (H.empty() || cv::countNonZero(inliers) < options.min_homography_points) continue;
    // The corner is the window's origin: H applied to (0, 0).
    const double z = H.at<double>(2, 2);
    if (std::abs(z) < 1e-12) continue;
    out.ids.push_back(camera.ids[i]);
    out.pixels.emplace_back(H.at<double>(0, 2) / z, H.at<double>(1, 2) / z);
  }
  return out;
}

Result<CalibrationResult> CalibrateCamera(const CalibrationCapture& capture,
                                          const CalibrationOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  auto log = Logger("calibration");
  std::vector<Correspondences> views;
  std::vector<size_t> view_of;  // correspondences index -> capture view
  RigCalibration calibration;
  calibration.source = "toile calibrate";
  calibration.views.resize(capture.views.size());
  CalibrationResult result;
  result.camera_corners.resize(capture.views.size());
  for (size_t i = 0; i < capture.views.size(); ++i) {
    CalibrationView& record = calibration.views[i];
    record.pose = capture.views[i].pose;
    auto found = DetectBoard(capture.views[i].white, capture.board, options.detection);
    if (!found) {
      record.rejected = found.error().message();
      log->warn("board pose {}: {}", record.pose, record.rejected);
      continue;
    }
    record.corners = int(found->size());
    views.push_back(Match(*found, capture.board));
    view_of.push_back(i);
    result.camera_corners[i] = std::move(*found);
  }
  TOILE_ASSIGN_OR_RETURN(DeviceFit fit,
                         FitDevice(views, capture.camera_width, capture.camera_height,
                                   options.camera_distortion, options, "camera"));
  result.camera_from_board.resize(capture.views.size());
  for (const auto& [j, why] : fit.rejected) calibration.views[view_of[j]].rejected = why;
  for (size_t u = 0; u < fit.used.size(); ++u) {
    const size_t i = view_of[fit.used[u]];
    calibration.views[i].camera_rms_px = fit.view_rms[u];
    result.camera_from_board[i] = PoseToRigid<frame::Camera, frame::Board>(fit.poses[u]);
  }
  calibration.camera = fit.intrinsics;
  calibration.camera_rms_px = fit.rms;
  log->info("camera: fx {:.2f} fy {:.2f} cx {:.2f} cy {:.2f}, RMS {:.4f} px over {} views",
            fit.intrinsics.fx, fit.intrinsics.fy, fit.intrinsics.cx, fit.intrinsics.cy, fit.rms,
            fit.used.size());
  result.calibration = std::move(calibration);
  return result;
}

Result<CalibrationResult> CalibrateCameraAndProjector(const CalibrationCapture& capture,
                                                      const CalibrationOptions& options) {
  TOILE_ASSIGN_OR_RETURN(CalibrationResult result, CalibrateCamera(capture, options));
  auto log = Logger("calibration");
  RigCalibration& calibration = result.calibration;
  // The corners of every view the camera fit kept, in both devices.
  struct Joint {
    size_t view;
    Correspondences camera, projector;
  };
  std::vector<Joint> joint;
  for (size_t i = 0; i < capture.views.size(); ++i) {
    if (!result.camera_from_board[i]) continue;
    if (!capture.views[i].decoded) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "board pose {} has no structured light: the projector calibration needs "
                       "the board under the codes in every pose",
                       capture.views[i].pose);
    }
    const auto& found = result.camera_corners[i];
    if (!found) continue;
    const BoardObservation in_projector =
        ProjectorCorners(*found, *capture.views[i].decoded, options);
    calibration.views[i].projector_corners = int(in_projector.size());
    if (int(in_projector.size()) < options.detection.min_corners) {
      calibration.views[i].rejected = fmt::format(
          "{} of its corners located in projector pixels (at least {}): is the board lit by the "
          "projector, and the decoding valid on it?",
          in_projector.size(), options.detection.min_corners);
      result.camera_from_board[i].reset();
      continue;
    }
    // The camera corners of the same ids.
    BoardObservation camera_same;
    for (size_t m = 0, n = 0; m < found->size() && n < in_projector.size(); ++m) {
      if (found->ids[m] != in_projector.ids[n]) continue;
      camera_same.ids.push_back(found->ids[m]);
      camera_same.pixels.push_back(found->pixels[m]);
      ++n;
    }
    joint.push_back({i, Match(camera_same, capture.board), Match(in_projector, capture.board)});
  }
  std::vector<Correspondences> projector_views;
  std::vector<JointView> joint_views;
  for (const auto& j : joint) {
    projector_views.push_back(j.projector);
    joint_views.push_back({j.camera, j.projector});
  }
  const LensModels models =
      ChooseLensModels(joint_views, capture.camera_width, capture.camera_height,
                       capture.projector_width, capture.projector_height, options);
  calibration.held_out = models.held_out;
  TOILE_ASSIGN_OR_RETURN(
      DeviceFit projector_fit,
      FitDevice(projector_views, capture.projector_width, capture.projector_height,
                models.projector, options, "projector"));
  for (const auto& [j, why] : projector_fit.rejected) {
    calibration.views[joint[j].view].rejected = why;
    result.camera_from_board[joint[j].view].reset();
  }
  std::vector<size_t> used;  // into joint
  std::vector<Rigid3<frame::Camera, frame::Board>> camera_poses;
  std::vector<Rigid3<frame::Projector, frame::Board>> projector_poses;
  for (size_t u = 0; u < projector_fit.used.size(); ++u) {
    const size_t j = projector_fit.used[u];
    projector_poses.push_back(PoseToRigid<frame::Projector, frame::Board>(projector_fit.poses[u]));
    camera_poses.push_back(*result.camera_from_board[joint[j].view]);
    used.push_back(j);
  }
  // The joint refinement, from each device's fit.
  JointState start{Pack(calibration.camera),
                   Pack(projector_fit.intrinsics),
                   RigidToPose(MeanProjectorFromCamera(camera_poses, projector_poses)),
                   {}};
  std::vector<RefinedView> refined;
  for (size_t j : used) {
    start.board_poses.push_back(RigidToPose(*result.camera_from_board[joint[j].view]));
    refined.push_back(
        {&joint[j].camera, &joint[j].projector, &*capture.views[joint[j].view].decoded});
  }
  TOILE_ASSIGN_OR_RETURN(JointFit fit,
                         RefineJointly(refined, start, models, options.dense_points_per_view));
  const auto& [camera_k, projector_k, projector_from_camera, board_poses] = fit.state;
  const std::vector<DensePoint>& dense = fit.dense;
  if (calibration.held_out) {
    if (auto folds = RefineEachFold(refined, start, models, options)) {
      SetJackknife(*calibration.held_out, *folds);
      WarnWhereUndetermined(*calibration.held_out, options.lens_models);
    } else {
      log->warn("the calibration has no held-out figures: with a fold left out, {}",
                folds.error().message());
      calibration.held_out.reset();
    }
  }
  // Residuals per view and device.
  calibration.camera = Unpack(camera_k, capture.camera_width, capture.camera_height);
  calibration.projector = Unpack(projector_k, capture.projector_width, capture.projector_height);
  calibration.projector_from_camera =
      PoseToRigid<frame::Projector, frame::Camera>(projector_from_camera);
  std::vector<double> all_camera, all_projector;
  for (size_t u = 0; u < used.size(); ++u) {
    const Joint& j = joint[used[u]];
    std::vector<double> cam, proj;
    for (size_t m = 0; m < j.camera.points.size(); ++m) {
      const Eigen::Vector3d x(j.camera.points[m].x, j.camera.points[m].y, j.camera.points[m].z);
      double r[2];
      CameraResidual{x, {j.camera.pixels[m].x, j.camera.pixels[m].y}}(camera_k.data(),
                                                                      board_poses[u].data(), r);
      cam.push_back(r[0] * r[0] + r[1] * r[1]);
      ProjectorResidual{x, {j.projector.pixels[m].x, j.projector.pixels[m].y}}(
          projector_k.data(), board_poses[u].data(), projector_from_camera.data(), r);
      proj.push_back(r[0] * r[0] + r[1] * r[1]);
    }
    CalibrationView& record = calibration.views[j.view];
    record.camera_rms_px = Rms(cam);
    record.projector_rms_px = Rms(proj);
    all_camera.insert(all_camera.end(), cam.begin(), cam.end());
    all_projector.insert(all_projector.end(), proj.begin(), proj.end());
    result.camera_from_board[j.view] = PoseToRigid<frame::Camera, frame::Board>(board_poses[u]);
  }
  calibration.camera_rms_px = Rms(all_camera);
  calibration.projector_rms_px = Rms(all_projector);
  std::vector<ColumnSample> columns;
  for (const DensePoint& q : dense) {
    const auto pose = PoseToRigid<frame::Camera, frame::Board>(board_poses[q.view]);
    if (auto predicted = PredictedColumn(calibration, pose, q.pixel))
      columns.push_back({q.decoded.x(), q.decoded.x() - *predicted});
  }
  calibration.projector_column_ripple_px =
      FitColumnRipple(columns, options.column_ripple_harmonics);
  log->info(
      "camera and projector: RMS {:.4f} / {:.4f} px over {} views and {} decoded board points "
      "({} Ceres iterations, {:.1f} s); projector fx {:.2f} fy {:.2f}",
      calibration.camera_rms_px, calibration.projector_rms_px, used.size(), dense.size(),
      fit.summary.iterations.size(), fit.summary.total_time_in_seconds, calibration.projector->fx,
      calibration.projector->fy);
  return result;
}

Status WriteCalibrationFigures(const std::filesystem::path& directory,
                               const CalibrationCapture& capture, const CalibrationResult& result) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  const RigCalibration& c = result.calibration;
  for (size_t i = 0; i < capture.views.size(); ++i) {
    const BoardView& view = capture.views[i];
    cv::Mat grey = std::visit(
        [](const auto& im) {
          cv::Mat m;
          auto mean = MeanOfChannels(im.view());
          cv::normalize(ToMat(mean), m, 0, 255, cv::NORM_MINMAX, CV_8U);
          return m;
        },
        view.white);
    cv::Mat picture;
    cv::cvtColor(grey, picture, cv::COLOR_GRAY2BGR);
    if (const auto& found = result.camera_corners[i]) {
      for (const auto& p : found->pixels)
        cv::circle(picture, cv::Point2d(p.x(), p.y()), 4, {0, 200, 0}, 1, cv::LINE_AA);
    }
    if (i < result.camera_from_board.size() && result.camera_from_board[i]) {
      const PinholeCamera<frame::Camera> camera(c.camera);
      for (int id = 0; id < capture.board.CornerCount(); ++id) {
        const auto p = camera.Project(*result.camera_from_board[i] *
                                      Point3<frame::Board>(capture.board.Corner(id)));
        if (!p) continue;
        const cv::Point2d q(p->x(), p->y());
        cv::line(picture, q - cv::Point2d(3, 3), q + cv::Point2d(3, 3), {0, 0, 255}, 1,
                 cv::LINE_AA);
        cv::line(picture, q - cv::Point2d(3, -3), q + cv::Point2d(3, -3), {0, 0, 255}, 1,
                 cv::LINE_AA);
      }
    }
    std::string label = fmt::format("pose {}", view.pose);
    if (i < c.views.size()) {
      const CalibrationView& v = c.views[i];
      label += v.rejected.empty()
                   ? fmt::format(": {} corners, RMS {:.3f} px", v.corners, v.camera_rms_px)
                   : ": rejected, " + v.rejected;
    }
    cv::putText(picture, label, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 255, 255}, 1,
                cv::LINE_AA);
    TOILE_RETURN_IF_ERROR(
        WriteBgrPicture(directory / fmt::format("corners_pose{:02d}.png", view.pose), picture));
  }
  return Ok();
}

}  // namespace toile::calibration
