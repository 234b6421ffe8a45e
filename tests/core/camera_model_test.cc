#include "toile/core/camera_model.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <random>

#include "strong_lens.h"

namespace toile {
namespace {

using testing::StrongDistortion;  // strong barrel and tangential terms, as on a short lens

cv::Mat CvK(const PinholeIntrinsics& k) {
  return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
}
cv::Mat CvD(const PinholeIntrinsics& k) {
  auto d = k.distortion.AsArray();
  return (cv::Mat_<double>(1, 5) << d[0], d[1], d[2], d[3], d[4]);
}

TEST(CameraModel, ProjectMatchesOpenCvProjectPoints) {
  const PinholeIntrinsics k = StrongDistortion();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-0.45, 0.45), z(200, 900);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < 20000; ++i) {
    const double depth = z(rng);
    points.emplace_back(xy(rng) * depth, xy(rng) * depth * 0.75, depth);
  }
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(k), CvD(k), expected);
  double worst = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    auto px = k.Project({points[i].x, points[i].y, points[i].z});
    ASSERT_TRUE(px.has_value());
    worst = std::max(worst, (*px - Eigen::Vector2d(expected[i].x, expected[i].y)).norm());
  }
  EXPECT_LT(worst, 1e-9) << "largest difference from cv::projectPoints, px";
  std::printf("largest difference from cv::projectPoints: %.3g px over %zu points\n", worst,
              points.size());
}

TEST(CameraModel, UndistortMatchesOpenCvUndistortPoints) {
  const PinholeIntrinsics k = StrongDistortion();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, k.width - 1), v(0, k.height - 1);
  std::vector<cv::Point2d> pixels;
  for (int i = 0; i < 20000; ++i) pixels.emplace_back(u(rng), v(rng));
  // OpenCV's iteration, run until converged rather than its default 5 steps, so that both
  // sides compute the exact inverse of the same model.
  std::vector<cv::Point2d> expected;
  cv::undistortPoints(
      pixels, expected, CvK(k), CvD(k), cv::noArray(), CvK(k),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 2000, 1e-13));
  double worst = 0;
  for (size_t i = 0; i < pixels.size(); ++i) {
    auto n = k.PixelToNormalized({pixels[i].x, pixels[i].y});
    ASSERT_TRUE(n.has_value()) << pixels[i];
    // Compare in pixels of the undistorted image (OpenCV's P = K).
    const Eigen::Vector2d ours(k.fx * n->x() + k.cx, k.fy * n->y() + k.cy);
    worst = std::max(worst, (ours - Eigen::Vector2d(expected[i].x, expected[i].y)).norm());
  }
  EXPECT_LT(worst, 1e-9) << "largest difference from cv::undistortPoints, px";
  std::printf("largest difference from cv::undistortPoints: %.3g px over %zu points\n", worst,
              pixels.size());
}

TEST(CameraModel, RayThroughPixelProjectsBackToThePixel) {
  const PinholeCamera<frame::Camera> camera(StrongDistortion());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 2047), v(0, 1535);
  double worst = 0;
  for (int i = 0; i < 5000; ++i) {
    const Eigen::Vector2d pixel(u(rng), v(rng));
    auto ray = camera.RayThroughPixel(pixel);
    ASSERT_TRUE(ray.has_value());
    EXPECT_NEAR(ray->direction.norm(), 1.0, 1e-15);
    auto back = camera.Project(ray->At(537.0));
    ASSERT_TRUE(back.has_value());
    worst = std::max(worst, (*back - pixel).norm());
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(CameraModel, BehindTheCameraDoesNotProject) {
  const PinholeIntrinsics k = StrongDistortion();
  EXPECT_FALSE(k.Project({0, 0, -1}).has_value());
  EXPECT_FALSE(k.Project({1, 1, 0}).has_value());
}

TEST(CameraModel, ValidateNamesTheField) {
  PinholeIntrinsics k = StrongDistortion();
  k.fy = -1;
  auto status = k.Validate();
  ASSERT_FALSE(status);
  EXPECT_EQ(status.error().key(), "fy");
  EXPECT_NE(status.error().message().find("must be > 0"), std::string::npos);
}

}  // namespace
}  // namespace toile
