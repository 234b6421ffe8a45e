// CompareCalibrations and CompareDepths: each difference they report, on calibrations made
// different by known amounts.
#include "toile/calibration/compare.h"

#include <gtest/gtest.h>

#include <limits>
#include <numbers>

namespace toile::calibration {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

RigCalibration Reference() {
  RigCalibration c;
  c.camera = {1280, 1024, 4450, 4450, 639.5, 511.5, {-0.05, 0.02, 0, 0, 0}};
  c.projector = PinholeIntrinsics{1280, 800, 2600, 2600, 639.5, 399.5, {}};
  c.projector_from_camera = Rigid3<frame::Projector, frame::Camera>::FromRodrigues(
      Eigen::Vector3d(0, 0.356, 0), Eigen::Vector3d(-163.9, 0, 18.3));
  ArmCalibration arm;
  arm.camera_from_arm = Rigid3<frame::Camera, frame::Arm>::FromRodrigues(
      Eigen::Vector3d(std::numbers::pi, 0, 0), Eigen::Vector3d(0, 0, 470));
  c.arm = arm;
  RadiometricCalibration r;
  r.full_scale_dn = 255;
  r.dark_level_dn = 4;
  r.lamp_scale = {0.01, 0.01, 0.01};
  r.lamp_intensity = 1;
  c.radiometry = r;
  return c;
}

TEST(CompareCalibrations, IdenticalCalibrationsDifferByNothing) {
  const RigCalibration c = Reference();
  auto d = CompareCalibrations(c, c, {{0, 45}, {90, 20}});
  ASSERT_TRUE(d) << d.error().message();
  EXPECT_NEAR(d->camera.fx_percent, 0, 1e-12);
  EXPECT_NEAR(d->camera.max_ray_px, 0, 1e-6);
  ASSERT_TRUE(d->projector_translation_mm && d->arm && d->radiometry);
  EXPECT_NEAR(*d->projector_translation_mm, 0, 1e-12);
  EXPECT_NEAR(d->arm->direction_max_deg, 0, 1e-9);
  EXPECT_NEAR(d->radiometry->lamp_scale_percent[1], 0, 1e-12);
}

TEST(CompareCalibrations, EachPartsErrorIsReportedInItsOwnUnits) {
  const RigCalibration reference = Reference();
  RigCalibration measured = Reference();
  measured.camera.fx *= 1.001;  // 0.1 %
  measured.camera.cx += 0.5;
  measured.projector_from_camera = Rigid3<frame::Projector, frame::Camera>::FromRodrigues(
      Eigen::Vector3d(0, 0.356 + 0.01 * kDeg, 0), Eigen::Vector3d(-163.9, 0.3, 18.3 - 0.4));
  // The arm turned 0.5 degree about its vertical axis: every lamp 0.5 degree round the pivot at
  // the elevation of the horizon, less higher up.
  measured.arm->axes.azimuth_offset_deg = 0.5;
  measured.radiometry->lamp_scale = {0.0102, 0.0099, 0.01};
  measured.radiometry->gamma = 1.01;
  auto d = CompareCalibrations(measured, reference, {{0, 0}, {90, 0}, {45, 60}});
  ASSERT_TRUE(d) << d.error().message();
  EXPECT_NEAR(d->camera.fx_percent, 0.1, 1e-9);
  EXPECT_NEAR(d->camera.cx_px, 0.5, 1e-12);
  // At the image's edge 0.1 % of fx moves a ray by 0.1 % of 640 px, and cx by half a pixel.
  EXPECT_GT(d->camera.max_ray_px, 0.5 + 0.5);
  EXPECT_LT(d->camera.max_ray_px, 0.5 + 0.8);
  EXPECT_NEAR(*d->projector_translation_mm, 0.5, 1e-9);
  EXPECT_NEAR(*d->projector_rotation_deg, 0.01, 1e-6);
  EXPECT_NEAR(d->arm->direction_max_deg, 0.5, 1e-6);
  const double at60 = std::acos(std::pow(std::cos(60 * kDeg), 2) * std::cos(0.5 * kDeg) +
                                std::pow(std::sin(60 * kDeg), 2)) /
                      kDeg;
  EXPECT_NEAR(d->arm->direction_rms_deg, std::sqrt((2 * 0.25 + at60 * at60) / 3), 1e-6);
  EXPECT_NEAR(d->radiometry->lamp_scale_percent[0], 2, 1e-9);
  EXPECT_NEAR(d->radiometry->lamp_scale_percent[1], -1, 1e-9);
  EXPECT_NEAR(d->radiometry->gamma, 0.01, 1e-12);
}

TEST(CompareCalibrations, DevicesOfOtherSizesAreRefusedAndMissingPartsLeftOut) {
  const RigCalibration reference = Reference();
  RigCalibration other = Reference();
  other.camera.width = 640;
  auto refused = CompareCalibrations(other, reference, {});
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message().find("camera"), std::string::npos)
      << refused.error().message();
  RigCalibration camera_only;
  camera_only.camera = reference.camera;
  auto d = CompareCalibrations(camera_only, reference, {{0, 45}});
  ASSERT_TRUE(d) << d.error().message();
  EXPECT_FALSE(d->projector || d->arm || d->radiometry);
}

