#include "device_fit.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>

#include "statistics.h"

namespace toile::calibration {

// The intrinsics' entries a distortion model holds at 0.
std::vector<int> FixedTerms(const DistortionModel& model) {
  std::vector<int> fixed;
  if (model.radial_terms < 1) fixed.push_back(4);
  if (model.radial_terms < 2) fixed.push_back(5);
  if (!model.tangential) fixed.insert(fixed.end(), {6, 7});
  if (model.radial_terms < 3) fixed.push_back(8);
  return fixed;
}

int OpenCvFlags(const DistortionModel& model) {
  int flags = 0;
  if (model.radial_terms < 1) flags |= cv::CALIB_FIX_K1;
  if (model.radial_terms < 2) flags |= cv::CALIB_FIX_K2;
  if (model.radial_terms < 3) flags |= cv::CALIB_FIX_K3;
  if (!model.tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  return flags;
}

std::array<double, 6> PoseFromCv(const cv::Mat& rvec, const cv::Mat& tvec) {
  return {rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2),
          tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)};
}

Correspondences Match(const BoardObservation& observation, const BoardSpec& board) {
  Correspondences c;
  for (size_t i = 0; i < observation.size(); ++i) {
    const Eigen::Vector3d x = board.Corner(observation.ids[i]);
    c.points.emplace_back(float(x.x()), float(x.y()), float(x.z()));
    c.pixels.emplace_back(float(observation.pixels[i].x()), float(observation.pixels[i].y()));
    c.ids.push_back(observation.ids[i]);
  }
  return c;
}

Result<DeviceFit> FitDevice(const std::vector<Correspondences>& views, int width, int height,
                            const DistortionModel& model, const CalibrationOptions& options,
                            std::string_view device) {
  DeviceFit fit;
  for (size_t i = 0; i < views.size(); ++i) fit.used.push_back(i);
  for (int round = 0; round < 4; ++round) {
    if (int(fit.used.size()) < options.min_views) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{} calibration: {} usable board poses, at least {} needed: capture more "
                       "poses of the board, tilted differently, filling the {}'s field",
                       device, fit.used.size(), options.min_views, device);
    }
    std::vector<std::vector<cv::Point3f>> object;
    std::vector<std::vector<cv::Point2f>> image;
    for (size_t i : fit.used) {
      object.push_back(views[i].points);
      image.push_back(views[i].pixels);
    }
    cv::Mat k, d;
    std::vector<cv::Mat> rvecs, tvecs;
    try {
      fit.rms = cv::calibrateCamera(
          object, image, cv::Size(width, height), k, d, rvecs, tvecs, OpenCvFlags(model),
          cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-12));
    } catch (const cv::Exception& e) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{} calibration failed ({}): the board poses are degenerate — tilt the "
                       "board about both axes and vary its position",
                       device, e.err);
    }
    PinholeIntrinsics intrinsics;
    intrinsics.width = width;
    intrinsics.height = height;
    intrinsics.fx = k.at<double>(0, 0);
    intrinsics.fy = k.at<double>(1, 1);
    intrinsics.cx = k.at<double>(0, 2);
    intrinsics.cy = k.at<double>(1, 2);
    intrinsics.distortion =
        BrownConrady::FromArray({d.at<double>(0), d.at<double>(1), d.at<double>(2), d.at<double>(3),
                                 d.total() > 4 ? d.at<double>(4) : 0.0});
    fit.intrinsics = intrinsics;
    fit.poses.clear();
    fit.view_rms.clear();
    for (size_t j = 0; j < fit.used.size(); ++j) {
      std::vector<cv::Point2f> projected;
      cv::projectPoints(object[j], rvecs[j], tvecs[j], k, d, projected);
      double sum = 0;
      for (size_t m = 0; m < projected.size(); ++m) {
        const cv::Point2f e = projected[m] - image[j][m];
        sum += e.x * e.x + e.y * e.y;
      }
      fit.view_rms.push_back(std::sqrt(sum / double(projected.size())));
      fit.poses.push_back(PoseFromCv(rvecs[j], tvecs[j]));
    }
    // Poses that all face the device alike leave the focal length and the principal point
    // undetermined, whatever the residuals say.
    std::vector<Eigen::Vector3d> normals;  // the board planes' normals, device frame
    normals.reserve(fit.poses.size());
    for (const auto& pose : fit.poses)
      normals.push_back(PoseToRigid<frame::Camera, frame::Board>(pose).rotation() *
                        Eigen::Vector3d::UnitZ());
    double spread = 0;
    for (size_t a = 0; a < normals.size(); ++a)
      for (size_t b = a + 1; b < normals.size(); ++b)
        spread = std::max(spread, std::acos(std::clamp(normals[a].dot(normals[b]), -1.0, 1.0)));
    if (spread < options.min_tilt_spread_deg * std::numbers::pi / 180) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{} calibration: a degenerate set of board poses (their planes are within "
                       "{:.1f} degrees of each other, at least {} needed): capture the board "
                       "again tilted by 20 to 40 degrees about both axes",
                       device, spread * 180 / std::numbers::pi, options.min_tilt_spread_deg);
    }
    const double limit = std::max(options.max_view_rms_px, 3 * Median(fit.view_rms));
    std::vector<size_t> keep;
    for (size_t j = 0; j < fit.used.size(); ++j) {
      if (fit.view_rms[j] > limit) {
        fit.rejected.emplace_back(
            fit.used[j], fmt::format("{} reprojection RMS {:.3f} px (limit {:.3f})", device,
                                     fit.view_rms[j], limit));
      } else {
        keep.push_back(fit.used[j]);
      }
    }
    if (keep.size() == fit.used.size()) return fit;
    fit.used = std::move(keep);
  }
  return fit;
}

Rigid3<frame::Projector, frame::Camera> MeanProjectorFromCamera(
    const std::vector<Rigid3<frame::Camera, frame::Board>>& camera_from_board,
    const std::vector<Rigid3<frame::Projector, frame::Board>>& projector_from_board) {
  std::vector<Rigid3<frame::Projector, frame::Camera>> each;
  for (size_t i = 0; i < camera_from_board.size(); ++i)
    each.push_back(projector_from_board[i] * camera_from_board[i].Inverse());
  return MeanPose(each);
}

}  // namespace toile::calibration
