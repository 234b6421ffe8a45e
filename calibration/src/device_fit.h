// One device fitted alone (OpenCV) over board views, and the pose arithmetic the calibration's
// stages share.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "toile/calibration/board.h"
#include "toile/calibration/calibrate.h"
#include "toile/core/camera_model.h"
#include "toile/core/geometry.h"

namespace toile::calibration {

// The intrinsics' entries a distortion model holds at 0.
std::vector<int> FixedTerms(const DistortionModel& model);

// The same as cv::calibrateCamera flags.
int OpenCvFlags(const DistortionModel& model);

std::array<double, 6> PoseFromCv(const cv::Mat& rvec, const cv::Mat& tvec);

// A pose as the refinement holds it: angle-axis (3), translation (3).
template <typename To, typename From>
Rigid3<To, From> PoseToRigid(const std::array<double, 6>& p) {
  return Rigid3<To, From>::FromRodrigues({p[0], p[1], p[2]}, {p[3], p[4], p[5]});
}

template <typename To, typename From>
std::array<double, 6> RigidToPose(const Rigid3<To, From>& pose) {
  const Eigen::Vector3d r = pose.rodrigues(), t = pose.translation();
  return {r.x(), r.y(), r.z(), t.x(), t.y(), t.z()};
}

// One device's view of the board: corner points and pixels, for OpenCV.
struct Correspondences {
  std::vector<cv::Point3f> points;
  std::vector<cv::Point2f> pixels;
  std::vector<int> ids;
};

Correspondences Match(const BoardObservation& observation, const BoardSpec& board);

// OpenCV's fit of one device over views, with the per-view RMS; views that fit worse than
// max_view_rms_px and 3 x the median are dropped and the fit repeated.
struct DeviceFit {
  PinholeIntrinsics intrinsics;
  std::vector<std::array<double, 6>> poses;  // per used view: device_from_board
  std::vector<double> view_rms;              // per view of `used`
  std::vector<size_t> used;                  // indices into the input views
  std::vector<std::pair<size_t, std::string>> rejected;
  double rms = 0;
};

Result<DeviceFit> FitDevice(const std::vector<Correspondences>& views, int width, int height,
                            const DistortionModel& model, const CalibrationOptions& options,
                            std::string_view device);

// The mean of poses whose rotations are close (their quaternions averaged).
template <typename To, typename From>
Rigid3<To, From> MeanPose(const std::vector<Rigid3<To, From>>& poses) {
  Eigen::Vector4d q_sum = Eigen::Vector4d::Zero();
  Eigen::Vector3d t_sum = Eigen::Vector3d::Zero();
  for (const auto& pose : poses) {
    Eigen::Vector4d q = pose.rotation().coeffs();
    if (q_sum.dot(q) < 0) q = -q;
    q_sum += q;
    t_sum += pose.translation();
  }
  const Eigen::Quaterniond q_mean(Eigen::Vector4d(q_sum.normalized()));
  return Rigid3<To, From>(q_mean.toRotationMatrix(),
                          t_sum / double(std::max<size_t>(1, poses.size())));
}

// projector_from_camera as the mean over views of projector_from_board * board_from_camera (their
// rotations are close): the refinement's start.
Rigid3<frame::Projector, frame::Camera> MeanProjectorFromCamera(
    const std::vector<Rigid3<frame::Camera, frame::Board>>& camera_from_board,
    const std::vector<Rigid3<frame::Projector, frame::Board>>& projector_from_board);

}  // namespace toile::calibration
