// The LightArm contract, run over every light arm: the simulated one, modbus-tcp against the
// simulated controller (toile-sim-arm's server) on loopback, and modbus-rtu against it over a
// socat pty pair. A new arm driver adds its rig to kArms and gets the contract: homed, moved and
// reporting where it is; a target outside the limits refused by its axis; the lamp set and
// reported; the emergency stop (halted, lamp off, moves refused until cleared); a stop request
// honoured; a reconnected arm answering.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>

#include "../core/test_dir.h"
#include "modbus_arm/modbus_arm.h"
#include "pty_pair.h"
#include "small_world.h"
#include "toile/drivers/sim_arm_server.h"
#include "toile/sim/devices.h"
#include "toile/sim/rig.h"

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

const ArmLimits kLimits{-180, 180, 0, 90};

// An arm under test, with whatever it talks to kept alive (declared first: it outlives the arm).
struct ArmRig {
  std::shared_ptr<void> peer;
  std::unique_ptr<LightArm> arm;
};

SimArmServerOptions Controller() {
  SimArmServerOptions options;
  options.motion = {20000, 400000, 3};
  options.limits = kLimits;
  return options;
}

ModbusArmOptions Client() {
  ModbusArmOptions options;
  options.limits = kLimits;
  options.response_timeout_ms = 60;
  options.byte_timeout_ms = 20;
  options.poll_interval_ms = 3;
  options.backoff_initial_ms = 5;
  options.backoff_max_ms = 100;
  return options;
}

Result<ArmRig> SimRig() {
  auto rig = sim::LoadSimRig(testing::kSmallRigPath);
  if (!rig) return std::unexpected(rig.error());
  rig->arm.limits = kLimits;
  TOILE_ASSIGN_OR_RETURN(std::shared_ptr<sim::SimWorld> world, sim::SimWorld::Create(*rig));
  ArmRig out;
  out.arm = std::make_unique<sim::SimLightArm>(
      world, sim::SimDeviceOptions{"sim", testing::kSmallRigPath, "ARM", {}});
  out.peer = world;
  return out;
}

Result<ArmRig> TcpRig() {
  TOILE_ASSIGN_OR_RETURN(std::unique_ptr<SimArmServer> server,
                         SimArmServer::ListenTcp(Controller(), "127.0.0.1", 0));
  server->Start();
  ModbusArmOptions client = Client();
  client.driver = "modbus-tcp";
  client.port = server->port();
  ArmRig out;
  TOILE_ASSIGN_OR_RETURN(out.arm, ModbusLightArm::Open(client, {}));
  out.peer = std::shared_ptr<SimArmServer>(std::move(server));
  return out;
}

Result<ArmRig> RtuRig() {
  struct Line {
    testing::TempDir dir;
    testing::PtyPair pty{dir.path()};
    std::unique_ptr<SimArmServer> server;
  };
  auto line = std::make_shared<Line>();
  if (!line->pty.ok())
    return MakeError(ErrorCode::kNotFound,
                     "socat could not make a pty pair (scripts/install-deps)");
  TOILE_ASSIGN_OR_RETURN(
      line->server, SimArmServer::OpenRtu(Controller(), line->pty.arm_end().string(), 115200, 'E'));
  line->server->Start();
  ModbusArmOptions client = Client();
  client.driver = "modbus-rtu";
  client.device = line->pty.controller_end().string();
  client.baud = 115200;
  client.parity = "E";
  ArmRig out;
  TOILE_ASSIGN_OR_RETURN(out.arm, ModbusLightArm::Open(client, {}));
  out.peer = line;
  return out;
}

struct Implementation {
  const char* name;
  const char* driver;
  Result<ArmRig> (*make)();
};

const Implementation kArms[] = {{"sim", "sim", SimRig},
                                {"modbus_tcp", "modbus-tcp", TcpRig},
                                {"modbus_rtu", "modbus-rtu", RtuRig}};

