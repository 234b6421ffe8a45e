// The Modbus light-arm driver against toile-sim-arm, with libmodbus on both sides: loopback TCP,
// and RTU over a socat pty pair.
#include "modbus_arm/modbus_arm.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <thread>

#include "../core/test_dir.h"
#include "pty_pair.h"
#include "toile/core/config.h"
#include "toile/drivers/sim_arm_server.h"

extern char** environ;

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

// A fast arm, so that a thousand moves take seconds.
SimArmServerOptions FastArm() {
  SimArmServerOptions options;
  options.motion = {20000, 400000, 3};
  options.limits = {-180, 180, 0, 90};
  return options;
}

ModbusArmOptions TcpClient(int port) {
  ModbusArmOptions options;
  options.driver = "modbus-tcp";
  options.port = port;
  options.limits = {-180, 180, 0, 90};
  options.response_timeout_ms = 40;
  options.byte_timeout_ms = 20;
  options.poll_interval_ms = 3;
  options.attempts = 6;
  options.backoff_initial_ms = 5;
  options.backoff_max_ms = 100;
  return options;
}

struct TcpRig {
  std::unique_ptr<SimArmServer> server;
  std::unique_ptr<ModbusLightArm> arm;
};

TcpRig StartTcp(SimArmServerOptions server_options = FastArm()) {
  TcpRig rig;
  auto server = SimArmServer::ListenTcp(server_options, "127.0.0.1", 0);
  EXPECT_TRUE(server) << server.error().message();
  if (!server) return rig;
  rig.server = std::move(*server);
  rig.server->Start();
  auto arm = ModbusLightArm::Open(TcpClient(rig.server->port()), {});
  EXPECT_TRUE(arm) << arm.error().message();
  if (arm) rig.arm = std::move(*arm);
  return rig;
}

// Every target of the run is distinct, so the server's log tells which move it came from.
ArmPosition Target(int i) { return {-60 + 0.11 * (i % 1000), 20 + 0.05 * ((i * 37) % 1000)}; }

TEST(ArmRegisterMap, DefaultsAndEtcFileAgreeAndBadMapsAreRefused) {
  ArmRegisterMap defaults;
  ASSERT_TRUE(defaults.Validate());
  auto file =
      LoadConfigFile<ArmRegisterMap>(std::string(TOILE_SOURCE_DIR) + "/etc/arm-registers.yaml");
  ASSERT_TRUE(file) << file.error().message();
  EXPECT_EQ(file->holding.command, defaults.holding.command);
  EXPECT_EQ(file->input.accepted_sequence, defaults.input.accepted_sequence);
  EXPECT_EQ(file->commands.clear_fault, defaults.commands.clear_fault);

  ArmRegisterMap twice = defaults;
  twice.holding.lamp_on = twice.holding.command;
  auto refused = twice.Validate();
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("holding.lamp_on"));
  ArmRegisterMap coarse = defaults;
  coarse.angle_deg_per_count = 0.001;  // 180 degrees would be 180000 counts
  ASSERT_FALSE(coarse.Validate());
  EXPECT_THAT(coarse.Validate().error().message(), HasSubstr("angle_deg_per_count"));

  auto text = ConfigNode::LoadString("unit_id: 1\nholding: {comand: 3}\n", "map.yaml");
  ASSERT_TRUE(text);
  auto typo = ReadConfig<ArmRegisterMap>(*text);
  ASSERT_FALSE(typo);
  EXPECT_THAT(typo.error().message(), HasSubstr("comand"));

  EXPECT_DOUBLE_EQ(defaults.AngleDegrees(*defaults.AngleCounts(-123.45)), -123.45);
  EXPECT_FALSE(defaults.AngleCounts(400));
  EXPECT_FALSE(defaults.IntensityCounts(1.5));
}

