#include "toile/sim/rig.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "sim_test_util.h"

namespace toile::sim {
namespace {

using ::testing::HasSubstr;

TEST(SimRig, EmbeddedDefaultLoads) {
  auto rig = LoadSimRig(std::string(TOILE_SOURCE_DIR) + "/etc/sim-rig.yaml");
  ASSERT_TRUE(rig) << rig.error().message();
  EXPECT_EQ(rig->camera.intrinsics.width, 1280);
  EXPECT_EQ(rig->scan.LampPositions().size(), 64u);
}

TEST(SimRig, BadKeyNamesKeyAndLine) {
  auto rig =
      LoadConfigString<SimRigOptions>("camera:\n  sensor:\n    full_wel_e: 100\n", "rig.yaml");
  ASSERT_FALSE(rig);
  EXPECT_THAT(rig.error().message(),
              HasSubstr("rig.yaml:3:5: unknown key 'camera.sensor.full_wel_e'"));
}

TEST(SimRig, BadValueNamesKeyAndLine) {
  auto rig = LoadConfigString<SimRigOptions>(
      "noise_seed: 2\ncamera:\n  sensor:\n    bit_depth: 11\n", "rig.yaml");
  ASSERT_FALSE(rig);
  EXPECT_THAT(rig.error().message(), HasSubstr("rig.yaml:4:"));
  EXPECT_THAT(rig.error().message(), HasSubstr("camera.sensor.bit_depth"));
  auto samples = LoadConfigString<SimRigOptions>("camera:\n  samples_per_pixel: 3\n", "rig.yaml");
  ASSERT_FALSE(samples);
  EXPECT_THAT(samples.error().message(), HasSubstr("rig.yaml:2:"));
  EXPECT_THAT(samples.error().message(), HasSubstr("must be a square"));
}

TEST(SimRig, LookAtPoseLooksAtItsTarget) {
  LookAtPose pose{{100, -50, 400}, {5, 10, 0}, {0, 1, 0}, 0};
  const auto rig_from_camera = pose.RigFrom<frame::Camera>();
  const Point3<frame::Camera> target = rig_from_camera.Inverse() * Point3<frame::Rig>(5, 10, 0);
  EXPECT_NEAR(target.x(), 0, 1e-9);
  EXPECT_NEAR(target.y(), 0, 1e-9);
  EXPECT_GT(target.z(), 0);
  // Image "up" (-y) points towards the rig's +y.
  const Vector3<frame::Rig> up = rig_from_camera * Vector3<frame::Camera>(0, -1, 0);
  EXPECT_GT(up.y(), 0.9);
}

TEST(SimRig, LampPositionFollowsTheArmModel) {
  SimArmOptions arm;
  arm.radius_mm = 300;
  arm.pivot_mm = {10, 20, 30};
  EXPECT_LT(Distance(arm.LampPosition({0, 90}), Point3<frame::Rig>(10, 20, 330)), 1e-9);
  EXPECT_LT(Distance(arm.LampPosition({90, 0}), Point3<frame::Rig>(10, 320, 30)), 1e-9);
  arm.elevation_offset_deg = 1;
  EXPECT_GT(Distance(arm.LampPosition({90, 0}), Point3<frame::Rig>(10, 320, 30)), 5.0);
}

}  // namespace
}  // namespace toile::sim
