// The V4L2 camera driver against an emulated V4L2 device behind its system-call seam (the
// kernel's modules are not available to tests), and against the kernel itself where a real
// node can be had without them (/dev/null: a file that is not a camera).
#include "v4l2/v4l2_camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <cstring>

#include "toile/sim/devices.h"
#include "toile/sim/rig.h"
#include "v4l2_device.h"

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

const std::string kRigPath = std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml";

struct UvcRig {
  std::shared_ptr<sim::SimWorld> world;
  std::unique_ptr<sim::SimProjector> projector;
  std::shared_ptr<sim::EmulatedV4l2Device> device;

  UvcRig() {
    auto rig = sim::LoadSimRig(kRigPath);
    EXPECT_TRUE(rig) << rig.error().message();
    rig->camera.samples_per_pixel = 1;
    world = *sim::SimWorld::Create(*rig);
    projector = std::make_unique<sim::SimProjector>(
        world, sim::SimDeviceOptions{"sim", kRigPath, "PROJ", {}});
    device = std::make_shared<sim::EmulatedV4l2Device>(world, sim::EmulatedV4l2Options{},
                                                       [this] { return projector->Showing(); });
    PatternSequence patterns{"bars", {}};
    const auto& p = world->rig().projector.intrinsics;
    for (int k = 0; k < 4; ++k) {
      Image<uint8_t> pattern(p.width, p.height, 1);
      for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x) pattern(x, y) = (x >> (k + 2)) % 2 ? 255 : 0;
      patterns.patterns.push_back(std::move(pattern));
    }
    EXPECT_TRUE(projector->Prepare(patterns, 1s));
  }
};

V4l2CameraOptions Options(int width = 0, int height = 0) {
  V4l2CameraOptions options;
  options.driver = "v4l2";
  options.device = "/dev/video-sim0";
  options.width = width;
  options.height = height;
  return options;
}

template <typename T>
bool Same(const AnyImage& a, const AnyImage& b) {
  const auto* x = std::get_if<Image<T>>(&a);
  const auto* y = std::get_if<Image<T>>(&b);
  return x && y && x->width() == y->width() && x->height() == y->height() &&
         x->channels() == y->channels() &&
         std::memcmp(x->data(), y->data(), sizeof(T) * x->width() * x->height() * x->channels()) ==
             0;
}

double MeanAbsDifference(const Image<uint8_t>& a, const Image<uint8_t>& b) {
  double sum = 0;
  const size_t n = static_cast<size_t>(a.width()) * a.height() * a.channels();
  for (size_t i = 0; i < n; ++i) sum += std::abs(int(a.data()[i]) - int(b.data()[i]));
  return sum / n;
}

TEST(V4l2Camera, EachFrameIsTheSceneOfItsPatternAndEveryBufferGoesBack) {
  UvcRig rig;
  // Asks for 640 x 480; the device only does 200 x 160, and the driver uses what it returns.
  auto opened = V4l2Camera::Open(Options(640, 480), rig.device);
  ASSERT_TRUE(opened) << opened.error().message();
  V4l2Camera& camera = **opened;
  const CameraCapabilities caps = camera.Capabilities();
  EXPECT_EQ(caps.width, 200);
  EXPECT_EQ(caps.height, 160);
  EXPECT_THAT(caps.pixel_formats, ::testing::ElementsAre(PixelFormat::kMono8, PixelFormat::kMono16,
                                                         PixelFormat::kYuyv, PixelFormat::kMjpeg));
  EXPECT_EQ(caps.exposure_min_us, 100);
  EXPECT_EQ(caps.exposure_max_us, 1e6);
  EXPECT_EQ(camera.Identity().model, "Toile simulated UVC camera");

  auto applied = camera.Configure({3040, 0, PixelFormat::kMono16, TriggerMode::kSoftware});
  ASSERT_TRUE(applied) << applied.error().message();
  EXPECT_EQ(applied->exposure_us, 3000);  // 100 us units
  EXPECT_EQ(rig.device->control(V4L2_CID_FOCUS_AUTO), 0) << "autofocus off for structured light";
  EXPECT_EQ(rig.device->control(V4L2_CID_AUTO_WHITE_BALANCE), 0);

  int mismatched = 0, wrong_exposure = 0;
  for (int i = 0; i < 60; ++i) {
    const int pattern = i % 4;
    ASSERT_TRUE(rig.projector->Show(pattern, 1s));
    auto frame = camera.Capture(2s);
    ASSERT_TRUE(frame) << "frame " << i << ": " << frame.error().message();
    EXPECT_TRUE(frame->complete);
    auto rendered = rig.device->frames().Find(static_cast<uint32_t>(frame->device_frame_id));
    ASSERT_TRUE(rendered) << "frame " << i;
    if (rendered->pattern != pattern || !Same<uint16_t>(frame->image, rendered->image))
      ++mismatched;
    if (rendered->exposure_us != 3000) ++wrong_exposure;
  }
  EXPECT_EQ(mismatched, 0);
  EXPECT_EQ(wrong_exposure, 0) << "a frame taken before the new exposure took effect was returned";
  EXPECT_GT(camera.Stats().stale_dropped, 0u);
  EXPECT_EQ(rig.device->queued_buffers(), 4) << "every dequeued buffer was queued again";
  opened->reset();
  EXPECT_EQ(rig.device->mapped_buffers(), 0);
  EXPECT_THAT(rig.device->Violations(), ::testing::IsEmpty());
}

