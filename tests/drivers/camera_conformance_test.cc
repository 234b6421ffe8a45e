// The Camera contract, run over every implementation: the simulated camera, aravis against
// Aravis' fake GigE Vision camera on loopback, v4l2 through the emulated V4L2 device, and replay
// of a recorded session. A new camera driver adds its rig to kCameras and gets the contract:
// settings applied and reported (and refused outside its capabilities), each frame the scene
// shown when it was triggered (never a frame of an earlier trigger), a stop request honoured,
// the settings kept across a reconnection.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>

#include "../core/test_dir.h"
#include "aravis/aravis_camera.h"
#include "small_world.h"
#include "toile/acquisition/plan.h"
#include "toile/drivers/registry.h"
#include "toile/drivers/replay.h"
#include "toile/sim/devices.h"
#include "toile/sim/gige_camera.h"
#include "toile/sim/rig.h"
#include "v4l2/v4l2_camera.h"
#include "v4l2_device.h"

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

constexpr double kExposureUs = 4000;

// A camera under test, with the projector that changes what it sees (white is pattern 0, black
// pattern 1 of the prepared sequence) and whatever else it needs kept alive. Destroyed in
// reverse: the camera, then its peer, whose threads ask the projector what it shows, then the
// projector (ThreadSanitizer saw the projector go first, under the fake GigE camera's thread).
struct CameraRig {
  std::shared_ptr<sim::SimWorld> world;
  std::unique_ptr<Projector> projector;
  // The fake GigE camera, the emulated device, the recording: it outlives the camera.
  std::shared_ptr<void> peer;
  std::unique_ptr<Camera> camera;
  PixelFormat format = PixelFormat::kMono8;
};

// The structured-light sequence of the rig's projector: white, black, then the codes.
acquisition::GeometryPatterns Patterns(const sim::SimWorld& world) {
  acquisition::ScanOptions scan;
  scan.phase_steps = 4;
  const auto& p = world.rig().projector.intrinsics;
  return *acquisition::MakeGeometryPatterns(scan, p.width, p.height);
}

Result<CameraRig> SimRig() {
  CameraRig rig;
  rig.world = testing::SmallWorld();
  rig.projector = std::make_unique<sim::SimProjector>(rig.world, testing::SmallRigDevice("PROJ"));
  rig.camera = std::make_unique<sim::SimCamera>(rig.world, testing::SmallRigDevice("CAM"));
  rig.format = rig.camera->Capabilities().pixel_formats.front();
  return rig;
}

Result<CameraRig> AravisRig() {
  CameraRig rig;
  rig.world = testing::SmallWorld();
  auto projector = std::make_unique<sim::SimProjector>(rig.world, testing::SmallRigDevice("PROJ"));
  TOILE_ASSIGN_OR_RETURN(std::unique_ptr<sim::SimGigeCamera> gige,
                         sim::SimGigeCamera::Start(rig.world, "TOILE-GVCONF",
                                                   [p = projector.get()] { return p->Showing(); }));
  AravisCameraOptions options;
  options.driver = "aravis";
  options.id = gige->device_id();
  TOILE_ASSIGN_OR_RETURN(rig.camera, AravisCamera::Open(options));
  rig.peer = std::shared_ptr<sim::SimGigeCamera>(std::move(gige));
  rig.projector = std::move(projector);
  return rig;
}

Result<CameraRig> V4l2Rig() {
  CameraRig rig;
  rig.world = testing::SmallWorld();
  auto projector = std::make_unique<sim::SimProjector>(rig.world, testing::SmallRigDevice("PROJ"));
  auto device = std::make_shared<sim::EmulatedV4l2Device>(
      rig.world, sim::EmulatedV4l2Options{}, [p = projector.get()] { return p->Showing(); });
  V4l2CameraOptions options;
  options.driver = "v4l2";
  options.device = "/dev/video-sim0";
  TOILE_ASSIGN_OR_RETURN(rig.camera, V4l2Camera::Open(options, device));
  rig.peer = device;
  rig.projector = std::move(projector);
  return rig;
}

