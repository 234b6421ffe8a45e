// The radiometric calibration against the simulated rig's truth: the response of a raw (linear)
// and of a gamma camera, the lamp's output per colour, its falloff; and its refusals.
#include "toile/calibration/radiometry.h"

#include <gtest/gtest.h>

#include "../core/test_dir.h"
#include "../sim/sim_test_util.h"
#include "calibration_rig.h"

namespace toile::calibration {
namespace {

using sim::SimRigOptions;
using sim::SimWorld;
using testing::CalibrationRig;

// The lamp's scale the simulator implies: DN per microsecond for f_r cos(theta) / d^2 = 1.
double TrueLampScale(const SimRigOptions& rig) {
  const auto& s = rig.camera.sensor;
  return s.electrons_per_radiance_us / s.electrons_per_dn() * rig.arm.lamp_intensity_w_sr *
         rig.radiometry_scan.lamp_intensity;
}

// Scans the white target on `rig` and calibrates it with the simulator's true geometry.
Result<RadiometryResult> ScanAndCalibrate(const SimRigOptions& rig,
                                          const std::filesystem::path& dir,
                                          RigCalibration* truth = nullptr) {
  auto world = SimWorld::Create(rig);
  EXPECT_TRUE(world) << world.error().message();
  sim::testing::RadiometryScanInto(rig, *world, dir);
  auto rec = ReadRecording(dir);
  EXPECT_TRUE(rec) << rec.error().message();
  const RigCalibration calibration = (*world)->renderer().TrueCalibration();
  if (truth) *truth = calibration;
  return CalibrateRadiometry(*rec, calibration, {});
}

void Report(const char* name, const RadiometricCalibration& r, double true_scale) {
  std::printf(
      "%s: dark %.2f DN, gamma %.4f (series %.2f %% RMS), lamp scale %.6f %.6f %.6f "
      "(truth %.6f), emission exponent %.3f%s, setting exponent %.4f, model %.2f %% RMS over %d "
      "samples\n",
      name, r.dark_level_dn, r.gamma, r.response_rms_percent, r.lamp_scale[0], r.lamp_scale[1],
      r.lamp_scale[2], true_scale, r.emission_exponent,
      r.emission_exponent_fitted ? "" : " (not fitted)", r.setting_exponent, r.rms_percent,
      r.samples);
}

TEST(Radiometry, ARawAndAGammaCameraGiveTheLampInAbsoluteUnits) {
  toile::testing::TempDir dir;
  SimRigOptions rig = CalibrationRig();
  RigCalibration truth;
  auto linear = ScanAndCalibrate(rig, dir / "linear", &truth);
  ASSERT_TRUE(linear) << linear.error().message();
  const double true_scale = TrueLampScale(rig);
  Report("raw camera", linear->radiometry, true_scale);
  EXPECT_NEAR(linear->radiometry.gamma, 1.0, 0.01);
  for (double k : linear->radiometry.lamp_scale) EXPECT_NEAR(k / true_scale, 1.0, 0.01);
  EXPECT_LT(std::abs(linear->radiometry.emission_exponent), 0.5);  // the lamp is isotropic
  EXPECT_TRUE(linear->radiometry.setting_exponent_fitted);
  EXPECT_NEAR(linear->radiometry.setting_exponent, 1.0, 0.01);  // and linear in its setting
  EXPECT_LT(linear->radiometry.rms_percent, 2.0);
  ASSERT_TRUE(WriteRadiometryFigures(dir / "figures", *linear));
  EXPECT_TRUE(std::filesystem::exists(dir / "figures" / "radiometry_ratio.png"));

  // The file keeps it.
  truth.radiometry = linear->radiometry;
  ASSERT_TRUE(WriteCalibration(dir / "calibration.yaml", truth));
  auto back = ReadCalibration(dir / "calibration.yaml");
  ASSERT_TRUE(back) << back.error().message();
  ASSERT_TRUE(back->radiometry);
  EXPECT_DOUBLE_EQ(back->radiometry->lamp_scale[1], linear->radiometry.lamp_scale[1]);
  EXPECT_DOUBLE_EQ(back->radiometry->gamma, linear->radiometry.gamma);
  EXPECT_DOUBLE_EQ(back->radiometry->setting_exponent, linear->radiometry.setting_exponent);

  // Refusals: no arm in the calibration; a recording without the stream.
  auto rec = ReadRecording(dir / "linear");
  ASSERT_TRUE(rec);
  RigCalibration no_arm = truth;
  no_arm.arm.reset();
  auto refused = CalibrateRadiometry(*rec, no_arm, {});
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message().find("toile calibrate arm"), std::string::npos)
      << refused.error().message();

  // A UVC-like camera: its output encoded with a gamma of 2.2.
  rig.camera.sensor.gamma = 2.2;
  auto gamma = ScanAndCalibrate(rig, dir / "gamma");
  ASSERT_TRUE(gamma) << gamma.error().message();
  Report("gamma camera", gamma->radiometry, true_scale);
  EXPECT_NEAR(gamma->radiometry.gamma, 2.2, 0.022);
  for (double k : gamma->radiometry.lamp_scale) EXPECT_NEAR(k / true_scale, 1.0, 0.02);
}

TEST(Radiometry, ARecordingWithoutTheStreamAndBadOptionsAreRefused) {
  toile::testing::TempDir dir;
  auto writer = RecordingWriter::Create(dir / "rec", StartDoc{});
  ASSERT_TRUE(writer);
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  auto rec = ReadRecording(dir / "rec");
  ASSERT_TRUE(rec);
  auto result = CalibrateRadiometry(*rec, RigCalibration{}, {});
  ASSERT_FALSE(result);
  EXPECT_NE(result.error().message().find("no 'radiometry' stream"), std::string::npos);
  RadiometryOptions bad;
  bad.sample_block_px = 3;
  ASSERT_FALSE(bad.Validate());
  EXPECT_NE(bad.Validate().error().message().find("sample_block_px"), std::string::npos);
}

}  // namespace
}  // namespace toile::calibration
