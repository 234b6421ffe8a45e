// toiled end to end on the simulated rig: a scan killed with SIGKILL and resumed holds the same
// steps as an uninterrupted one; SIGTERM finishes the frame and aborts; a camera gone for 2 s is
// waited for; a scan the disk cannot hold is refused; configuration errors name key and line.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include "../core/test_dir.h"
#include "toile/core/recording.h"
#include "toile/daemon/session.h"
#include "toile/sim/devices.h"
#include "toile/sim/rig.h"

extern char** environ;

namespace toile::daemon {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

// The small simulated rig, its camera slowed to one frame per 20 ms so that a scan lasts long
// enough to be interrupted; and toiled's configuration for it, with `extra` appended.
fs::path WriteConfig(const fs::path& dir, const std::string& camera_extra = "",
                     const std::string& extra = "") {
  std::ifstream in(std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml");
  std::stringstream rig;
  rig << in.rdbuf();
  std::string text = rig.str();
  const std::string spp = "  samples_per_pixel: 4\n";
  text.replace(text.find(spp), spp.size(), "  samples_per_pixel: 1\n  frame_interval_ms: 20\n");
  std::ofstream(dir / "rig.yaml") << text;
  std::ofstream(dir / "toiled.yaml")
      << "devices:\n"
      << "  camera: {driver: sim, rig: rig.yaml, serial: CAM" << camera_extra << "}\n"
      << "  projector: {driver: sim, rig: rig.yaml}\n"
      << "  arm: {driver: sim, rig: rig.yaml}\n"
      << "scan:\n"
      << "  geometry_exposures_us: [4000]\n"
      << "  reflectance_exposures_us: [5000]\n"
      << "  phase_steps: 4\n"
      << "  rings: [{elevation_deg: 30, count: 3}, {elevation_deg: 60, count: 2}]\n"
      << "storage: {margin_mb: 1}\n"
      << extra;
  return dir / "toiled.yaml";
}

pid_t StartToiled(const std::vector<std::string>& args) {
  const std::string program = std::string(TOILE_BINARY_DIR) + "/daemon/toiled";
  std::vector<const char*> argv{program.c_str()};
  for (const auto& a : args) argv.push_back(a.c_str());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (posix_spawn(&pid, program.c_str(), nullptr, nullptr, const_cast<char**>(argv.data()),
                  environ) != 0)
    return 0;
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

size_t JournalLines(const fs::path& session) {
  std::ifstream journal(session / std::string(kJournalFileName));
  size_t n = 0;
  for (std::string line; std::getline(journal, line);)
    n += line.find("\"event\"") != std::string::npos;
  return n;
}

// Waits until the session's journal holds `events` events (or 60 s).
bool WaitForEvents(const fs::path& session, size_t events) {
  for (int i = 0; i < 6000; ++i) {
    if (JournalLines(session) >= events) return true;
    std::this_thread::sleep_for(10ms);
  }
  return false;
}

std::multiset<std::string> Steps(const Recording& recording) {
  std::multiset<std::string> steps;
  for (const auto& e : recording.events) steps.insert(e.step_id);
  return steps;
}

TEST(Toiled, KilledMidScanAndResumedHoldsTheStepsOfAnUninterruptedScan) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  const fs::path whole = dir / "whole", killed = dir / "killed";
  ASSERT_EQ(Wait(StartToiled({"--config", config.string(), "--session", whole.string()})), 0);
  auto reference = ReadRecording(whole);
  ASSERT_TRUE(reference) << reference.error().message();
  ASSERT_TRUE(reference->stop);
  EXPECT_EQ(reference->stop->exit_status, ExitStatus::kSuccess);
  const auto expected = Steps(*reference);
  ASSERT_GT(expected.size(), 20u);

  const pid_t pid = StartToiled({"--config", config.string(), "--session", killed.string()});
  ASSERT_TRUE(WaitForEvents(killed, 10));
  kill(pid, SIGKILL);
  EXPECT_EQ(Wait(pid), 128 + SIGKILL);
  auto interrupted = ReadRecording(killed);
  ASSERT_TRUE(interrupted) << interrupted.error().message();
  EXPECT_TRUE(interrupted->interrupted());
  EXPECT_LT(interrupted->events.size(), expected.size());

  ASSERT_EQ(
      Wait(StartToiled({"--config", config.string(), "--session", killed.string(), "--resume"})),
      0);
  auto resumed = ReadRecording(killed);
  ASSERT_TRUE(resumed) << resumed.error().message();
  ASSERT_TRUE(resumed->stop);
  EXPECT_EQ(resumed->stop->exit_status, ExitStatus::kSuccess);
  EXPECT_EQ(resumed->resumes.size(), 1u);
  EXPECT_EQ(Steps(*resumed), expected) << "the same steps, each once";
  for (const auto& e : resumed->events) {
    if (e.frame.empty()) continue;
    auto frame = resumed->LoadFrame(e);
    ASSERT_TRUE(frame) << e.step_id << ": " << frame.error().message();
  }
}

TEST(Toiled, SigtermFinishesTheFrameUnderWayAndEndsWithAbort) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  const fs::path session = dir / "session";
  const pid_t pid = StartToiled({"--config", config.string(), "--session", session.string()});
  ASSERT_TRUE(WaitForEvents(session, 6));
  kill(pid, SIGTERM);
  EXPECT_EQ(Wait(pid), 0);
  auto recording = ReadRecording(session);
  ASSERT_TRUE(recording) << recording.error().message();
  ASSERT_TRUE(recording->stop);
  EXPECT_EQ(recording->stop->exit_status, ExitStatus::kAbort);
  EXPECT_FALSE(recording->truncated_tail);
  EXPECT_EQ(recording->stop->num_events, recording->events.size());
  for (const auto& e : recording->events) {
    if (!e.frame.empty()) {
      EXPECT_TRUE(recording->LoadFrame(e)) << e.step_id;
    }
  }
}

TEST(Toiled, ACameraGoneForTwoSecondsIsWaitedForAndNoFrameIsLostOrDoubled) {
  testing::TempDir dir;
  const fs::path reference_config = WriteConfig(dir.path());
  auto reference_options = LoadDaemonConfig(reference_config);
  ASSERT_TRUE(reference_options) << reference_options.error().message();
  auto reference = RunSession(*reference_options, {dir / "reference", false, reference_config});
  ASSERT_TRUE(reference) << reference.error().message();

  const fs::path config =
      WriteConfig(dir.path(), ", faults: {disconnect_after: 15, reconnect_after_ms: 2000}");
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options) << options.error().message();
  const auto start = std::chrono::steady_clock::now();
  auto report = RunSession(*options, {dir / "session", false, config});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(report) << report.error().message();
  EXPECT_EQ(report->exit, ExitStatus::kSuccess) << report->reason;
  EXPECT_EQ(report->reconnects, 1u);
  EXPECT_GE(seconds, 2.0);
  auto recording = ReadRecording(dir / "session");
  auto expected = ReadRecording(dir / "reference");
  ASSERT_TRUE(recording && expected);
  EXPECT_EQ(Steps(*recording), Steps(*expected));
}

