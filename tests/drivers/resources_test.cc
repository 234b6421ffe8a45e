// Every driver reopened a thousand times against its peer leaks nothing: the process's open file
// descriptors are the same number before and after. A Modbus arm against toile-sim-arm's server
// over TCP and over a pty pair; a V4L2 camera against the emulated device behind its system-call
// seam (which must also see every descriptor closed); the display projector's window under Xvfb.
// A GigE Vision camera against Aravis' fake camera reopens 25 times here, since each reopen waits
// about a second for Aravis' discovery (TOILE_GIGE_CYCLES=1000 runs the thousand); the
// LightCrafter's libusb side reopens under umockdev (lightcrafter_test.cc).
#include <arv.h>
#include <gtest/gtest.h>

#include <cstdlib>

#include "../core/test_dir.h"
#include "aravis/aravis_camera.h"
#include "display/display_projector.h"
#include "modbus_arm/modbus_arm.h"
#include "open_descriptors.h"
#include "pty_pair.h"
#include "small_world.h"
#include "toile/drivers/sim_arm_server.h"
#include "toile/sim/gige_camera.h"
#include "v4l2/v4l2_camera.h"
#include "v4l2_device.h"
#include "xvfb.h"

namespace toile::drivers {
namespace {

using namespace std::chrono_literals;
using testing::OpenDescriptors;
using testing::SmallWorld;

constexpr int kCycles = 1000;

TEST(Resources, AThousandModbusReconnectsLeakNoDescriptor) {
  SimArmServerOptions server_options;
  server_options.limits = {-180, 180, 0, 90};
  auto server = SimArmServer::ListenTcp(server_options, "127.0.0.1", 0);
  ASSERT_TRUE(server) << server.error().message();
  (*server)->Start();
  ModbusArmOptions options;
  options.driver = "modbus-tcp";
  options.port = (*server)->port();
  options.limits = {-180, 180, 0, 90};
  auto arm = ModbusLightArm::Open(options, {});
  ASSERT_TRUE(arm) << arm.error().message();
  ASSERT_TRUE((*arm)->Reconnect(2000ms));  // the server's side settled
  const size_t before = OpenDescriptors();
  for (int i = 0; i < kCycles; ++i) ASSERT_TRUE((*arm)->Reconnect(2000ms)) << "cycle " << i;
  ASSERT_TRUE((*arm)->GetStatus());
  EXPECT_EQ(OpenDescriptors(), before);
}

TEST(Resources, AThousandModbusRtuReconnectsOverAPtyLeakNoDescriptor) {
  testing::TempDir dir;
  testing::PtyPair pty(dir.path());
  ASSERT_TRUE(pty.ok()) << "socat could not make a pty pair (run scripts/install-deps)";
  SimArmServerOptions server_options;
  server_options.limits = {-180, 180, 0, 90};
  auto server = SimArmServer::OpenRtu(server_options, pty.arm_end().string(), 115200, 'E');
  ASSERT_TRUE(server) << server.error().message();
  (*server)->Start();
  ModbusArmOptions options;
  options.driver = "modbus-rtu";
  options.device = pty.controller_end().string();
  options.baud = 115200;
  options.parity = "E";
  options.limits = {-180, 180, 0, 90};
  auto arm = ModbusLightArm::Open(options, {});
  ASSERT_TRUE(arm) << arm.error().message();
  ASSERT_TRUE((*arm)->Reconnect(2000ms));
  const size_t before = OpenDescriptors();
  for (int i = 0; i < kCycles; ++i) ASSERT_TRUE((*arm)->Reconnect(2000ms)) << "cycle " << i;
  ASSERT_TRUE((*arm)->GetStatus());
  EXPECT_EQ(OpenDescriptors(), before);
}

TEST(Resources, AThousandV4l2ReopensCloseEveryDescriptorAndMapping) {
  auto world = SmallWorld();
  ASSERT_TRUE(world);
  auto device = std::make_shared<sim::EmulatedV4l2Device>(world, sim::EmulatedV4l2Options{},
                                                          [] { return std::optional<int>(); });
  V4l2CameraOptions options;
  options.driver = "v4l2";
  options.device = "/dev/video-sim0";
  auto camera = V4l2Camera::Open(options, device);
  ASSERT_TRUE(camera) << camera.error().message();
  ASSERT_TRUE((*camera)->Capture(2s));
  const size_t before = OpenDescriptors();
  const int mapped = device->mapped_buffers();
  for (int i = 0; i < kCycles; ++i) ASSERT_TRUE((*camera)->Reconnect(2000ms)) << "cycle " << i;
  ASSERT_TRUE((*camera)->Capture(2s));
  EXPECT_EQ(device->open_descriptors(), 1);
  EXPECT_EQ(device->mapped_buffers(), mapped);
  EXPECT_EQ(OpenDescriptors(), before);
}

TEST(Resources, AThousandDisplayWindowReopensLeakNoDescriptor) {
  testing::Xvfb xvfb(128, 96);
  ASSERT_FALSE(xvfb.display().empty()) << "Xvfb did not start (run scripts/install-deps)";
  setenv("DISPLAY", xvfb.display().c_str(), 1);
  DisplayProjectorOptions options;
  options.width = 128;
  options.height = 96;
  auto projector = DisplayProjector::Open(options);
  ASSERT_TRUE(projector) << projector.error().message();
  PatternSequence sequence{"one", {}};
  sequence.patterns.emplace_back(128, 96, 1, uint8_t{200});
  ASSERT_TRUE((*projector)->Prepare(sequence, 5s));
  ASSERT_TRUE((*projector)->Reconnect(5s));
  const size_t before = OpenDescriptors();
  for (int i = 0; i < kCycles; ++i) ASSERT_TRUE((*projector)->Reconnect(5s)) << "cycle " << i;
  ASSERT_TRUE((*projector)->Show(0, 5s));
  EXPECT_EQ(OpenDescriptors(), before);
}

TEST(Resources, GigeReopensLeakNoDescriptor) {
  auto world = SmallWorld();
  ASSERT_TRUE(world);
  auto gige = sim::SimGigeCamera::Start(world, "TOILE-FD", [] { return std::optional<int>(); });
  ASSERT_TRUE(gige) << gige.error().message();
  AravisCameraOptions options;
  options.id = (*gige)->device_id();
  auto camera = AravisCamera::Open(options);
  ASSERT_TRUE(camera) << camera.error().message();
  ASSERT_TRUE((*camera)->Reconnect(5000ms));
  const size_t before = OpenDescriptors();
  const int cycles =
      std::getenv("TOILE_GIGE_CYCLES") ? std::atoi(std::getenv("TOILE_GIGE_CYCLES")) : 25;
  for (int i = 0; i < cycles; ++i) ASSERT_TRUE((*camera)->Reconnect(5000ms)) << "cycle " << i;
  EXPECT_EQ(OpenDescriptors(), before);
}

}  // namespace
}  // namespace toile::drivers