class ArmContract : public ::testing::TestWithParam<Implementation> {
 protected:
  void SetUp() override {
    auto made = GetParam().make();
    ASSERT_TRUE(made) << GetParam().name << ": " << made.error().message();
    rig_ = std::move(*made);
    ASSERT_TRUE(arm().Home(5s));
  }
  LightArm& arm() { return *rig_.arm; }
  ArmRig rig_;
};

TEST_P(ArmContract, ItMovesAndReportsWhereItIs) {
  for (const ArmPosition target : {ArmPosition{30, 40}, ArmPosition{-120, 70}}) {
    ASSERT_TRUE(arm().MoveTo(target, 10s));
    auto status = arm().GetStatus();
    ASSERT_TRUE(status) << status.error().message();
    EXPECT_NEAR(status->position.azimuth_deg, target.azimuth_deg, 0.1);
    EXPECT_NEAR(status->position.elevation_deg, target.elevation_deg, 0.1);
    EXPECT_FALSE(status->busy) << "settled";
    EXPECT_TRUE(status->homed);
    EXPECT_FALSE(status->fault);
  }
}

TEST_P(ArmContract, ATargetOutsideItsLimitsIsRefusedByItsAxis) {
  ASSERT_TRUE(arm().MoveTo({0, 45}, 10s));
  EXPECT_EQ(arm().Limits().elevation_max_deg, kLimits.elevation_max_deg);
  auto refused = arm().MoveTo({0, kLimits.elevation_max_deg + 3}, 10s);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("elevation"));
  auto status = arm().GetStatus();
  ASSERT_TRUE(status);
  EXPECT_NEAR(status->position.elevation_deg, 45, 0.1) << "it did not move";
}

TEST_P(ArmContract, TheLampIsSetAndReported) {
  ASSERT_TRUE(arm().SetLamp(true, 0.5));
  auto on = arm().GetStatus();
  ASSERT_TRUE(on);
  EXPECT_TRUE(on->lamp_on);
  EXPECT_NEAR(on->lamp_intensity, 0.5, 0.01);
  ASSERT_TRUE(arm().SetLamp(false, 0.5));
  auto off = arm().GetStatus();
  ASSERT_TRUE(off);
  EXPECT_FALSE(off->lamp_on);
}

TEST_P(ArmContract, AnEmergencyStopHaltsTurnsTheLampOffAndHoldsUntilCleared) {
  ASSERT_TRUE(arm().SetLamp(true, 1.0));
  ASSERT_TRUE(arm().EmergencyStop());
  auto stopped = arm().GetStatus();
  ASSERT_TRUE(stopped);
  EXPECT_TRUE(stopped->emergency_stopped);
  EXPECT_FALSE(stopped->lamp_on);
  EXPECT_FALSE(arm().MoveTo({10, 30}, 5s)) << "a move while stopped";
  ASSERT_TRUE(arm().ClearEmergencyStop());
  if (auto status = arm().GetStatus(); status && !status->homed) {
    ASSERT_TRUE(arm().Home(5s));
  }
  EXPECT_TRUE(arm().MoveTo({10, 30}, 10s)) << "moves again once cleared";
}

TEST_P(ArmContract, AStopRequestedEndsAMoveAsCancelled) {
  std::stop_source stop;
  stop.request_stop();
  const auto t0 = std::chrono::steady_clock::now();
  auto moved = arm().MoveTo({150, 20}, 10s, stop.get_token());
  ASSERT_FALSE(moved);
  EXPECT_EQ(moved.error().code(), ErrorCode::kCancelled) << moved.error().message();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
}

TEST_P(ArmContract, AReconnectedArmAnswers) {
  ASSERT_TRUE(arm().MoveTo({20, 50}, 10s));
  ASSERT_TRUE(arm().Reconnect(5s));
  EXPECT_TRUE(arm().CheckHealth());
  auto status = arm().GetStatus();
  ASSERT_TRUE(status) << status.error().message();
  EXPECT_NEAR(status->position.azimuth_deg, 20, 0.1);
  EXPECT_EQ(arm().Identity().driver, GetParam().driver);
}

INSTANTIATE_TEST_SUITE_P(Arms, ArmContract, ::testing::ValuesIn(kArms),
                         [](const auto& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace toile::drivers