// A plane 470 mm in front of the reference's camera, tilted 10 degrees, on every pixel's ray.
Image<float> PlaneOnTheRays(const PinholeIntrinsics& camera) {
  Image<float> xyz(camera.width, camera.height, 3);
  const Eigen::Vector3d normal(0, std::sin(10 * kDeg), std::cos(10 * kDeg));
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const auto n = camera.PixelToNormalized({double(x), double(y)});
      const Eigen::Vector3d ray(n->x(), n->y(), 1);
      const Eigen::Vector3d p = ray * (470 * normal.z() / normal.dot(ray));
      for (int c = 0; c < 3; ++c) xyz(x, y, c) = float(p[c]);
    }
  return xyz;
}

TEST(CompareDepths, ABaselineTooLongScalesTheSceneAboutTheCamera) {
  const RigCalibration reference = Reference();
  const Image<float> plane = PlaneOnTheRays(reference.camera);
  auto same = CompareDepths(reference, reference, plane);
  ASSERT_TRUE(same) << same.error().message();
  EXPECT_GT(same->points, 1000000u);  // the projector sees most of the plane
  EXPECT_LT(same->max_um, 0.1);       // float points, exactly triangulated again
  EXPECT_LT(same->rigid_rms_um, 0.1);
  EXPECT_NEAR(same->scale_ppm, 0, 0.5);
  // The same rays, the projector 0.1 % farther: every point 0.1 % farther from the camera.
  RigCalibration longer = Reference();
  longer.projector_from_camera =
      Rigid3<frame::Projector, frame::Camera>(longer.projector_from_camera->rotation(),
                                              1.001 * longer.projector_from_camera->translation());
  longer.projector_column_ripple_px = {0.05, 0};  // the decoding's: not the geometry's
  auto d = CompareDepths(longer, reference, plane);
  ASSERT_TRUE(d) << d.error().message();
  EXPECT_NEAR(d->scale_ppm, 1000, 1);
  EXPECT_GT(d->signed_median_um, 470);  // 0.1 % of each point's distance, 470 mm and more
  EXPECT_LT(d->signed_median_um, 480);
  EXPECT_NEAR(d->median_um, d->signed_median_um, 0.1);
  // A rigid move takes the shift along the axis away, not the field's 0.1 % growth.
  EXPECT_GT(d->rigid_rms_um, 10);
  EXPECT_LT(d->rigid_rms_um, 100);
}

TEST(CompareDepths, WithoutAProjectorOrTheCamerasPointsItIsRefused) {
  const RigCalibration reference = Reference();
  RigCalibration camera_only;
  camera_only.camera = reference.camera;
  const Image<float> plane = PlaneOnTheRays(reference.camera);
  auto no_projector = CompareDepths(camera_only, reference, plane);
  ASSERT_FALSE(no_projector);
  EXPECT_NE(no_projector.error().message().find("projector"), std::string::npos);
  auto other_size = CompareDepths(reference, reference, Image<float>(640, 512, 3, 0.f));
  ASSERT_FALSE(other_size);
  EXPECT_NE(other_size.error().message().find("640x512x3"), std::string::npos)
      << other_size.error().message();
  auto nothing = CompareDepths(
      reference, reference, Image<float>(1280, 1024, 3, std::numeric_limits<float>::quiet_NaN()));
  ASSERT_FALSE(nothing);
  EXPECT_NE(nothing.error().message().find("0 points"), std::string::npos)
      << nothing.error().message();
}

}  // namespace
}  // namespace toile::calibration