TEST(ModbusArm, AbsentArmNamesTheAddressAndWhatToCheck) {
  // A port nothing listens on: bind one, note it, close it.
  auto server = SimArmServer::ListenTcp(FastArm(), "127.0.0.1", 0);
  ASSERT_TRUE(server);
  const int port = (*server)->port();
  server->reset();
  auto arm = ModbusLightArm::Open(TcpClient(port), {});
  ASSERT_FALSE(arm);
  EXPECT_EQ(arm.error().code(), ErrorCode::kDisconnected);
  EXPECT_THAT(arm.error().message(), HasSubstr(fmt::format("127.0.0.1:{}", port)));
  EXPECT_THAT(arm.error().message(), HasSubstr("check that the arm controller is powered"));

  ModbusArmOptions serial = TcpClient(port);
  serial.driver = "modbus-rtu";
  serial.device = "/dev/ttyTOILE-absent";
  auto rtu = ModbusLightArm::Open(serial, {});
  ASSERT_FALSE(rtu);
  EXPECT_THAT(rtu.error().message(), HasSubstr("/dev/ttyTOILE-absent"));
  EXPECT_THAT(rtu.error().message(), HasSubstr("serial adapter"));

  ModbusArmOptions bad = TcpClient(port);
  bad.response_timeout_ms = 0;
  auto invalid = ModbusLightArm::Open(bad, {});
  ASSERT_FALSE(invalid);
  EXPECT_THAT(invalid.error().message(), HasSubstr("response_timeout_ms"));
}

TEST(ModbusArm, HomesMovesLampAndEmergencyStop) {
  TcpRig rig = StartTcp();
  ASSERT_TRUE(rig.arm);
  ModbusLightArm& arm = *rig.arm;

  auto before_home = arm.MoveTo({10, 30}, 1s);
  ASSERT_FALSE(before_home);
  EXPECT_THAT(before_home.error().message(), HasSubstr("not homed"));
  ASSERT_TRUE(arm.Home(2s));
  auto status = arm.GetStatus();
  ASSERT_TRUE(status);
  EXPECT_TRUE(status->homed);
  EXPECT_NEAR(status->position.elevation_deg, 90, 0.01);

  ASSERT_TRUE(arm.MoveTo({-42.5, 33.25}, 2s));
  EXPECT_NEAR(rig.server->Position().azimuth_deg, -42.5, 0.01);
  EXPECT_NEAR(rig.server->Position().elevation_deg, 33.25, 0.01);

  // Limits are enforced before anything is sent.
  const size_t commands = rig.server->Log().size();
  auto outside = arm.MoveTo({0, 95}, 1s);
  ASSERT_FALSE(outside);
  EXPECT_EQ(outside.error().code(), ErrorCode::kInvalidArgument);
  EXPECT_THAT(outside.error().message(), HasSubstr("elevation 95"));
  EXPECT_EQ(rig.server->Log().size(), commands);

  ASSERT_TRUE(arm.SetLamp(true, 0.6));
  status = arm.GetStatus();
  ASSERT_TRUE(status);
  EXPECT_TRUE(status->lamp_on);
  EXPECT_NEAR(status->lamp_intensity, 0.6, 1e-9);

  ASSERT_TRUE(arm.EmergencyStop());
  status = arm.GetStatus();
  ASSERT_TRUE(status);
  EXPECT_TRUE(status->emergency_stopped);
  EXPECT_FALSE(status->lamp_on);
  auto refused = arm.MoveTo({0, 45}, 1s);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("emergency-stopped"));
  ASSERT_TRUE(arm.ClearEmergencyStop());
  ASSERT_TRUE(arm.MoveTo({0, 45}, 2s));

  // The arm acts on a sequence number once: the same command written twice (a retry after a
  // lost reply) moves it once.
  modbus_t* raw = modbus_new_tcp("127.0.0.1", rig.server->port());
  ASSERT_EQ(modbus_connect(raw), 0);
  const ArmRegisterMap map;
  const uint16_t move[] = {*map.AngleCounts(12), *map.AngleCounts(34), 9001,
                           static_cast<uint16_t>(map.commands.move)};
  const size_t logged = rig.server->Log().size();
  ASSERT_EQ(modbus_write_registers(raw, map.holding.target_azimuth, 4, move), 4);
  ASSERT_EQ(modbus_write_registers(raw, map.holding.target_azimuth, 4, move), 4);
  modbus_close(raw);
  modbus_free(raw);
  EXPECT_EQ(rig.server->Log().size(), logged + 1);
  EXPECT_EQ(rig.server->GetStats().duplicates, 1u);
  // The driver goes on with its own sequence numbers.
  auto elsewhere = arm.MoveTo({0, 45}, 2s);
  ASSERT_TRUE(elsewhere) << elsewhere.error().message();

  // A target the arm itself refuses (its limits are narrower than the driver's) is reported
  // with the arm's fault code, and cleared.
  SimArmServerOptions narrow = FastArm();
  narrow.limits = {-90, 90, 10, 90};
  TcpRig second = StartTcp(narrow);
  ASSERT_TRUE(second.arm);
  ASSERT_TRUE(second.arm->Home(2s));
  auto arm_refused = second.arm->MoveTo({120, 45}, 1s);
  ASSERT_FALSE(arm_refused);
  EXPECT_THAT(arm_refused.error().message(), HasSubstr("target outside the arm's limits"));
  ASSERT_TRUE(second.arm->ClearFault());
  ASSERT_TRUE(second.arm->MoveTo({45, 45}, 2s));
}