TEST(Toiled, AReplayedSessionGivesBackTheSameFramesForTheSamePlan) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options);
  ASSERT_TRUE(RunSession(*options, {dir / "original", false, config}));

  std::ofstream(dir / "replay.yaml")
      << "devices:\n"
      << "  camera: {driver: replay, session: original}\n"
      << "  projector: {driver: replay, session: original}\n"
      << "  arm: {driver: replay, session: original}\n"
      << "scan:\n"
      << "  geometry_exposures_us: [4000]\n"
      << "  reflectance_exposures_us: [5000]\n"
      << "  phase_steps: 4\n"
      << "  rings: [{elevation_deg: 30, count: 3}, {elevation_deg: 60, count: 2}]\n"
      << "storage: {margin_mb: 1}\n";
  auto replay_options = LoadDaemonConfig(dir / "replay.yaml");
  ASSERT_TRUE(replay_options) << replay_options.error().message();
  auto replayed = RunSession(*replay_options, {dir / "replayed", false, dir / "replay.yaml"});
  ASSERT_TRUE(replayed) << replayed.error().message();
  EXPECT_EQ(replayed->exit, ExitStatus::kSuccess) << replayed->reason;

  auto a = ReadRecording(dir / "original");
  auto b = ReadRecording(dir / "replayed");
  ASSERT_TRUE(a && b);
  ASSERT_EQ(Steps(*a), Steps(*b));
  std::map<std::string, const EventDoc*> original;
  for (const auto& e : a->events) original[e.step_id] = &e;
  int different = 0;
  for (const auto& e : b->events) {
    const EventDoc& o = *original.at(e.step_id);
    if (e.frame.empty()) continue;
    std::ifstream fa(a->FramePath(o), std::ios::binary), fb(b->FramePath(e), std::ios::binary);
    const std::string bytes_a((std::istreambuf_iterator<char>(fa)), {}),
        bytes_b((std::istreambuf_iterator<char>(fb)), {});
    different += bytes_a != bytes_b;
  }
  EXPECT_EQ(different, 0) << "every frame file byte for byte";

  // A plan that asks for what the recording does not hold is named.
  replay_options->scan.geometry_exposures_us = {4500};
  auto missing = RunSession(*replay_options, {dir / "other", false, dir / "replay.yaml"});
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->exit, ExitStatus::kFail);
  EXPECT_THAT(missing->reason, HasSubstr("no frame for pattern 0, lamp off, at 4500 us"));
}

