// The Renderer contract, run over every backend (cpu, gl through EGL: llvmpipe here). A new
// backend adds itself to kRenderers and gets the contract: a frame of the camera's size, finite
// and lit; another lamp, another picture; bad options refused before anything is drawn; its
// frames timed. How close the backends agree is GlAgreesWithCpuInEveryMode (render_test.cc).
#include <gtest/gtest.h>

#include <cmath>

#include "truth_copy.h"

namespace toile::render {
namespace {

struct Implementation {
  const char* name;
  Result<std::unique_ptr<Renderer>> (*make)(std::shared_ptr<const DigitalCopy>);
};

const Implementation kRenderers[] = {{"cpu", MakeCpuRenderer}, {"gl", MakeGlRenderer}};

constexpr int kWidth = 160, kHeight = 120;

class RendererContract : public ::testing::TestWithParam<Implementation> {
 protected:
  void SetUp() override {
    copy_ = testing::SmallCopy();
    ASSERT_TRUE(copy_);
    auto made = GetParam().make(copy_);
    if (!made && made.error().code() == ErrorCode::kUnsupported)
      GTEST_SKIP() << made.error().message();  // a machine without EGL / OpenGL 4.5
    ASSERT_TRUE(made) << made.error().message();
    renderer_ = std::move(*made);
    ViewSpec view;
    view.angle_deg = 30;
    camera_ = MakeCamera(*copy_, view, kWidth, kHeight);
    options_.mode = RenderMode::kAdaptive;
    options_.blend = copy_->manifest.blend;
  }
  std::shared_ptr<const DigitalCopy> copy_;
  std::unique_ptr<Renderer> renderer_;
  Camera camera_;
  RenderOptions options_;
};

double Mean(const Image<float>& image) {
  double sum = 0;
  const size_t n = size_t(image.width()) * image.height() * image.channels();
  for (size_t k = 0; k < n; ++k) sum += image.data()[k];
  return sum / double(n);
}

TEST_P(RendererContract, AFrameIsTheCamerasSizeFiniteAndLit) {
  auto frame = renderer_->Render(camera_, Light{}, options_);
  ASSERT_TRUE(frame) << frame.error().message();
  EXPECT_EQ(frame->rgb.width(), kWidth);
  EXPECT_EQ(frame->rgb.height(), kHeight);
  EXPECT_EQ(frame->rgb.channels(), 3);
  size_t not_finite = 0;
  for (size_t k = 0; k < size_t(kWidth) * kHeight * 3; ++k)
    not_finite += !std::isfinite(frame->rgb.data()[k]);
  EXPECT_EQ(not_finite, 0u);
  EXPECT_GT(Mean(frame->rgb), 0.01) << "the painting is lit";
  EXPECT_EQ(renderer_->Name().rfind(GetParam().name, 0), 0u) << renderer_->Name();
}

TEST_P(RendererContract, AnotherLampGivesAnotherPicture) {
  auto high = renderer_->Render(camera_, Light{.azimuth_deg = 135, .elevation_deg = 80}, options_);
  auto low = renderer_->Render(camera_, Light{.azimuth_deg = 135, .elevation_deg = 15}, options_);
  ASSERT_TRUE(high && low);
  EXPECT_GT(Mean(high->rgb), Mean(low->rgb) * 1.5) << "a grazing lamp lights less";
}

TEST_P(RendererContract, BadOptionsAreRefusedByName) {
  RenderOptions bad = options_;
  bad.min_linear_steps = 0;
  auto refused = renderer_->Render(camera_, Light{}, bad);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().key(), "min_linear_steps") << refused.error().message();
  EXPECT_FALSE(renderer_->TimeFrames(camera_, Light{}, bad, 2));
}

TEST_P(RendererContract, ItsFramesAreTimed) {
  auto seconds = renderer_->TimeFrames(camera_, Light{}, options_, 3);
  ASSERT_TRUE(seconds) << seconds.error().message();
  EXPECT_GT(*seconds, 0);
  EXPECT_LT(*seconds, 10);
}

INSTANTIATE_TEST_SUITE_P(Renderers, RendererContract, ::testing::ValuesIn(kRenderers),
                         [](const auto& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace toile::render