TEST(ModbusArm, StuckBusyTimesOutAndStopsTheArmAndCancelStops) {
  SimArmServerOptions options = FastArm();
  TcpRig rig = StartTcp(options);
  ASSERT_TRUE(rig.arm);
  ASSERT_TRUE(rig.arm->Home(2s));
  options.faults.stuck_busy = true;
  rig.server->SetFaults(options.faults);
  const auto start = std::chrono::steady_clock::now();
  auto stuck = rig.arm->MoveTo({30, 40}, 300ms);
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_FALSE(stuck);
  EXPECT_EQ(stuck.error().code(), ErrorCode::kTimeout);
  EXPECT_GE(waited, 0.3);
  EXPECT_LT(waited, 1.5);
  ASSERT_FALSE(rig.server->Log().empty());
  EXPECT_EQ(rig.server->Log().back().command, ArmRegisterMap{}.commands.stop);

  std::stop_source cancel;
  std::jthread canceller([&] {
    std::this_thread::sleep_for(100ms);
    cancel.request_stop();
  });
  auto cancelled = rig.arm->MoveTo({-30, 40}, 5s, cancel.get_token());
  ASSERT_FALSE(cancelled);
  EXPECT_EQ(cancelled.error().code(), ErrorCode::kCancelled);
  EXPECT_EQ(rig.server->Log().back().command, ArmRegisterMap{}.commands.stop);
}

// What a run of moves against a faulty arm must show: each move completed or reported failed;
// each completed move executed exactly once; none executed twice; the arm where the last
// completed move left it.
void CheckRun(const SimArmServer& server, const std::vector<bool>& completed, int first_index) {
  std::map<std::pair<long, long>, int> executed;  // target (in counts) -> times executed
  std::map<uint16_t, int> sequences;
  const uint16_t move = ArmRegisterMap{}.commands.move;
  for (const auto& e : server.Log()) {
    ++sequences[e.sequence];
    if (e.command == move && e.accepted) {
      ++executed[{std::lround(e.target.azimuth_deg * 100),
                  std::lround(e.target.elevation_deg * 100)}];
    }
  }
  for (const auto& [sequence, n] : sequences)
    EXPECT_EQ(n, 1) << "sequence " << sequence << " executed " << n << " times";
  int lost = 0, duplicated = 0;
  for (size_t i = 0; i < completed.size(); ++i) {
    const ArmPosition t = Target(first_index + static_cast<int>(i));
    const int n = executed[{std::lround(t.azimuth_deg * 100), std::lround(t.elevation_deg * 100)}];
    if (completed[i] && n != 1) ++lost;
    if (n > 1) ++duplicated;
  }
  EXPECT_EQ(lost, 0);
  EXPECT_EQ(duplicated, 0);
  for (size_t i = completed.size(); i-- > 0;) {
    if (!completed[i]) continue;
    const ArmPosition t = Target(first_index + static_cast<int>(i));
    EXPECT_NEAR(server.Position().azimuth_deg, t.azimuth_deg, 0.011);
    EXPECT_NEAR(server.Position().elevation_deg, t.elevation_deg, 0.011);
    break;
  }
}

