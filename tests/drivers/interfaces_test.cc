#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "toile/drivers/camera.h"
#include "toile/drivers/light_arm.h"
#include "toile/drivers/projector.h"

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;

TEST(ArmLimits, TargetsOutsideAreRefusedNamingTheAxis) {
  ArmLimits limits;
  limits.elevation_min_deg = 10;
  limits.elevation_max_deg = 80;
  EXPECT_TRUE(limits.Contains({45, 30}));
  auto low = limits.Contains({45, 5});
  ASSERT_FALSE(low);
  EXPECT_THAT(low.error().message(), HasSubstr("elevation 5 deg is outside the limits [10, 80]"));
  auto az = limits.Contains({270, 30});
  ASSERT_FALSE(az);
  EXPECT_THAT(az.error().message(), HasSubstr("azimuth 270"));
  EXPECT_FALSE(limits.Contains({std::nan(""), 30}));
}

TEST(ArmLimits, ValidateNamesTheField) {
  ArmLimits limits;
  limits.elevation_max_deg = -5;
  auto status = limits.Validate();
  ASSERT_FALSE(status);
  EXPECT_EQ(status.error().key(), "elevation_max_deg");
}

TEST(CameraCapabilities, SupportsNamesTheSetting) {
  CameraCapabilities caps;
  caps.width = 640;
  caps.height = 480;
  caps.pixel_formats = {PixelFormat::kMono8, PixelFormat::kMono12};
  caps.exposure_min_us = 20;
  caps.exposure_max_us = 1e6;
  caps.gain_max_db = 24;
  caps.trigger_modes = {TriggerMode::kSoftware};
  CaptureSettings s;
  s.pixel_format = PixelFormat::kMono12;
  EXPECT_TRUE(caps.Supports(s));
  s.exposure_us = 5;
  auto short_exposure = caps.Supports(s);
  ASSERT_FALSE(short_exposure);
  EXPECT_EQ(short_exposure.error().key(), "exposure_us");
  s.exposure_us = 1000;
  s.pixel_format = PixelFormat::kMono16;
  auto format = caps.Supports(s);
  ASSERT_FALSE(format);
  EXPECT_THAT(format.error().message(), HasSubstr("Mono16 is not offered"));
  s.pixel_format = PixelFormat::kMono8;
  s.trigger = TriggerMode::kHardware;
  EXPECT_FALSE(caps.Supports(s));
  EXPECT_EQ(BitDepth(PixelFormat::kMono12), 12);
  EXPECT_TRUE(IsBayer(PixelFormat::kBayerRG8));
}

TEST(PatternSequence, ValidationNamesThePattern) {
  ProjectorCapabilities caps{64, 32, 3, {TriggerMode::kSoftware}};
  PatternSequence seq{"gray", {}};
  EXPECT_FALSE(ValidateSequence(caps, seq));
  seq.patterns.emplace_back(64, 32, 1);
  seq.patterns.emplace_back(64, 31, 1);
  auto bad_size = ValidateSequence(caps, seq);
  ASSERT_FALSE(bad_size);
  EXPECT_THAT(bad_size.error().message(), HasSubstr("pattern 1 of sequence 'gray' is 64x31"));
  seq.patterns.pop_back();
  EXPECT_TRUE(ValidateSequence(caps, seq));
  for (int i = 0; i < 3; ++i) seq.patterns.emplace_back(64, 32, 1);
  auto too_many = ValidateSequence(caps, seq);
  ASSERT_FALSE(too_many);
  EXPECT_THAT(too_many.error().message(), HasSubstr("holds at most 3"));
}

TEST(CaptureSettings, ReadFromConfigWithEnumNames) {
  auto s = LoadConfigString<CaptureSettings>(
      "exposure_us: 1500\npixel_format: Mono12\ntrigger: hardware\n", "cam");
  ASSERT_TRUE(s) << s.error().message();
  EXPECT_EQ(s->pixel_format, PixelFormat::kMono12);
  EXPECT_EQ(s->trigger, TriggerMode::kHardware);
  auto bad = LoadConfigString<CaptureSettings>("pixel_format: Mono10\n", "cam");
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error().message(), HasSubstr("'Mono10' is not one of: Mono8, Mono12"));
}

}  // namespace
}  // namespace toile::drivers
