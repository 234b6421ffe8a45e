#include "toile/sim/devices.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

#include "sim_test_util.h"

namespace toile::sim {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

class SimDevicesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto world = SimWorld::Create(testing::SmallRig());
    ASSERT_TRUE(world) << world.error().message();
    world_ = *world;
  }
  SimDeviceOptions Options(SimFaults faults = {}) {
    return {"sim", testing::SmallRigPath(), "T-1", faults};
  }
  std::shared_ptr<SimWorld> world_;
};

TEST_F(SimDevicesTest, CameraSeesWhatTheProjectorShows) {
  SimCamera camera(world_, Options());
  SimProjector projector(world_, Options());
  const auto caps = projector.Capabilities();
  drivers::PatternSequence seq{"halves", {}};
  seq.patterns.emplace_back(caps.width, caps.height, 1, uint8_t(0));
  seq.patterns.emplace_back(caps.width, caps.height, 1, uint8_t(255));
  ASSERT_TRUE(projector.Prepare(seq, 1s));
  ASSERT_TRUE(camera.Configure(
      {4000, 0, drivers::PixelFormat::kBayerRG12, drivers::TriggerMode::kSoftware}));
  double mean[2];
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(projector.Show(i, 1s));
    EXPECT_EQ(projector.Showing(), i);
    auto frame = camera.Capture(5s);
    ASSERT_TRUE(frame) << frame.error().message();
    EXPECT_EQ(frame->sequence, uint64_t(i + 1));
    EXPECT_EQ(frame->bit_depth, 12);
    EXPECT_EQ(frame->settings.exposure_us, 4000);
    const auto& image = std::get<Image<uint16_t>>(frame->image);
    EXPECT_EQ(image.channels(), 3);
    double sum = 0;
    for (uint16_t v : image.values()) sum += v;
    mean[i] = sum / image.size();
  }
  EXPECT_GT(mean[1], 3 * mean[0]);
  EXPECT_FALSE(projector.Show(2, 1s));
  EXPECT_FALSE(
      camera.Configure({1, 0, drivers::PixelFormat::kBayerRG12, drivers::TriggerMode::kSoftware}));
  EXPECT_FALSE(
      camera.Configure({4000, 0, drivers::PixelFormat::kMono12, drivers::TriggerMode::kSoftware}));
}

TEST_F(SimDevicesTest, ArmTakesTimeAndReportsBusyUntilSettled) {
  auto rig = testing::SmallRig();
  rig.arm.speed_deg_s = 200;
  rig.arm.acceleration_deg_s2 = 2000;
  rig.arm.settle_ms = 50;
  auto world = SimWorld::Create(rig, world_->painting());
  ASSERT_TRUE(world);
  SimLightArm arm(*world, Options());
  const auto start = Clock::now();
  world.value()->StartMove({80, 40});  // 50 deg of elevation: 0.35 s at 200 deg/s, plus settling
  auto status = arm.GetStatus();
  ASSERT_TRUE(status);
  EXPECT_TRUE(status->busy);
  ASSERT_TRUE(arm.MoveTo({80, 40}, 5s));
  EXPECT_GT(Clock::now() - start, 300ms);
  status = arm.GetStatus();
  ASSERT_TRUE(status);
  EXPECT_FALSE(status->busy);
  EXPECT_NEAR(status->position.azimuth_deg, 80, 1e-9);
  // A move that cannot finish in time is reported and stopped.
  auto late = arm.MoveTo({-80, 10}, 20ms);
  ASSERT_FALSE(late);
  EXPECT_EQ(late.error().code(), ErrorCode::kTimeout);
}

TEST_F(SimDevicesTest, ArmLimitsAndEmergencyStop) {
  SimLightArm arm(world_, Options());
  auto low = arm.MoveTo({0, 1}, 1s);
  ASSERT_FALSE(low);
  EXPECT_THAT(low.error().message(), HasSubstr("elevation 1 deg is outside the limits"));
  ASSERT_TRUE(arm.SetLamp(true, 0.5));
  ASSERT_TRUE(arm.EmergencyStop());
  auto status = arm.GetStatus();
  ASSERT_TRUE(status);
  EXPECT_TRUE(status->emergency_stopped);
  EXPECT_FALSE(status->lamp_on);
  EXPECT_FALSE(arm.MoveTo({10, 45}, 1s));
  EXPECT_FALSE(arm.SetLamp(true, 1));
  ASSERT_TRUE(arm.ClearEmergencyStop());
  EXPECT_TRUE(arm.MoveTo({10, 45}, 1s));
  EXPECT_FALSE(arm.SetLamp(true, 1.5));
}