TEST(ModbusArm, ThousandMovesWithFivePercentOfRequestsFaulted) {
  SimArmServerOptions options = FastArm();
  TcpRig rig = StartTcp(options);
  ASSERT_TRUE(rig.arm);
  ASSERT_TRUE(rig.arm->Home(2s));
  options.faults = {.rate = 0.05, .seed = 7, .delay_ms = 60};
  rig.server->SetFaults(options.faults);

  std::vector<bool> completed;
  int failed = 0;
  for (int i = 0; i < 1000; ++i) {
    auto moved = rig.arm->MoveTo(Target(i), 2s);
    completed.push_back(static_cast<bool>(moved));
    if (!moved) {
      ++failed;
      EXPECT_THAT(moved.error().message(), HasSubstr("light arm")) << "a failure names the device";
    }
  }
  const auto server = rig.server->GetStats();
  const auto client = rig.arm->Stats();
  std::printf(
      "1000 moves: %d failed; server %llu requests, faults %llu exceptions / %llu delays / %llu "
      "drops, "
      "%llu connections, %llu duplicate commands ignored; driver %llu requests, %llu retries, %llu "
      "timeouts, %llu exceptions, %llu connection errors, %llu reconnects, %llu duplicates "
      "avoided\n",
      failed, (unsigned long long)server.requests, (unsigned long long)server.exceptions,
      (unsigned long long)server.delays, (unsigned long long)server.drops,
      (unsigned long long)server.connections, (unsigned long long)server.duplicates,
      (unsigned long long)client.requests, (unsigned long long)client.retries,
      (unsigned long long)client.timeouts, (unsigned long long)client.exceptions,
      (unsigned long long)client.connection_errors, (unsigned long long)client.reconnects,
      (unsigned long long)client.duplicates_avoided);
  CheckRun(*rig.server, completed, 0);
  // Enough faults were injected to matter, every dropped connection was rebuilt and counted.
  EXPECT_GT(server.exceptions + server.delays + server.drops, 0.03 * server.requests);
  EXPECT_GT(server.drops, 10u);
  EXPECT_EQ(client.reconnects, server.connections - 1);
  EXPECT_GT(client.reconnects, 10u);
  // With six tries a request, 5 % faults leave almost every move completed.
  EXPECT_LE(failed, 10);
}