TEST(V4l2Camera, YuyvAndMjpegAreDecodedToRgb) {
  UvcRig rig;
  auto opened = V4l2Camera::Open(Options(), rig.device);
  ASSERT_TRUE(opened) << opened.error().message();
  for (PixelFormat format : {PixelFormat::kYuyv, PixelFormat::kMjpeg}) {
    ASSERT_TRUE((*opened)->Configure({8000, 0, format, TriggerMode::kSoftware}));
    ASSERT_TRUE(rig.projector->Show(1, 1s));
    auto frame = (*opened)->Capture(2s);
    ASSERT_TRUE(frame) << frame.error().message();
    auto rendered = rig.device->frames().Find(static_cast<uint32_t>(frame->device_frame_id));
    ASSERT_TRUE(rendered);
    const auto& got = std::get<Image<uint8_t>>(frame->image);
    const auto& want = std::get<Image<uint8_t>>(rendered->image);
    ASSERT_EQ(got.channels(), 3);
    const double error = MeanAbsDifference(got, want);
    std::printf("%s: mean |decoded - rendered| = %.2f DN\n",
                std::string(EnumToString(format)).c_str(), error);
    EXPECT_LT(error, format == PixelFormat::kYuyv ? 2.0 : 3.0);
  }
  EXPECT_THAT(rig.device->Violations(), ::testing::IsEmpty());
}

TEST(V4l2Camera, UnpluggedIsReportedAndReopenedWithItsSettings) {
  UvcRig rig;
  V4l2CameraOptions options = Options();
  options.backoff_initial_ms = 20;
  auto opened = V4l2Camera::Open(options, rig.device);
  ASSERT_TRUE(opened) << opened.error().message();
  V4l2Camera& camera = **opened;
  ASSERT_TRUE(camera.Configure({2000, 0, PixelFormat::kMono8, TriggerMode::kSoftware}));
  ASSERT_TRUE(camera.Capture(2s));

  rig.device->Unplug();
  auto lost = camera.Capture(2s);
  ASSERT_FALSE(lost);
  EXPECT_EQ(lost.error().code(), ErrorCode::kDisconnected);
  EXPECT_THAT(lost.error().message(), HasSubstr("/dev/video-sim0"));
  EXPECT_FALSE(camera.CheckHealth());
  auto absent = camera.Reconnect(200ms);
  ASSERT_FALSE(absent);
  EXPECT_THAT(absent.error().message(), HasSubstr("v4l2-ctl --list-devices"));

  rig.device->Replug();  // a fresh device: GREY, automatic exposure
  ASSERT_TRUE(camera.Reconnect(5s));
  EXPECT_EQ(camera.Stats().reconnects, 1u);
  ASSERT_TRUE(rig.projector->Show(2, 1s));
  auto frame = camera.Capture(2s);
  ASSERT_TRUE(frame) << frame.error().message();
  auto rendered = rig.device->frames().Find(static_cast<uint32_t>(frame->device_frame_id));
  ASSERT_TRUE(rendered);
  EXPECT_EQ(rendered->pattern, 2);
  EXPECT_EQ(rendered->exposure_us, 2000) << "the exposure was set again after the reconnect";
  EXPECT_TRUE(Same<uint8_t>(frame->image, rendered->image));
  EXPECT_THAT(rig.device->Violations(), ::testing::IsEmpty());
}

TEST(V4l2Camera, OpenFailuresNameTheDeviceAndWhatToCheck) {
  V4l2CameraOptions missing = Options();
  missing.device = "/dev/video-toile-absent";
  auto absent = V4l2Camera::Open(missing);  // the kernel's system calls
  ASSERT_FALSE(absent);
  EXPECT_EQ(absent.error().code(), ErrorCode::kNotFound);
  EXPECT_THAT(absent.error().message(), HasSubstr("/dev/video-toile-absent"));
  EXPECT_THAT(absent.error().message(), HasSubstr("v4l2-ctl --list-devices"));

  V4l2CameraOptions not_a_camera = Options();
  not_a_camera.device = "/dev/null";
  auto refused = V4l2Camera::Open(not_a_camera);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("/dev/null"));
  EXPECT_THAT(refused.error().message(), HasSubstr("VIDIOC_QUERYCAP"));

  V4l2CameraOptions bad = Options();
  bad.buffers = 1;
  auto invalid = V4l2Camera::Open(bad);
  ASSERT_FALSE(invalid);
  EXPECT_THAT(invalid.error().message(), HasSubstr("buffers"));
}

}  // namespace
}  // namespace toile::drivers
