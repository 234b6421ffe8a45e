// The display projector under Xvfb: each pattern shown full screen is checked pixel for pixel
// on a screenshot of the X screen.
#include "display/display_projector.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>

#include "xvfb.h"

namespace toile::drivers {
namespace {

using testing::Mismatches;
using testing::Screenshot;
using testing::Xvfb;

using ::testing::HasSubstr;
using namespace std::chrono_literals;

TEST(DisplayProjector, PatternsAreOnScreenPixelForPixel) {
  constexpr int kWidth = 256, kHeight = 160;
  Xvfb xvfb(kWidth, kHeight);
  ASSERT_FALSE(xvfb.display().empty()) << "Xvfb did not start (run scripts/install-deps)";
  setenv("DISPLAY", xvfb.display().c_str(), 1);

  DisplayProjectorOptions options;
  options.width = kWidth;
  options.height = kHeight;
  auto opened = DisplayProjector::Open(options);
  ASSERT_TRUE(opened) << opened.error().message();
  DisplayProjector& projector = **opened;
  EXPECT_EQ(projector.Capabilities().width, kWidth);
  EXPECT_EQ(projector.Capabilities().height, kHeight);

  PatternSequence sequence{"check", {}};
  for (int k = 0; k < 5; ++k) {
    Image<uint8_t> p(kWidth, kHeight, 1);
    for (int y = 0; y < kHeight; ++y)
      for (int x = 0; x < kWidth; ++x)
        p(x, y) = static_cast<uint8_t>(k < 4 ? ((x >> k) ^ (y >> (3 - k))) * 37 : x);
    sequence.patterns.push_back(std::move(p));
  }
  ASSERT_TRUE(projector.Prepare(sequence, 5s));
  for (int k : {0, 3, 1, 4, 2}) {
    ASSERT_TRUE(projector.Show(k, 5s));
    EXPECT_EQ(projector.Showing(), k);
    EXPECT_EQ(Mismatches(Screenshot(xvfb.display(), kWidth, kHeight), sequence.patterns[k]), 0)
        << "pattern " << k;
  }
  for (uint8_t level : {0, 255, 128}) {
    ASSERT_TRUE(projector.ShowSolid(level, 5s));
    EXPECT_FALSE(projector.Showing());
    EXPECT_EQ(Mismatches(Screenshot(xvfb.display(), kWidth, kHeight),
                         Image<uint8_t>(kWidth, kHeight, 1, level)),
              0);
  }
  EXPECT_FALSE(projector.Show(5, 1s));
  auto trigger = projector.SetTriggerOutput(TriggerMode::kHardware);
  ASSERT_FALSE(trigger);
  EXPECT_EQ(trigger.error().code(), ErrorCode::kUnsupported);
  Image<uint8_t> wrong(10, 10, 1);
  EXPECT_FALSE(projector.Prepare({"small", {}}, 1s));
  EXPECT_FALSE(projector.ShowImage(wrong, 1s));
  EXPECT_TRUE(projector.CheckHealth());
}

TEST(DisplayProjector, AbsentMonitorAndModeAreNamed) {
  Xvfb xvfb(320, 200);
  ASSERT_FALSE(xvfb.display().empty());
  setenv("DISPLAY", xvfb.display().c_str(), 1);
  DisplayProjectorOptions named;
  named.monitor = "HDMI-9";
  auto absent = DisplayProjector::Open(named);
  ASSERT_FALSE(absent);
  EXPECT_EQ(absent.error().code(), ErrorCode::kNotFound);
  EXPECT_THAT(absent.error().message(), HasSubstr("HDMI-9"));
  EXPECT_THAT(absent.error().message(), HasSubstr("connected:"));

  DisplayProjectorOptions mode;
  mode.width = 1920;
  mode.height = 1080;
  auto wrong = DisplayProjector::Open(mode);
  ASSERT_FALSE(wrong);
  EXPECT_THAT(wrong.error().message(), HasSubstr("320x200"));
  EXPECT_THAT(wrong.error().message(), HasSubstr("1920x1080"));

  setenv("DISPLAY", ":9999", 1);  // no X server there
  auto none = DisplayProjector::Open({});
  ASSERT_FALSE(none);
  EXPECT_THAT(none.error().message(), HasSubstr("DISPLAY"));
}

}  // namespace
}  // namespace toile::drivers