// A geometry scan of the simulated rig at kExposureUs, recorded and served back.
Result<CameraRig> ReplayRig() {
  auto dir = std::make_shared<testing::TempDir>();
  {
    const std::shared_ptr<sim::SimWorld> world = testing::SmallWorld();
    sim::SimCamera camera(world, testing::SmallRigDevice("CAM"));
    sim::SimProjector projector(world, testing::SmallRigDevice("PROJ"));
    sim::SimLightArm arm(world, testing::SmallRigDevice("ARM"));
    acquisition::ScanOptions scan;
    scan.reflectance = false;
    scan.geometry_exposures_us = {kExposureUs};
    scan.pixel_format = camera.Capabilities().pixel_formats.front();
    const acquisition::GeometryPatterns patterns = Patterns(*world);
    TOILE_ASSIGN_OR_RETURN(RecordingWriter writer,
                           RecordingWriter::Create(dir->path(), StartDoc{}));
    TOILE_RETURN_IF_ERROR(acquisition::RunScan(scan, {camera, projector, arm}, patterns.sequence,
                                               patterns.descriptor, writer));
    TOILE_RETURN_IF_ERROR(writer.Stop(ExitStatus::kSuccess));
  }
  DeviceRegistry registry;
  TOILE_RETURN_IF_ERROR(RegisterReplayDrivers(registry, std::make_shared<ReplaySessionPool>()));
  TOILE_ASSIGN_OR_RETURN(ConfigNode section,
                         ConfigNode::LoadString(fmt::format("{{driver: replay, session: {}}}",
                                                            nlohmann::json(dir->path()).dump()),
                                                "<replay>"));
  CameraRig rig;
  rig.world = testing::SmallWorld();
  TOILE_ASSIGN_OR_RETURN(rig.camera, registry.CreateCamera(section));
  TOILE_ASSIGN_OR_RETURN(rig.projector, registry.CreateProjector(section));
  rig.format = rig.camera->Capabilities().pixel_formats.front();
  rig.peer = dir;
  return rig;
}

struct Implementation {
  const char* name;
  Result<CameraRig> (*make)();
};

const Implementation kCameras[] = {
    {"sim", SimRig}, {"aravis", AravisRig}, {"v4l2", V4l2Rig}, {"replay", ReplayRig}};

double Mean(const AnyImage& image) {
  return std::visit(
      [](const auto& i) {
        double sum = 0;
        const size_t n = size_t(i.width()) * i.height() * i.channels();
        for (size_t k = 0; k < n; ++k) sum += i.data()[k];
        return n ? sum / n : 0.0;
      },
      image);
}

class CameraContract : public ::testing::TestWithParam<Implementation> {
 protected:
  void SetUp() override {
    auto made = GetParam().make();
    ASSERT_TRUE(made) << GetParam().name << ": " << made.error().message();
    rig_ = std::make_unique<CameraRig>(std::move(*made));
    ASSERT_TRUE(rig_->projector->Prepare(Patterns(*rig_->world).sequence, 5s));
  }
  CaptureSettings Wanted() const { return {kExposureUs, 0, rig_->format, TriggerMode::kSoftware}; }
  // The frame of pattern `index`, stale frames flushed first.
  Result<Frame> FrameOf(int index) {
    TOILE_RETURN_IF_ERROR(rig_->projector->Show(index, 2s));
    TOILE_RETURN_IF_ERROR(rig_->camera->FlushStale());
    return rig_->camera->Capture(5s);
  }
  std::unique_ptr<CameraRig> rig_;
};

