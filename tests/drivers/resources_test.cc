// Drivers reopened again and again against their protocol peers leak nothing: the process's
// open file descriptors are the same number before and after (a Modbus TCP arm against
// toile-sim-arm's server, 1,000 times; a GigE Vision camera against Aravis' fake camera, 25
// times here, since each reopen waits about a second for Aravis' discovery: TOILE_GIGE_CYCLES=1000
// runs the thousand).
#include <arv.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "toile/drivers/aravis_camera.h"
#include "toile/drivers/modbus_arm.h"
#include "toile/drivers/sim_arm_server.h"
#include "toile/sim/gige_camera.h"
#include "toile/sim/rig.h"

namespace toile::drivers {
namespace {

using namespace std::chrono_literals;

size_t OpenDescriptors() {
  size_t n = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator("/proc/self/fd"))
    ++n;
  return n;
}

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
  for (int i = 0; i < 1000; ++i) ASSERT_TRUE((*arm)->Reconnect(2000ms)) << "cycle " << i;
  ASSERT_TRUE((*arm)->GetStatus());
  EXPECT_EQ(OpenDescriptors(), before);
}

TEST(Resources, GigeReopensLeakNoDescriptor) {
  auto rig = sim::LoadSimRig(std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml");
  ASSERT_TRUE(rig) << rig.error().message();
  rig->camera.samples_per_pixel = 1;
  auto world = sim::SimWorld::Create(*rig);
  ASSERT_TRUE(world) << world.error().message();
  auto gige = sim::SimGigeCamera::Start(*world, "TOILE-FD", [] { return std::optional<int>(); });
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