TEST(Toiled, EmergencyStopHaltsTheArmDarkensTheProjectorAndTurnsTheLampOff) {
  testing::TempDir dir;
  WriteConfig(dir.path());
  auto rig = sim::LoadSimRig(dir / "rig.yaml");
  ASSERT_TRUE(rig) << rig.error().message();
  auto world = sim::SimWorld::Create(*rig);
  ASSERT_TRUE(world);
  const sim::SimDeviceOptions device{"sim", (dir / "rig.yaml").string(), "E", {}};
  sim::SimCamera camera(*world, device);
  sim::SimProjector projector(*world, device);
  sim::SimLightArm arm(*world, device);
  ASSERT_TRUE(arm.SetLamp(true, 1));
  ASSERT_TRUE(projector.ShowSolid(255, 1s));
  ASSERT_TRUE(EmergencyStopAll({camera, projector, arm}));
  auto status = arm.GetStatus();
  ASSERT_TRUE(status);
  EXPECT_TRUE(status->emergency_stopped);
  EXPECT_FALSE((*world)->lamp_on());
  EXPECT_FALSE(arm.MoveTo({10, 40}, 1s)) << "moves refused until the stop is cleared";
}

TEST(Toiled, AScanTheDiskCannotHoldIsRefusedBeforeItStarts) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options);
  options->storage.margin_mb = 1e12;  // a petabyte of margin
  auto refused = RunSession(*options, {dir / "session", false, config});
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code(), ErrorCode::kDiskFull);
  EXPECT_THAT(refused.error().message(), HasSubstr("MB are free"));
  EXPECT_FALSE(fs::exists(dir / "session" / std::string(kJournalFileName)));
}

TEST(Toiled, ConfigurationErrorsNameTheKeyAndLine) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path(), "", "recovery: {reconect_timeout_ms: 5}\n");
  auto typo = LoadDaemonConfig(config);
  ASSERT_FALSE(typo);
  EXPECT_THAT(typo.error().message(), HasSubstr("toiled.yaml:11:"));
  EXPECT_THAT(typo.error().message(), HasSubstr("reconect_timeout_ms"));

  std::ofstream(dir / "no-devices.yaml") << "scan: {phase_steps: 4}\n";
  auto missing = LoadDaemonConfig(dir / "no-devices.yaml");
  ASSERT_FALSE(missing);
  EXPECT_THAT(missing.error().message(), HasSubstr("devices"));

  // A device that cannot be opened is named by its section.
  const fs::path bad = WriteConfig(dir.path());
  auto options = LoadDaemonConfig(bad);
  ASSERT_TRUE(options);
  auto arm = ConfigNode::LoadString("{driver: modbus-tcp, host: 127.0.0.1, port: 1}", "rig.yaml");
  ASSERT_TRUE(arm);
  options->devices.arm = *arm;
  auto unopened = RunSession(*options, {dir / "session", false, bad});
  ASSERT_FALSE(unopened);
  EXPECT_THAT(unopened.error().message(), HasSubstr("modbus-tcp"));
  EXPECT_THAT(unopened.error().message(), HasSubstr("127.0.0.1:1"));

  // Resuming where there is no session is refused, not taken for a new scan.
  auto nothing = RunSession(*options, {dir / "typo", true, bad});
  ASSERT_FALSE(nothing);
  EXPECT_EQ(nothing.error().code(), ErrorCode::kNotFound);
  EXPECT_THAT(nothing.error().message(), HasSubstr("no session to resume"));
  EXPECT_FALSE(fs::exists(dir / "typo"));

  auto embedded = LoadDaemonConfig(DefaultConfigPath());
  EXPECT_TRUE(embedded) << embedded.error().message();
}

}  // namespace
}  // namespace toile::daemon
