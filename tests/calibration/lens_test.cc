// The calibration on the lenses real rigs have (issue 29), each measured from the rig's own
// calibration scan (noise on) and compared with the truth: the intrinsics, projector_from_camera,
// and what a geometry scan of the canvas measures with it.
#include <gtest/gtest.h>

#include "../core/test_dir.h"
#include "../sim/sim_test_util.h"
#include "calibration_rig.h"
#include "toile/calibration/calibrate.h"
#include "toile/calibration/compare.h"

namespace toile::calibration {

void testing::CheckTheCanvasMeasuredWith(const RigCalibration& measured, sim::SimWorld& world,
                                         const char* lens) {
  const RigCalibration truth = world.renderer().TrueCalibration();
  auto d = CompareCalibrations(measured, truth, {});
  ASSERT_TRUE(d) << d.error().message();
  ASSERT_TRUE(d->projector);
  ASSERT_TRUE(world.SetTargets({}));
  auto depth = CompareDepths(measured, truth, world.renderer().RenderTruePoints().LitCanvas());
  ASSERT_TRUE(depth) << depth.error().message();
  const auto& k = measured.camera.distortion;
  std::printf(
      "%s lens: camera fx %+.4f %% fy %+.4f %%, cx %+.3f cy %+.3f px (k1 %.4f k2 %.4f p1 %.5f p2 "
      "%.5f k3 %.4f); projector fx %+.4f %%, cx %+.3f cy %+.3f px; projector_from_camera %.4f mm "
      "%.5f deg\n  the canvas along the camera's rays: median %.1f um (signed %+.1f), 90th %.1f, "
      "max %.1f over %zu points; moved rigidly onto the truth %.2f um RMS, scale %+.0f ppm\n",
      lens, d->camera.fx_percent, d->camera.fy_percent, d->camera.cx_px, d->camera.cy_px, k.k1,
      k.k2, k.p1, k.p2, k.k3, d->projector->fx_percent, d->projector->cx_px, d->projector->cy_px,
      *d->projector_translation_mm, *d->projector_rotation_deg, depth->median_um,
      depth->signed_median_um, depth->p90_um, depth->max_um, depth->points, depth->rigid_rms_um,
      depth->scale_ppm);
  // The canvas's shape, whatever the frame: the figure a conservator's measurement depends on
  // (docs/calibration.md: the camera frame's own error moves every point alike).
  EXPECT_LE(depth->rigid_rms_um, 20) << lens;
  EXPECT_GT(depth->points, 30000u) << lens;
}

namespace {

using sim::SimRigOptions;
using sim::SimWorld;

// A lens on the calibration tests' rig.
struct Lens {
  const char* name;
  std::array<double, 5> distortion;  // k1, k2, p1, p2, k3
  double camera_height_mm;           // above the canvas; the focal length keeps the field
};

SimRigOptions RigWith(const Lens& lens) {
  SimRigOptions rig = testing::CalibrationRig();
  auto& c = rig.camera;
  const double scale = lens.camera_height_mm / c.pose.position_mm[2];
  c.intrinsics.fx *= scale;
  c.intrinsics.fy *= scale;
  c.intrinsics.distortion = lens.distortion;
  c.pose.position_mm[2] = lens.camera_height_mm;
  return rig;
}

// The default lens is Calibration.OneScanMeetsTheGoals'. Returns the calibration.
RigCalibration CheckLens(const Lens& lens) {
  const SimRigOptions rig = RigWith(lens);
  auto world = SimWorld::Create(rig);
  EXPECT_TRUE(world) << world.error().message();
  if (!world) return {};
  toile::testing::TempDir dir;
  // TOILE_LENS_SCANS=DIR keeps each lens's scan in DIR/NAME and reuses it.
  const char* keep = std::getenv("TOILE_LENS_SCANS");
  const std::filesystem::path scan =
      keep ? std::filesystem::path(keep) / lens.name : dir / lens.name;
  if (!keep || !std::filesystem::exists(scan / kJournalFileName))
    sim::testing::CalibrationScanInto(rig, *world, scan);
  auto recording = ReadRecording(scan);
  EXPECT_TRUE(recording) << recording.error().message();
  if (!recording) return {};
  auto capture = ReadCalibrationCapture(*recording, true);
  EXPECT_TRUE(capture) << capture.error().message();
  if (!capture) return {};
  auto result = CalibrateCameraAndProjector(*capture, {});
  EXPECT_TRUE(result) << result.error().message();
  if (!result) return {};
  testing::CheckTheCanvasMeasuredWith(result->calibration, **world, lens.name);
  EXPECT_TRUE(result->calibration.held_out) << lens.name;
  return result->calibration;
}

std::string CameraModel(const RigCalibration& c) {
  return c.held_out ? c.held_out->camera_model : "";
}

// The held-out reprojection chooses each model: the terms these poses cannot see are fixed
// (docs/calibration.md), a decentring they see is fitted.
TEST(Lenses, StrongRadial) { CheckLens({"strong radial", {-0.3, 0.2, 0, 0, 0}, 470}); }
TEST(Lenses, Decentring) { CheckLens({"decentring", {-0.05, 0.02, 0.0008, -0.0005, 0}, 470}); }
TEST(Lenses, StrongDecentring) {
  const RigCalibration c = CheckLens({"strong decentring", {-0.05, 0.02, 0.005, -0.004, 0}, 470});
  EXPECT_NE(CameraModel(c).find("p1 p2"), std::string::npos) << CameraModel(c);
}
TEST(Lenses, WideAngle) { CheckLens({"wide angle", {-0.2, 0.08, 0, 0, 0}, 200}); }

}  // namespace
}  // namespace toile::calibration