TEST_F(SimDevicesTest, CameraFaultsDropTimeOutTearAndDisconnect) {
  SimFaults faults;
  faults.drop_every_n = 3;
  faults.corrupt_every_n = 5;
  SimCamera camera(world_, Options(faults));
  ASSERT_TRUE(camera.Configure(
      {2000, 0, drivers::PixelFormat::kBayerRG8, drivers::TriggerMode::kSoftware}));  // op 1
  auto f2 = camera.Capture(1s);                                                       // op 2
  ASSERT_TRUE(f2);
  EXPECT_TRUE(std::holds_alternative<Image<uint8_t>>(f2->image));
  auto f3 = camera.Capture(30ms);  // op 3: dropped
  ASSERT_FALSE(f3);
  EXPECT_EQ(f3.error().code(), ErrorCode::kTimeout);
  ASSERT_TRUE(camera.Capture(1s));  // op 4
  auto f5 = camera.Capture(1s);     // op 5: torn
  ASSERT_TRUE(f5);
  EXPECT_FALSE(f5->complete);

  SimFaults gone;
  gone.disconnect_after = 2;
  gone.reconnect_after_ms = 150;
  SimCamera flaky(world_, Options(gone));
  ASSERT_TRUE(flaky.CheckHealth());
  auto lost = flaky.Capture(1s);
  ASSERT_FALSE(lost);
  EXPECT_EQ(lost.error().code(), ErrorCode::kDisconnected);
  EXPECT_EQ(flaky.CheckHealth().error().code(), ErrorCode::kDisconnected);
  auto early = flaky.Reconnect(20ms);
  ASSERT_FALSE(early);
  EXPECT_THAT(early.error().message(), HasSubstr("still absent"));
  ASSERT_TRUE(flaky.Reconnect(2s));
  EXPECT_TRUE(flaky.Capture(1s));
}

TEST_F(SimDevicesTest, CancelledCaptureReturnsAtOnce) {
  SimFaults faults;
  faults.timeout_every_n = 1;
  SimCamera camera(world_, Options(faults));
  std::stop_source source;
  std::jthread canceller([&] {
    std::this_thread::sleep_for(50ms);
    source.request_stop();
  });
  const auto start = Clock::now();
  auto frame = camera.Capture(10s, source.get_token());
  ASSERT_FALSE(frame);
  EXPECT_EQ(frame.error().code(), ErrorCode::kCancelled);
  EXPECT_LT(Clock::now() - start, 2s);
}

TEST(SimRegistry, DevicesFromConfigShareOneWorld) {
  drivers::DeviceRegistry registry;
  auto pool = std::make_shared<SimWorldPool>();
  ASSERT_TRUE(RegisterSimDrivers(registry, pool));
  const std::string yaml = fmt::format(
      "camera: {{driver: sim, rig: {0}, serial: C1}}\narm: {{driver: sim, rig: {0}}}\nbad: "
      "{{driver: sim, rig: nowhere.yaml}}\n",
      testing::SmallRigPath());
  auto root = ConfigNode::LoadString(
      yaml, std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/rig-devices.yaml");
  ASSERT_TRUE(root);
  auto camera = registry.CreateCamera(root->Child("camera"));
  ASSERT_TRUE(camera) << camera.error().message();
  auto arm = registry.CreateLightArm(root->Child("arm"));
  ASSERT_TRUE(arm) << arm.error().message();
  EXPECT_EQ((*camera)->Identity().serial, "C1");
  auto bad = registry.CreateCamera(root->Child("bad"));
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error().message(), HasSubstr("bad.rig"));
  EXPECT_THAT(bad.error().message(), HasSubstr("nowhere.yaml"));
}

}  // namespace
}  // namespace toile::sim
