// The light arm's calibration against the simulated rig's truth: every lamp position of the
// hemisphere plan, from chrome-sphere highlights with noise on; and its refusals.
#include "toile/calibration/arm.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <numbers>

#include "../core/test_dir.h"
#include "../sim/sim_test_util.h"
#include "calibration_rig.h"

namespace toile::calibration {
namespace {

using sim::SimRigOptions;
using sim::SimWorld;
using testing::CalibrationRig;

constexpr double kDeg = 180.0 / std::numbers::pi;

// The arm scan the checks share: a fresh one, or TOILE_ARM_SCAN=DIR's (recorded there once).
struct ArmScan {
  SimRigOptions rig = CalibrationRig();
  std::shared_ptr<SimWorld> world;
  ArmCapture capture;
};

// A copy to spoil (images are not copied implicitly).
ArmCapture Copy(const ArmCapture& c) {
  ArmCapture out;
  out.sphere_radius_mm = c.sphere_radius_mm;
  out.camera_width = c.camera_width;
  out.camera_height = c.camera_height;
  out.plan = c.plan;
  for (const auto& s : c.spheres) {
    SphereObservation o;
    o.index = s.index;
    o.silhouette = s.silhouette.Clone();
    o.disc_center_px = s.disc_center_px;
    o.disc_radius_px = s.disc_radius_px;
    o.limb = s.limb;
    o.highlights = s.highlights;
    o.missing = s.missing;
    out.spheres.push_back(std::move(o));
  }
  return out;
}

void Scan(ArmScan& s, const std::filesystem::path& scratch) {
  auto world = SimWorld::Create(s.rig);
  ASSERT_TRUE(world) << world.error().message();
  s.world = *world;
  std::filesystem::path dir = scratch / "arm";
  if (const char* cached = std::getenv("TOILE_ARM_SCAN")) dir = cached;
  if (!std::filesystem::exists(dir / kJournalFileName))
    sim::testing::ArmScanInto(s.rig, s.world, dir);
  auto rec = ReadRecording(dir);
  ASSERT_TRUE(rec) << rec.error().message();
  auto capture = ReadArmCapture(*rec, {});
  ASSERT_TRUE(capture) << capture.error().message();
  s.capture = std::move(*capture);
}

TEST(ArmCalibration, LampDirectionsWithinThreeTenthsOfADegreeOverThePlan) {
  toile::testing::TempDir dir;
  ArmScan s;
  ASSERT_NO_FATAL_FAILURE(Scan(s, dir.path()));
  const auto& r = s.world->renderer();
  const PinholeIntrinsics camera = r.camera().intrinsics();
  ASSERT_EQ(s.capture.spheres.size(), 3u);
  for (const auto& sphere : s.capture.spheres) {
    EXPECT_EQ(sphere.highlights.size(), s.capture.plan.size()) << "sphere " << sphere.index;
    for (const auto& why : sphere.missing)
      ADD_FAILURE() << "sphere " << sphere.index << ": " << why;
  }
  auto result = CalibrateArm(s.capture, camera, {});
  ASSERT_TRUE(result) << result.error().message();
  const ArmCalibration& arm = result->arm;

  // The truth in the camera frame; directions seen from the canvas's centre (the rig's origin).
  const auto camera_from_rig = r.rig_from_camera().Inverse();
  const Eigen::Vector3d canvas = (camera_from_rig * Point3<frame::Rig>(0, 0, 0)).xyz;
  const auto spheres = s.rig.SpherePositions();
  for (size_t k = 0; k < arm.spheres.size(); ++k) {
    const Eigen::Vector3d truth = (camera_from_rig * Point3<frame::Rig>(spheres[k])).xyz;
    const double error = (arm.spheres[k].center_mm - truth).norm();
    std::printf("sphere %zu: centre %.3f mm from the truth, highlights %.3f px RMS, limb %.3f px\n",
                k, error, arm.spheres[k].rms_px, arm.spheres[k].silhouette_rms_px);
    EXPECT_LT(error, 1.0);
  }
  double worst = 0, squares = 0, worst_mm = 0;
  for (const auto& p : s.rig.scan.LampPositions()) {
    const Eigen::Vector3d truth = (camera_from_rig * s.rig.arm.LampPosition(p)).xyz - canvas;
    const Eigen::Vector3d found = arm.LampPosition(p.azimuth_deg, p.elevation_deg).xyz - canvas;
    const double angle = std::atan2(truth.cross(found).norm(), truth.dot(found)) * kDeg;
    worst = std::max(worst, angle);
    squares += angle * angle;
    worst_mm = std::max(worst_mm, (truth - found).norm());
  }
  const double rms = std::sqrt(squares / double(s.rig.scan.LampPositions().size()));
  std::printf(
      "lamp directions over the %zu-position plan: RMS %.4f deg, worst %.4f deg; "
      "positions worst %.3f mm; highlights %.4f px RMS\n",
      s.rig.scan.LampPositions().size(), rms, worst, worst_mm, arm.rms_px);
  std::printf(
      "radius %.3f mm (truth %.3f with the lamp offset), elevation offset %.4f deg, scales "
      "%.6f / %.6f (truth %.6f / %.6f)\n",
      arm.axes.radius_mm, s.rig.arm.radius_mm + s.rig.arm.lamp_offset_mm,
      arm.axes.elevation_offset_deg, arm.axes.azimuth_scale, arm.axes.elevation_scale,
      s.rig.arm.azimuth_scale, s.rig.arm.elevation_scale);
  EXPECT_LT(worst, 0.3);

  // The file keeps the model.
  RigCalibration c;
  c.camera = camera;
  c.arm = arm;
  ASSERT_TRUE(WriteCalibration(dir.path() / "calibration.yaml", c));
  auto back = ReadCalibration(dir.path() / "calibration.yaml");
  ASSERT_TRUE(back) << back.error().message();
  ASSERT_TRUE(back->arm);
  const drivers::ArmPosition p = s.rig.scan.LampPositions()[17];  // a copy: the list is a temporary
  EXPECT_LT((back->arm->LampPosition(p.azimuth_deg, p.elevation_deg).xyz -
             arm.LampPosition(p.azimuth_deg, p.elevation_deg).xyz)
                .norm(),
            1e-6);
  EXPECT_EQ(back->arm->spheres.size(), arm.spheres.size());

  // Refusals, each saying what to capture again.
  auto refused = [&](const ArmCapture& bad, const char* says) {
    auto r2 = CalibrateArm(bad, camera, {});
    ASSERT_FALSE(r2);
    EXPECT_NE(r2.error().message().find(says), std::string::npos) << r2.error().message();
    std::printf("refused: %s\n", r2.error().message().c_str());
  };
  ArmCapture one = Copy(s.capture);
  one.spheres.resize(1);
  refused(one, "sphere position(s)");
  ArmCapture shadowed = Copy(s.capture);
  shadowed.spheres[1].highlights.resize(3);
  shadowed.spheres[1].missing.assign(1, "lamp position 3: no highlight on the sphere");
  refused(shadowed, "sphere position 1: the lamp's highlight was found at 3 of");
  ArmCapture flat = Copy(s.capture);
  for (auto& p2 : flat.plan) p2.elevation_deg = 40;
  refused(flat, "capture a plan over the hemisphere");
  ArmCapture no_limb = Copy(s.capture);
  no_limb.spheres[2].limb.resize(10);
  refused(no_limb, "sphere position 2: its limb was found on 10 of");
  ArmCapture unmoved = Copy(s.capture);  // the sphere never moved: three captures of one place
  for (size_t k = 1; k < unmoved.spheres.size(); ++k) {
    unmoved.spheres[k].limb = unmoved.spheres[0].limb;
    unmoved.spheres[k].highlights = unmoved.spheres[0].highlights;
    unmoved.spheres[k].disc_center_px = unmoved.spheres[0].disc_center_px;
    unmoved.spheres[k].disc_radius_px = unmoved.spheres[0].disc_radius_px;
  }
  refused(unmoved, "the sphere's positions lie within 0.0 mm of each other");
  ArmCapture moved = Copy(s.capture);  // the sphere knocked between its frames: highlights off
  for (auto& h : moved.spheres[0].highlights) h.pixel += Eigen::Vector2d(4, -3);
  refused(moved, "sphere position 0: 64 of its 64 highlights disagree");
}

TEST(ArmCalibration, ARecordingWithoutTheArmStreamIsRefused) {
  toile::testing::TempDir dir;
  auto writer = RecordingWriter::Create(dir.path() / "rec", StartDoc{});
  ASSERT_TRUE(writer);
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  auto rec = ReadRecording(dir.path() / "rec");
  ASSERT_TRUE(rec);
  auto capture = ReadArmCapture(*rec, {});
  ASSERT_FALSE(capture);
  EXPECT_NE(capture.error().message().find("no 'arm' stream"), std::string::npos);
  ArmCalibrationOptions bad;
  bad.min_sphere_positions = 1;
  EXPECT_FALSE(bad.Validate());
  EXPECT_NE(bad.Validate().error().message().find("min_sphere_positions"), std::string::npos);
}

}  // namespace
}  // namespace toile::calibration
