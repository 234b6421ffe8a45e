// The Aravis camera driver against Aravis' own fake cameras: the GigE Vision fake camera on the
// loopback interface (real GVCP/GVSP), rendering the simulated rig; and the in-process Fake
// interface.
#include "aravis/aravis_camera.h"

#include <arv.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstring>

#include "small_world.h"
#include "toile/sim/devices.h"
#include "toile/sim/gige_camera.h"
#include "toile/sim/rig.h"

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

// Vertical stripes of a different period for each pattern, so every pattern lights the painting
// differently.
PatternSequence StripePatterns(const sim::SimWorld& world, int n) {
  const auto& p = world.rig().projector.intrinsics;
  PatternSequence sequence{"stripes", {}};
  for (int k = 0; k < n; ++k) {
    Image<uint8_t> pattern(p.width, p.height, 1);
    const int period = 4 << (k % 6);
    for (int y = 0; y < p.height; ++y)
      for (int x = 0; x < p.width; ++x) pattern(x, y) = ((x + k) / (period / 2)) % 2 ? 255 : 0;
    sequence.patterns.push_back(std::move(pattern));
  }
  return sequence;
}

template <typename T>
bool SameImage(const AnyImage& a, const AnyImage& b) {
  const auto* x = std::get_if<Image<T>>(&a);
  const auto* y = std::get_if<Image<T>>(&b);
  if (!x || !y || x->width() != y->width() || x->height() != y->height() ||
      x->channels() != y->channels()) {
    return false;
  }
  return std::memcmp(x->data(), y->data(), sizeof(T) * x->width() * x->height() * x->channels()) ==
         0;
}

struct GigeRig {
  std::shared_ptr<sim::SimWorld> world = testing::SmallWorld();
  sim::SimProjector projector{world,
                              sim::SimDeviceOptions{"sim", testing::kSmallRigPath, "PROJ", {}}};
  std::unique_ptr<sim::SimGigeCamera> gige;

  void Start(const std::string& serial) {
    auto started = sim::SimGigeCamera::Start(world, serial, [this] { return projector.Showing(); });
    ASSERT_TRUE(started) << started.error().message();
    gige = std::move(*started);
  }
};

AravisCameraOptions ById(const std::string& id) {
  AravisCameraOptions options;
  options.driver = "aravis";
  options.id = id;
  options.hardware_trigger_line = "Line0";  // what the fake camera offers
  return options;
}

TEST(AravisCamera, FiveHundredGigeFramesEachTheSceneRenderedForItsPattern) {
  GigeRig rig;
  ASSERT_NO_FATAL_FAILURE(rig.Start("TOILE-GV500"));
  auto opened = AravisCamera::Open(ById(rig.gige->device_id()));
  ASSERT_TRUE(opened) << opened.error().message();
  AravisCamera& camera = **opened;
  EXPECT_EQ(camera.Identity().serial, "TOILE-GV500");
  EXPECT_EQ(camera.Identity().address, "127.0.0.1");
  EXPECT_GT(camera.packet_size(), 500);

  const CameraCapabilities caps = camera.Capabilities();
  EXPECT_EQ(caps.width, 200);
  EXPECT_EQ(caps.height, 160);
  EXPECT_THAT(caps.pixel_formats,
              ::testing::IsSupersetOf({PixelFormat::kMono8, PixelFormat::kMono16}));
  EXPECT_THAT(caps.trigger_modes,
              ::testing::IsSupersetOf({TriggerMode::kSoftware, TriggerMode::kHardware}));
  auto refused = camera.Configure({1e9, 0, PixelFormat::kMono16, TriggerMode::kSoftware});
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("exposure_us"));

  auto applied = camera.Configure({4000, 0, PixelFormat::kMono16, TriggerMode::kSoftware});
  ASSERT_TRUE(applied) << applied.error().message();
  EXPECT_NEAR(applied->exposure_us, 4000, 1);

  const PatternSequence patterns = StripePatterns(*rig.world, 8);
  ASSERT_TRUE(rig.projector.Prepare(patterns, 1s));
  int mismatched = 0, missing = 0, incomplete = 0;
  std::optional<sim::RenderedFrame> first, second;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 500; ++i) {
    const int pattern = i % 8;
    ASSERT_TRUE(rig.projector.Show(pattern, 1s));
    auto frame = camera.Capture(2s);
    ASSERT_TRUE(frame) << "frame " << i << ": " << frame.error().message();
    incomplete += !frame->complete;
    auto rendered = rig.gige->frames().Find(static_cast<uint32_t>(frame->device_frame_id));
    if (!rendered) {
      ++missing;
      continue;
    }
    if (rendered->pattern != pattern || !SameImage<uint16_t>(frame->image, rendered->image))
      ++mismatched;
    if (i == 0)
      first = std::move(rendered);
    else if (i == 1)
      second = std::move(rendered);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto stats = camera.Stats();
  std::printf(
      "500 GigE frames in %.2f s: %d mismatched, %d unknown, %d incomplete; %llu stale dropped, "
      "%llu "
      "timeouts; packet size %d\n",
      seconds, mismatched, missing, incomplete, (unsigned long long)stats.stale_dropped,
      (unsigned long long)stats.timeouts, camera.packet_size());
  EXPECT_EQ(mismatched, 0);
  EXPECT_EQ(missing, 0);
  EXPECT_EQ(incomplete, 0);
  EXPECT_EQ(stats.frames, 500u);
  // The check has teeth: two patterns make two different pictures.
  ASSERT_TRUE(first && second);
  EXPECT_FALSE(SameImage<uint16_t>(first->image, second->image));
}

