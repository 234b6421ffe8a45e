// Camera localisation by structured light against the simulator's truth: a geometry scan from
// the calibrated viewpoint gives the map; the camera moved elsewhere sees the codes again.
#include "toile/calibration/localise.h"

#include <gtest/gtest.h>

#include <numbers>

#include "../core/test_dir.h"
#include "../sim/sim_test_util.h"
#include "calibration_rig.h"
#include "toile/processing/structured_light/scan_decode.h"

namespace toile::calibration {
namespace {

using sim::SimRigOptions;
using sim::SimWorld;

using testing::CalibrationRig;

processing::ProjectorCoordinates ScanAndDecode(const SimRigOptions& rig,
                                               const std::shared_ptr<SimWorld>& world,
                                               const std::filesystem::path& dir) {
  sim::testing::ScanInto(rig, world, dir);
  auto recording = ReadRecording(dir);
  EXPECT_TRUE(recording) << recording.error().message();
  auto decoded = processing::DecodeGeometryScan(*recording, {});
  EXPECT_TRUE(decoded) << decoded.error().message();
  return std::move(decoded->merged);
}

TEST(Localise, AMovedCameraIsFoundWithinTheGoals) {
  const SimRigOptions rig = CalibrationRig();
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  SimRigOptions moved_rig = rig;
  moved_rig.camera.pose.position_mm = {70, -50, 455};
  moved_rig.camera.pose.look_at_mm = {3, 2, 0};
  auto moved = SimWorld::Create(moved_rig, (*world)->painting());
  ASSERT_TRUE(moved) << moved.error().message();
  toile::testing::TempDir dir;
  const RigCalibration calibration = (*world)->renderer().TrueCalibration();
  auto map =
      processing::Triangulate(ScanAndDecode(rig, *world, dir / "reference"), calibration, {});
  ASSERT_TRUE(map) << map.error().message();
  const processing::ProjectorCoordinates view = ScanAndDecode(moved_rig, *moved, dir / "moved");
  auto found = Localise(*map, view, calibration, {});
  ASSERT_TRUE(found) << found.error().message();
  const auto truth =
      (*moved)->renderer().rig_from_camera().Inverse() * (*world)->renderer().rig_from_camera();
  const Rigid3<frame::View, frame::Camera> true_view_from_camera(truth.rotation(),
                                                                 truth.translation());
  const double angle =
      RotationAngle(found->view_from_camera, true_view_from_camera) * 180 / std::numbers::pi;
  const double distance = TranslationDistance(found->view_from_camera, true_view_from_camera);
  std::printf(
      "localised: %zu correspondences, %zu inliers, RMS %.4f px; %.4f mm and %.5f deg from the "
      "truth\n",
      found->correspondences, found->inliers, found->rms_px, distance, angle);
  EXPECT_LE(distance, 0.1);
  EXPECT_LE(angle, 0.02);
  EXPECT_GT(found->inliers, found->correspondences * 9 / 10);

  // A view of something else (its codes decoded nowhere on the map) is refused, saying why.
  processing::ProjectorCoordinates nothing =
      processing::ProjectorCoordinates::Empty(view.width(), view.height());
  auto none = Localise(*map, nothing, calibration, {});
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message().find("match the map"), std::string::npos)
      << none.error().message();
  RigCalibration camera_only = calibration;
  camera_only.projector.reset();
  camera_only.projector_from_camera.reset();
  auto no_projector = Localise(*map, view, camera_only, {});
  ASSERT_FALSE(no_projector);
  EXPECT_NE(no_projector.error().message().find("projector"), std::string::npos);
}

}  // namespace
}  // namespace toile::calibration
