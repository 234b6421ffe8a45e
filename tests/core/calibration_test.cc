#include "toile/core/calibration.h"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "test_dir.h"
#include "toile/core/files.h"

namespace toile {
namespace {

using ::testing::HasSubstr;

RigCalibration Sample() {
  RigCalibration c;
  c.source = "test";
  c.camera = {1280, 1024, 4450.5, 4449.25, 639.7, 511.2, {-0.05, 0.02, 0.001, -0.002, 0.003}};
  c.camera_rms_px = 0.07;
  c.projector = PinholeIntrinsics{1280, 800, 2600, 2601, 640.5, 399.5, {0.01, 0, 0, 0, 0}};
  c.projector_from_camera = Rigid3<frame::Projector, frame::Camera>::FromRodrigues(
      {0.01, 0.33, -0.02}, {-150.5, 2.25, 30});
  c.projector_rms_px = 0.12;
  c.projector_column_ripple_px = {-0.0094, 0.0005, -0.0001, 0.0003};
  c.held_out = HeldOutCheck{"k1 k2 p1 p2", "k1",  4,    12,    512,    15.8, 54,  0.138,
                            1.65,          0.214, 1.61, 0.526, 0.0705, 0.93, 0.71};
  return c;
}

TEST(Calibration, RoundTripsAndOpenCvReadsIt) {
  toile::testing::TempDir dir;
  ASSERT_TRUE(WriteCalibration(dir / "calibration.yaml", Sample()));
  auto back = ReadCalibration(dir / "calibration.yaml");
  ASSERT_TRUE(back) << back.error().message();
  EXPECT_EQ(back->camera.fy, 4449.25);
  EXPECT_EQ(back->camera.distortion.k3, 0.003);
  ASSERT_TRUE(back->has_projector());
  EXPECT_EQ(back->projector->fy, 2601);
  EXPECT_LT(TranslationDistance(*back->projector_from_camera, *Sample().projector_from_camera),
            1e-9);
  EXPECT_LT(RotationAngle(*back->projector_from_camera, *Sample().projector_from_camera), 1e-9);
  EXPECT_EQ(back->projector_column_ripple_px, Sample().projector_column_ripple_px);
  ASSERT_TRUE(back->held_out);
  EXPECT_EQ(back->held_out->camera_model, "k1 k2 p1 p2");
  EXPECT_EQ(back->held_out->points, 512);
  EXPECT_EQ(back->held_out->projector_from_camera_sigma_deg, 0.0705);
  EXPECT_EQ(back->held_out->projector_field_reach, 0.71);
  // Readable by cv::FileStorage as documented.
  cv::FileStorage fs((dir / "calibration.yaml").string(), cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  cv::Mat k;
  fs["camera"]["camera_matrix"] >> k;
  EXPECT_EQ(k.at<double>(0, 0), 4450.5);
  // A file without the held-out figures (the truth's, an older one) reads without them.
  RigCalibration without = Sample();
  without.held_out.reset();
  ASSERT_TRUE(WriteCalibration(dir / "without.yaml", without));
  auto plain = ReadCalibration(dir / "without.yaml");
  ASSERT_TRUE(plain) << plain.error().message();
  EXPECT_FALSE(plain->held_out);
}

// error(f) = sum of a_h sin(2 pi h f) + b_h cos(2 pi h f), f the column's fraction.
TEST(Calibration, TheColumnRippleIsPeriodicInTheColumnsFraction) {
  const std::vector<double> ripple{0.01, 0.002, 0.001, -0.003};
  EXPECT_DOUBLE_EQ(ColumnRipple({}, 12.3), 0);
  EXPECT_NEAR(ColumnRipple(ripple, 7.0), 0.002 - 0.003, 1e-15);
  EXPECT_NEAR(ColumnRipple(ripple, 7.25), 0.01 - 0.001 * 0 + 0.003, 1e-15);
  EXPECT_NEAR(ColumnRipple(ripple, 7.25), ColumnRipple(ripple, 512.25), 1e-12);
  EXPECT_NEAR(ColumnRipple(ripple, -0.75), ColumnRipple(ripple, 0.25), 1e-12);
}

// The tabulated response against Linear itself, on a dense grid of raw values from below the
// dark level to above full scale, 8- and 16-bit, gamma from a UVC camera's to a measured near 1:
// relative from the 64th knot on, absolute (of the range) below it.
TEST(Calibration, TheTabulatedResponseIsLinearWithinItsBound) {
  for (const auto& [dark, full] : {std::pair{4.0, 255.0}, {64.0, 65535.0}}) {
    for (double gamma : {0.45, 1.0, 1.0028, 1.1, 2.2, 3.0}) {
      RadiometricCalibration r;
      r.dark_level_dn = dark;
      r.full_scale_dn = full;
      r.gamma = gamma;
      const LinearResponse table(r);
      const double range = full - dark, knot_dn = range / LinearResponse::kKnots;
      double worst_relative = 0, worst_low = 0;
      for (double dn = dark - 10; dn <= full + 10; dn += range / 100003) {
        const double exact = r.Linear(dn), tabulated = table(dn);
        if (gamma == 1 || (gamma < 1 && dn < dark + LinearResponse::kExactKnots * knot_dn) ||
            dn < dark || dn > full) {
          ASSERT_EQ(tabulated, exact) << dn;
        } else if (dn < dark + LinearResponse::kExactKnots * knot_dn) {
          worst_low = std::max(worst_low, std::abs(tabulated - exact) / range);
        } else {
          worst_relative = std::max(worst_relative, std::abs(tabulated - exact) / exact);
        }
      }
      const std::string what = fmt::format("gamma {}, range {}..{}", gamma, dark, full);
      EXPECT_LE(worst_relative, 3.1e-5 * gamma * std::abs(gamma - 1)) << what;
      EXPECT_LE(worst_low, 4e-6) << what;
    }
  }
}

TEST(Calibration, WrongFilesAreRefusedNamingTheKey) {
  toile::testing::TempDir dir;
  ASSERT_TRUE(WriteFileAtomic(dir / "not.yaml",
                              std::string_view("%YAML:1.0\n---\nformat: something-else\n")));
  auto other = ReadCalibration(dir / "not.yaml");
  ASSERT_FALSE(other);
  EXPECT_THAT(other.error().message(), HasSubstr("'format' is 'something-else'"));
  ASSERT_TRUE(WriteFileAtomic(
      dir / "partial.yaml",
      std::string_view("%YAML:1.0\n---\nformat: toile-calibration\nformat_version: 1\n")));
  auto partial = ReadCalibration(dir / "partial.yaml");
  ASSERT_FALSE(partial);
  EXPECT_THAT(partial.error().message(), HasSubstr("missing section 'camera'"));
  ASSERT_TRUE(WriteFileAtomic(dir / "garbage.yaml", std::string_view("\x89PNG\r\n\x1a\n garbage")));
  EXPECT_FALSE(ReadCalibration(dir / "garbage.yaml"));
  EXPECT_EQ(ReadCalibration(dir / "missing.yaml").error().code(), ErrorCode::kNotFound);
}

// A matrix header that lies about its size is refused before OpenCV allocates for it: the
// radiometry's lamp_scale with rows 'r' asked for 48 GiB (found by fuzzing).
TEST(Calibration, ALyingLampScaleHeaderIsRefusedWithoutAllocating) {
  toile::testing::TempDir dir;
  RigCalibration c = Sample();
  c.radiometry = RadiometricCalibration{};
  c.radiometry->dark_level_dn = 64;
  c.radiometry->full_scale_dn = 4095;
  c.radiometry->lamp_scale = {0.16, 0.16, 0.16};
  c.radiometry->lamp_intensity = 1;
  ASSERT_TRUE(WriteCalibration(dir / "good.yaml", c));
  ASSERT_TRUE(ReadCalibration(dir / "good.yaml"));
  auto text = ReadFileText(dir / "good.yaml");
  ASSERT_TRUE(text);
  const size_t rows = text->find("rows: 1", text->find("lamp_scale"));
  ASSERT_NE(rows, std::string::npos);
  for (const char* lie : {"rows: r", "rows: 1000000000"}) {
    std::string bad = *text;
    bad.replace(rows, 7, lie);
    ASSERT_TRUE(WriteFileAtomic(dir / "bad.yaml", std::string_view(bad)));
    auto read = ReadCalibration(dir / "bad.yaml");
    ASSERT_FALSE(read) << lie;
    EXPECT_THAT(read.error().message(), HasSubstr("radiometry.lamp_scale")) << lie;
  }
}

}  // namespace
}  // namespace toile