TEST(AravisCamera, AFrameOfAnEarlierTriggerIsNeverReturnedForALaterOne) {
  GigeRig rig;
  ASSERT_NO_FATAL_FAILURE(rig.Start("TOILE-GVLATE"));
  auto opened = AravisCamera::Open(ById(rig.gige->device_id()));
  ASSERT_TRUE(opened) << opened.error().message();
  AravisCamera& camera = **opened;
  ASSERT_TRUE(camera.Configure({3000, 0, PixelFormat::kMono16, TriggerMode::kSoftware}));
  ASSERT_TRUE(rig.projector.Prepare(StripePatterns(*rig.world, 2), 1s));
  // Frames leave the camera 60 ms after their exposure: a capture that waits 20 ms gives up,
  // and its frame (pattern 0) comes while the next capture (pattern 1) is under way.
  rig.gige->set_latency_ms(60);
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(rig.projector.Show(0, 1s));
    auto early = camera.Capture(20ms);
    ASSERT_FALSE(early);
    EXPECT_EQ(early.error().code(), ErrorCode::kTimeout);
    ASSERT_TRUE(rig.projector.Show(1, 1s));
    auto frame = camera.Capture(2s);
    ASSERT_TRUE(frame) << frame.error().message();
    auto rendered = rig.gige->frames().Find(static_cast<uint32_t>(frame->device_frame_id));
    ASSERT_TRUE(rendered);
    EXPECT_EQ(rendered->pattern, 1) << "the late frame of pattern 0 was returned for pattern 1";
  }
  EXPECT_EQ(camera.Stats().stale_dropped, 4u);
}

TEST(AravisCamera, CameraRemovedMidStreamIsReportedAndReopened) {
  GigeRig rig;
  ASSERT_NO_FATAL_FAILURE(rig.Start("TOILE-GVGONE"));
  AravisCameraOptions options = ById(rig.gige->device_id());
  options.backoff_initial_ms = 50;
  auto opened = AravisCamera::Open(options);
  ASSERT_TRUE(opened) << opened.error().message();
  AravisCamera& camera = **opened;
  ASSERT_TRUE(camera.Configure({3000, 0, PixelFormat::kMono8, TriggerMode::kSoftware}));
  ASSERT_TRUE(rig.projector.Prepare(StripePatterns(*rig.world, 2), 1s));
  ASSERT_TRUE(rig.projector.Show(0, 1s));
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(camera.Capture(2s));

  rig.gige.reset();  // unplugged
  Result<Frame> lost = camera.Capture(500ms);
  for (int i = 0; i < 3 && !lost && lost.error().code() == ErrorCode::kTimeout; ++i)
    lost = camera.Capture(500ms);
  ASSERT_FALSE(lost);
  EXPECT_EQ(lost.error().code(), ErrorCode::kDisconnected) << lost.error().message();
  EXPECT_THAT(lost.error().message(), HasSubstr("TOILE-GVGONE"));
  EXPECT_FALSE(camera.CheckHealth());
  auto absent = camera.Reconnect(300ms);
  ASSERT_FALSE(absent);
  EXPECT_EQ(absent.error().code(), ErrorCode::kDisconnected);

  ASSERT_NO_FATAL_FAILURE(rig.Start("TOILE-GVGONE"));  // plugged back
  ASSERT_TRUE(camera.Reconnect(10s));
  EXPECT_TRUE(camera.CheckHealth());
  EXPECT_EQ(camera.Settings().pixel_format, PixelFormat::kMono8);
  ASSERT_TRUE(rig.projector.Show(1, 1s));
  auto frame = camera.Capture(2s);
  ASSERT_TRUE(frame) << frame.error().message();
  auto rendered = rig.gige->frames().Find(static_cast<uint32_t>(frame->device_frame_id));
  ASSERT_TRUE(rendered);
  EXPECT_EQ(rendered->pattern, 1);
  EXPECT_TRUE(SameImage<uint8_t>(frame->image, rendered->image))
      << "settings re-applied: Mono8 after the reconnect";
  EXPECT_EQ(camera.Stats().reconnects, 1u);
}