TEST(ModbusArm, RtuOverAPtyPairWithFaults) {
  testing::TempDir dir;
  testing::PtyPair pty(dir.path());
  ASSERT_TRUE(pty.ok()) << "socat could not make a pty pair (run scripts/install-deps)";
  SimArmServerOptions options = FastArm();
  options.map.unit_id = 17;
  auto server = SimArmServer::OpenRtu(options, pty.arm_end().string(), 115200, 'E');
  ASSERT_TRUE(server) << server.error().message();
  (*server)->Start();

  ModbusArmOptions client = TcpClient(0);
  client.driver = "modbus-rtu";
  client.device = pty.controller_end().string();
  client.baud = 115200;
  client.parity = "E";
  client.response_timeout_ms = 60;
  ArmRegisterMap map;
  map.unit_id = 17;
  auto arm = ModbusLightArm::Open(client, map);
  ASSERT_TRUE(arm) << arm.error().message();
  ASSERT_TRUE((*arm)->Home(2s));

  options.faults = {.rate = 0.05, .seed = 3, .delay_ms = 80};
  (*server)->SetFaults(options.faults);
  std::vector<bool> completed;
  for (int i = 0; i < 200; ++i)
    completed.push_back(static_cast<bool>((*arm)->MoveTo(Target(i), 2s)));
  CheckRun(**server, completed, 0);
  EXPECT_GE(std::count(completed.begin(), completed.end(), true), 197);
  const auto stats = (*arm)->Stats();
  EXPECT_GT(stats.timeouts + stats.exceptions, 0u);

  // A request to another unit on the same line gets no answer.
  ArmRegisterMap other = map;
  other.unit_id = 18;
  (*server)->SetFaults({});
  client.attempts = 1;
  auto nobody = ModbusLightArm::Open(client, other);
  ASSERT_FALSE(nobody);
  EXPECT_THAT(nobody.error().message(), HasSubstr("unit 18"));
}

// The toile-sim-arm program, and the driver opened through the registry from a config file.
TEST(ModbusArm, SimArmProgramServesTheDriverOpenedFromConfig) {
  testing::TempDir dir;
  const std::string program = std::string(TOILE_BINARY_DIR) + "/drivers/toile-sim-arm";
  int out[2];
  ASSERT_EQ(pipe(out), 0);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&actions, out[0]);
  const std::string map = std::string(TOILE_SOURCE_DIR) + "/etc/arm-registers.yaml";
  const char* argv[] = {program.c_str(),  "--tcp",     "127.0.0.1:0",
                        "--register-map", map.c_str(), nullptr};
  pid_t pid = 0;
  const int spawned =
      posix_spawn(&pid, program.c_str(), &actions, nullptr, const_cast<char**>(argv), environ);
  posix_spawn_file_actions_destroy(&actions);
  ASSERT_EQ(spawned, 0);
  close(out[1]);
  FILE* output = fdopen(out[0], "r");
  char line[256] = {};
  ASSERT_TRUE(std::fgets(line, sizeof line, output));
  int port = 0;
  ASSERT_EQ(std::sscanf(line, "toile-sim-arm: listening on 127.0.0.1:%d", &port), 1) << line;

  {
    std::ofstream(dir / "rig.yaml") << fmt::format(
        "arm:\n  driver: modbus-tcp\n  host: 127.0.0.1\n  port: {}\n  register_map: "
        "arm-registers.yaml\n"
        "  limits: {{elevation_min_deg: 5}}\n",
        port);
    std::filesystem::copy_file(map, dir / "arm-registers.yaml");
    auto config = ConfigNode::LoadFile(dir / "rig.yaml");
    ASSERT_TRUE(config);
    DeviceRegistry registry;
    ASSERT_TRUE(RegisterModbusArmDrivers(registry));
    auto arm = registry.CreateLightArm(config->Child("arm"));
    ASSERT_TRUE(arm) << arm.error().message();
    ASSERT_TRUE((*arm)->Home(10s));
    ASSERT_TRUE((*arm)->MoveTo({20, 60}, 10s));  // the program's default speed: 90 deg/s
    auto status = (*arm)->GetStatus();
    ASSERT_TRUE(status);
    EXPECT_NEAR(status->position.azimuth_deg, 20, 0.01);
    auto low = (*arm)->MoveTo({20, 2}, 1s);
    ASSERT_FALSE(low);
    EXPECT_THAT(low.error().message(), HasSubstr("outside the limits [5, 90]"));
  }
  kill(pid, SIGTERM);
  ASSERT_TRUE(std::fgets(line, sizeof line, output));
  EXPECT_THAT(line, HasSubstr("requests"));
  fclose(output);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

}  // namespace
}  // namespace toile::drivers