TEST_P(CameraContract, SettingsAreAppliedReportedAndRefusedOutsideItsCapabilities) {
  Camera& camera = *rig_->camera;
  const CameraCapabilities caps = camera.Capabilities();
  EXPECT_GT(caps.width, 0);
  EXPECT_GT(caps.height, 0);
  auto applied = camera.Configure(Wanted());
  ASSERT_TRUE(applied) << applied.error().message();
  EXPECT_NEAR(applied->exposure_us, kExposureUs, 0.05 * kExposureUs);
  EXPECT_EQ(applied->pixel_format, rig_->format);
  const CaptureSettings reported = camera.Settings();
  EXPECT_EQ(reported.exposure_us, applied->exposure_us);
  EXPECT_EQ(reported.pixel_format, applied->pixel_format);
  EXPECT_EQ(reported.trigger, TriggerMode::kSoftware);

  auto frame = FrameOf(0);
  ASSERT_TRUE(frame) << frame.error().message();
  EXPECT_EQ(std::visit([](const auto& i) { return i.width(); }, frame->image), caps.width);
  EXPECT_EQ(std::visit([](const auto& i) { return i.height(); }, frame->image), caps.height);
  EXPECT_EQ(frame->settings.exposure_us, applied->exposure_us) << "the frame says its exposure";

  CaptureSettings too_long = Wanted();
  too_long.exposure_us = caps.exposure_max_us * 10;
  auto refused = camera.Configure(too_long);
  ASSERT_FALSE(refused) << "an exposure of " << too_long.exposure_us << " us was taken";
  EXPECT_THAT(refused.error().message(), HasSubstr("exposure_us"));
  EXPECT_EQ(camera.Settings().exposure_us, applied->exposure_us) << "a refusal changes nothing";
}

TEST_P(CameraContract, EachFrameIsTheSceneShownWhenItWasTriggered) {
  ASSERT_TRUE(rig_->camera->Configure(Wanted()));
  std::vector<double> white, black;
  uint64_t last = 0;
  for (int round = 0; round < 3; ++round) {
    for (int pattern : {0, 1}) {
      auto frame = FrameOf(pattern);
      ASSERT_TRUE(frame) << frame.error().message();
      EXPECT_GT(frame->sequence, last) << "frames are counted in order";
      last = frame->sequence;
      (pattern == 0 ? white : black).push_back(Mean(frame->image));
    }
  }
  const double contrast = white.front() - black.front();
  ASSERT_GT(contrast, 0) << "the projector's white lights the scene";
  for (size_t k = 0; k < white.size(); ++k) {
    EXPECT_NEAR(white[k], white.front(), 0.2 * contrast) << "white frame " << k;
    EXPECT_NEAR(black[k], black.front(), 0.2 * contrast) << "black frame " << k;
  }
}

TEST_P(CameraContract, AStopRequestedEndsACaptureAsCancelled) {
  ASSERT_TRUE(rig_->camera->Configure(Wanted()));
  ASSERT_TRUE(rig_->projector->Show(0, 2s));
  std::stop_source stop;
  stop.request_stop();
  const auto t0 = std::chrono::steady_clock::now();
  auto frame = rig_->camera->Capture(5s, stop.get_token());
  ASSERT_FALSE(frame);
  EXPECT_EQ(frame.error().code(), ErrorCode::kCancelled) << frame.error().message();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
  EXPECT_TRUE(FrameOf(0)) << "and the camera captures after it";
}

TEST_P(CameraContract, AReconnectedCameraKeepsItsSettings) {
  auto applied = rig_->camera->Configure(Wanted());
  ASSERT_TRUE(applied) << applied.error().message();
  ASSERT_TRUE(rig_->camera->Reconnect(10s));
  EXPECT_TRUE(rig_->camera->CheckHealth());
  EXPECT_EQ(rig_->camera->Settings().exposure_us, applied->exposure_us);
  EXPECT_EQ(rig_->camera->Settings().pixel_format, applied->pixel_format);
  auto frame = FrameOf(0);
  ASSERT_TRUE(frame) << frame.error().message();
  EXPECT_EQ(frame->settings.exposure_us, applied->exposure_us);
}

TEST_P(CameraContract, ItsIdentityNamesItsDriver) {
  const DeviceIdentity id = rig_->camera->Identity();
  EXPECT_EQ(id.driver, GetParam().name);
  EXPECT_THAT(id.Describe("camera"), HasSubstr(GetParam().name));
}

INSTANTIATE_TEST_SUITE_P(Cameras, CameraContract, ::testing::ValuesIn(kCameras),
                         [](const auto& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace toile::drivers