TEST(AravisCamera, AbsentCameraNamesWhatWasAskedAndWhatToCheck) {
  auto absent = AravisCamera::Open(ById("Aravis-Fake-NOBODY"));
  ASSERT_FALSE(absent);
  EXPECT_EQ(absent.error().code(), ErrorCode::kNotFound);
  EXPECT_THAT(absent.error().message(), HasSubstr("Aravis-Fake-NOBODY"));
  EXPECT_THAT(absent.error().message(), HasSubstr("arv-tool-0.8"));
  AravisCameraOptions bad = ById("x");
  bad.buffers = 1;
  auto invalid = AravisCamera::Open(bad);
  ASSERT_FALSE(invalid);
  EXPECT_THAT(invalid.error().message(), HasSubstr("buffers"));
}

// An RGGB mosaic of one colour, written by a GigE fake camera whatever it is asked for.
void FillMosaic(ArvBuffer* buffer, void*, guint32, guint32, ArvPixelFormat) {
  size_t size = 0;
  auto* data = static_cast<uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      data[y * w + x] = (y % 2 == 0) ? (x % 2 == 0 ? 200 : 100) : (x % 2 == 0 ? 100 : 50);
}

TEST(AravisCamera, BayerFramesAreDebayeredToRgb) {
  ArvGvFakeCamera* gv = arv_gv_fake_camera_new("lo", "TOILE-BAYER");
  ASSERT_TRUE(gv);
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(gv);
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, 64);
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_HEIGHT, 48);
  arv_fake_camera_set_fill_pattern(fake, FillMosaic, nullptr);
  {
    auto opened = AravisCamera::Open(ById("Aravis-Fake-TOILE-BAYER"));
    ASSERT_TRUE(opened) << opened.error().message();
    ASSERT_TRUE((*opened)->Configure({2000, 0, PixelFormat::kBayerRG8, TriggerMode::kSoftware}));
    auto frame = (*opened)->Capture(3s);
    ASSERT_TRUE(frame) << frame.error().message();
    const auto* rgb = std::get_if<Image<uint8_t>>(&frame->image);
    ASSERT_TRUE(rgb);
    ASSERT_EQ(rgb->channels(), 3);
    for (int y = 2; y < 46; y += 7) {
      for (int x = 2; x < 62; x += 9) {
        EXPECT_EQ((*rgb)(x, y, 0), 200) << x << "," << y;
        EXPECT_EQ((*rgb)(x, y, 1), 100) << x << "," << y;
        EXPECT_EQ((*rgb)(x, y, 2), 50) << x << "," << y;
      }
    }
  }
  g_object_unref(gv);
}

TEST(AravisCamera, InProcessFakeInterfaceFreeRunAndFlush) {
  AravisCameraOptions options = ById("Fake_1");
  options.fake_interface = true;
  options.region = {0, 0, 128, 96};
  auto opened = AravisCamera::Open(options);
  ASSERT_TRUE(opened) << opened.error().message();
  AravisCamera& camera = **opened;
  EXPECT_EQ(camera.Capabilities().width, 128);
  ASSERT_TRUE(camera.Configure({1000, 0, PixelFormat::kMono8, TriggerMode::kFreeRun}));
  auto a = camera.Capture(2s);
  ASSERT_TRUE(a) << a.error().message();
  std::this_thread::sleep_for(200ms);  // free-running frames pile up...
  auto flushed = camera.FlushStale();
  ASSERT_TRUE(flushed);
  EXPECT_GT(*flushed, 0);  // ...and are dropped
  auto b = camera.Capture(2s);
  ASSERT_TRUE(b);
  EXPECT_GT(b->device_frame_id, a->device_frame_id + 1);
  EXPECT_EQ(std::get<Image<uint8_t>>(b->image).width(), 128);
  EXPECT_TRUE(b->complete);
}

}  // namespace
}  // namespace toile::drivers
