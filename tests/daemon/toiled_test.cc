// toiled end to end on the simulated rig: a scan processed into a digital copy; a scan killed
// with SIGKILL and resumed holds the same steps as an uninterrupted one and is processed; SIGTERM
// finishes the frame and aborts; a camera gone for 2 s is waited for; a replayed recording gives
// the same frames and the same products; a scan the disk cannot hold is refused; configuration
// errors name key and line; the processing jobs' pool: bounded, cancellable.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include "../core/test_dir.h"
#include "toile/core/recording.h"
#include "toile/daemon/jobs.h"
#include "toile/daemon/operator.h"
#include "toile/daemon/processing.h"
#include "toile/daemon/service.h"
#include "toile/daemon/session.h"
#include "toile/processing/copy/digital_copy.h"
#include "toile/sim/devices.h"
#include "toile/sim/rig.h"

extern char** environ;

namespace toile::daemon {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

// The plan: one exposure each, and 18 lamp positions (enough for the reflectance fit).
constexpr const char* kPlan =
    "scan:\n"
    "  geometry_exposures_us: [4000]\n"
    "  reflectance_exposures_us: [5000]\n"
    "  phase_steps: 4\n"
    "  rings: [{elevation_deg: 25, count: 8}, {elevation_deg: 50, count: 6, azimuth_offset_deg: "
    "30}, {elevation_deg: 75, count: 4}]\n"
    "storage: {margin_mb: 1}\n";

// The calibration plans on the small rig's targets, short: three board poses, one sphere
// position, every third lamp position.
constexpr const char* kCalibrationPlans =
    "plans:\n"
    "  calibration: {poses: 3, board: {type: charuco, squares_x: 5, squares_y: 4, square_mm: 4, "
    "marker_mm: 3}}\n"
    "  arm: {sphere_positions: 1, sphere_radius_mm: 5, lamp_stride: 3}\n"
    "  radiometry: {series_exposures_us: [2000, 4000, 8000], settings: [0.5, 1], lamp_stride: 3}\n";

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
      << kPlan << extra;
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

std::string FileBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

// The session's products, processed on a pool of one worker.
Result<ProcessingReport> Process(const DaemonConfig& config, const fs::path& session) {
  TOILE_ASSIGN_OR_RETURN(RigCalibration calibration, SessionCalibration(config, session));
  TOILE_ASSIGN_OR_RETURN(ProcessedSession processed,
                         ProcessSessionAndWait(session, calibration, config.processing));
  if (!processed.report) return MakeError(ErrorCode::kInternal, "{}", processed.job.error);
  return std::move(*processed.report);
}

// A finished session's digital copy reads back whole, its reflectance fitted nearly everywhere.
void ExpectAValidCopy(const fs::path& session) {
  const SessionProducts products = SessionProducts::Of(session);
  auto copy = processing::ReadCopy(products.copy);
  ASSERT_TRUE(copy) << copy.error().message();
  EXPECT_GT(copy->manifest.width, 100);
  EXPECT_GT(copy->boxes.size(), 0u) << "the small painting has impasto";
  auto report = ReadFileText(products.report);
  ASSERT_TRUE(report) << report.error().message();
  const auto doc = nlohmann::json::parse(*report);
  EXPECT_GT(doc.at("decode").at("valid_fraction").get<double>(), 0.5);
  EXPECT_GT(doc.at("reflectance").at("fitted").get<double>(),
            0.9 * doc.at("reflectance").at("texels").get<double>());
  for (const char* stage : {"decode", "heightfield", "fuse", "fit", "copy"})
    EXPECT_TRUE(doc.at("seconds").contains(stage)) << stage;
  EXPECT_FALSE(fs::exists(products.root / ".partial")) << "nothing half-made left";
}

TEST(Toiled, ScansAndProcessesIntoADigitalCopy) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  const fs::path session = dir / "session";
  ASSERT_EQ(Wait(StartToiled({"--config", config.string(), "--session", session.string()})), 0);
  ExpectAValidCopy(session);
  EXPECT_TRUE(fs::exists(session / "truth" / "calibration.yaml"))
      << "a simulated camera's session holds the simulator's calibration";

  // Processed again on its own (a newer version): the products are replaced, bit for bit the same
  // where the stages are deterministic.
  const std::string map = FileBytes(SessionProducts::Of(session).map);
  ASSERT_EQ(Wait(StartToiled(
                {"--config", config.string(), "--session", session.string(), "--process-only"})),
            0);
  EXPECT_EQ(FileBytes(SessionProducts::Of(session).map), map);
  ExpectAValidCopy(session);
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
  ExpectAValidCopy(killed);  // complete: processed once its scan was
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
  EXPECT_FALSE(fs::exists(SessionProducts::Of(session).root)) << "an aborted scan is not processed";
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options);
  auto refused = Process(*options, session);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("ended with 'abort'"));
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

  std::ofstream(dir / "replay.yaml") << "devices:\n"
                                     << "  camera: {driver: replay, session: original}\n"
                                     << "  projector: {driver: replay, session: original}\n"
                                     << "  arm: {driver: replay, session: original}\n"
                                     << "calibration: original/truth/calibration.yaml\n"
                                     << kPlan;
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

  // The products of every deterministic stage, byte for byte (the copy's manifest holds its
  // creation time and the fit's report its timings: their textures are compared).
  auto original_report = Process(*options, dir / "original");
  ASSERT_TRUE(original_report) << original_report.error().message();
  auto replayed_report = Process(*replay_options, dir / "replayed");
  ASSERT_TRUE(replayed_report) << replayed_report.error().message();
  const SessionProducts pa = SessionProducts::Of(dir / "original"),
                        pb = SessionProducts::Of(dir / "replayed");
  std::vector<fs::path> compared{"map.exr"};
  for (const char* f : {"heightfield.exr", "surroundings.exr", "relief.json", "canvas_mask.png"})
    compared.push_back(fs::path("heightfield") / f);
  for (const char* f : {"rho_d.exr", "rho_s.exr", "lobe.exr", "fit.exr"})
    compared.push_back(fs::path("reflectance") / f);
  for (const char* f : {"geometry.exr", "rho_d.exr", "rho_s.exr", "lobe.exr"})
    compared.push_back(fs::path("copy") / f);
  for (const fs::path& f : compared) {
    const std::string bytes = FileBytes(pa.root / f);
    EXPECT_FALSE(bytes.empty()) << f;
    EXPECT_TRUE(bytes == FileBytes(pb.root / f)) << f << " differs";
  }
  EXPECT_EQ(original_report->copy->boxes, replayed_report->copy->boxes);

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
  const EmergencyStopReport report = EmergencyStopAll({camera, projector, arm});
  ASSERT_TRUE(report.ok()) << report.Describe();
  EXPECT_THAT(report.Describe(), HasSubstr("arm: halted at"));
  EXPECT_THAT(report.Describe(), HasSubstr("lamp off; projector: black"));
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

// verification.required: a painting is scanned only after a passing, fresh `toile verify`.
TEST(Toiled, AScanWaitsForAPassingRecentVerification) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options);
  options->verification.required = true;
  options->verification.report = (dir / "verify" / "report.json").string();
  auto refused = [&](std::string_view why) {
    auto result = RunSession(*options, {dir / "session", false, config});
    ASSERT_FALSE(result);
    EXPECT_THAT(result.error().message(), HasSubstr(why));
    EXPECT_THAT(result.error().message(), HasSubstr("report.json"));
    EXPECT_FALSE(fs::exists(dir / "session" / std::string(kJournalFileName)));
  };
  refused("no report");
  fs::create_directories(dir / "verify");
  std::ofstream(dir / "verify" / "report.json")
      << R"({"format": "toile-verify", "pass": false, "failures": ["SD +145.2 µm is beyond"]})";
  refused("the rig failed: SD +145.2");
  std::ofstream(dir / "verify" / "report.json") << R"({"format": "toile-verify", "pass": true})";
  fs::last_write_time(dir / "verify" / "report.json",
                      fs::file_time_type::clock::now() - std::chrono::hours(30));
  refused("hours old");
  fs::last_write_time(dir / "verify" / "report.json", fs::file_time_type::clock::now());
  // A fresh pass: the gate opens (the calibration plan is not gated either way).
  EXPECT_TRUE(options->verification.Check());
  options->verification.required = false;
  options->verification.report.clear();
  EXPECT_TRUE(options->Validate());
  options->verification.required = true;
  EXPECT_FALSE(options->Validate());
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

  // A session with no calibration to process it with says what to set.
  auto uncalibrated = SessionCalibration(*options, dir / "typo");
  ASSERT_FALSE(uncalibrated);
  EXPECT_THAT(uncalibrated.error().message(), HasSubstr("set `calibration:`"));
  const fs::path processing = WriteConfig(dir.path(), "", "processing: {jobs: {workers: 0}}\n");
  auto no_workers = LoadDaemonConfig(processing);
  ASSERT_FALSE(no_workers);
  EXPECT_THAT(no_workers.error().message(), HasSubstr("processing.jobs.workers"));
}

// The disk filled by another program mid-scan (a tmpfs of its own, in a mount namespace): the
// session pauses with its journal whole (exit status 2), and once space is made it resumes and
// holds every step once.
TEST(Toiled, ADiskThatFillsMidScanPausesTheSessionWhichResumesOnceSpaceIsMade) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  const fs::path mnt = dir / "disk", out = dir / "out";
  fs::create_directories(mnt);
  fs::create_directories(out);
  const std::string toiled = std::string(TOILE_BINARY_DIR) + "/daemon/toiled";
  const std::string script = fmt::format(
      "mount -t tmpfs -o size=64m none {mnt} || exit 77\n"
      "{toiled} --config {config} --session {mnt}/s --no-process & pid=$!\n"
      "for i in $(seq 600); do n=$(grep -c '\"event\"' {mnt}/s/journal.jsonl 2>/dev/null); "
      "[ \"${{n:-0}}\" -ge 10 ] && break; sleep 0.05; done\n"
      "dd if=/dev/zero of={mnt}/ballast bs=64k 2>/dev/null\n"
      "wait $pid; echo $? > {out}/paused_rc\n"
      "cp -a {mnt}/s {out}/paused\n"
      "rm {mnt}/ballast\n"
      "{toiled} --config {config} --session {mnt}/s --resume --no-process; echo $? > "
      "{out}/resumed_rc\n"
      "cp -a {mnt}/s {out}/resumed\n",
      fmt::arg("mnt", mnt.string()), fmt::arg("toiled", toiled),
      fmt::arg("config", config.string()), fmt::arg("out", out.string()));
  std::ofstream(dir / "full-disk.sh") << script;
  const int status =
      std::system(fmt::format("unshare -rm sh {} > {} 2>&1", (dir / "full-disk.sh").string(),
                              (dir / "log").string())
                      .c_str());
  if (WEXITSTATUS(status) == 77 || !fs::exists(out / "paused_rc"))
    GTEST_SKIP() << "no mount namespace with a tmpfs here: " << FileBytes(dir / "log");
  EXPECT_EQ(FileBytes(out / "paused_rc"), "2\n") << FileBytes(dir / "log");
  auto paused = ReadRecording(out / "paused");
  ASSERT_TRUE(paused) << paused.error().message();
  EXPECT_FALSE(paused->stop) << "paused, not stopped";
  EXPECT_GE(paused->events.size(), 10u);
  for (const auto& e : paused->events)
    if (!e.frame.empty()) {
      EXPECT_TRUE(paused->LoadFrame(e)) << e.step_id << " lost";
    }

  EXPECT_EQ(FileBytes(out / "resumed_rc"), "0\n") << FileBytes(dir / "log");
  auto resumed = ReadRecording(out / "resumed");
  ASSERT_TRUE(resumed) << resumed.error().message();
  ASSERT_TRUE(resumed->stop);
  EXPECT_EQ(resumed->stop->exit_status, ExitStatus::kSuccess);
  std::set<std::string> once;
  for (const auto& e : resumed->events) EXPECT_TRUE(once.insert(e.step_id).second) << e.step_id;
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options);
  ASSERT_TRUE(RunSession(*options, {dir / "reference", false, config}));
  auto reference = ReadRecording(dir / "reference");
  ASSERT_TRUE(reference);
  EXPECT_EQ(Steps(*resumed), Steps(*reference));
}

TEST(Toiled, APausedScanTakesNoFrameUntilResumedAndThenCompletes) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options);
  options->processing.after_scan = false;
  PauseGate pause;
  std::atomic<int> done = 0;
  std::jthread session([&] {
    SessionOptions o{dir / "session", false, config};
    o.pause = &pause;
    auto report = RunSession(*options, o, {}, [&](const acquisition::ScanProgress& p) {
      done = p.done;
      if (p.done == 10) pause.Pause();
    });
    EXPECT_TRUE(report && report->exit == ExitStatus::kSuccess);
  });
  while (done < 10) std::this_thread::sleep_for(5ms);
  const size_t held = JournalLines(dir / "session");
  std::this_thread::sleep_for(600ms);
  EXPECT_TRUE(pause.paused());
  EXPECT_EQ(JournalLines(dir / "session"), held) << "no frame taken while paused";
  EXPECT_EQ(done, 10);
  pause.Resume();
  session.join();
  auto recording = ReadRecording(dir / "session");
  ASSERT_TRUE(recording) << recording.error().message();
  ASSERT_TRUE(recording->stop);
  EXPECT_EQ(recording->stop->exit_status, ExitStatus::kSuccess);
  EXPECT_GT(recording->events.size(), held);
}

TEST(Toiled, CalibrationPlansHaveTheirTargetsPlacedAndNeedSomeoneAtARealRig) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path(), "", kCalibrationPlans);
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options) << options.error().message();
  for (const std::string plan : {"calibration", "radiometry"}) {
    const fs::path session = dir / plan;
    SessionOptions o{session, false, config};
    o.plan = plan;
    auto report = RunSession(*options, o);
    ASSERT_TRUE(report) << report.error().message();
    EXPECT_EQ(report->exit, ExitStatus::kSuccess) << report->reason;
    auto recording = ReadRecording(session);
    ASSERT_TRUE(recording) << recording.error().message();
    EXPECT_EQ(recording->start.plan, plan);
    EXPECT_TRUE(recording->FindStream(plan)) << plan;
  }
  auto calibration = ReadRecording(dir / "calibration");
  ASSERT_TRUE(calibration);
  std::set<int> poses;
  for (const auto& e : calibration->events) poses.insert(e.data.value("pose_index", -1));
  EXPECT_EQ(poses, (std::set<int>{0, 1, 2})) << "the board in each of its poses";

  // The board of the plan must be the one the simulated rig holds.
  auto other_board = *options;
  other_board.plans.calibration.board.squares_x = 9;
  SessionOptions o{dir / "wrong-board", false, config};
  o.plan = "calibration";
  auto refused = RunSession(other_board, o);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("not the simulated rig's board"));

  // On devices that are not simulated, a calibration plan needs someone to move the board.
  std::ofstream(dir / "replay.yaml") << "devices:\n"
                                     << "  camera: {driver: replay, session: calibration}\n"
                                     << "  projector: {driver: replay, session: calibration}\n"
                                     << "  arm: {driver: replay, session: calibration}\n"
                                     << kPlan << kCalibrationPlans;
  auto replay = LoadDaemonConfig(dir / "replay.yaml");
  ASSERT_TRUE(replay) << replay.error().message();
  SessionOptions alone{dir / "alone", false, dir / "replay.yaml"};
  alone.plan = "calibration";
  auto nobody = RunSession(*replay, alone);
  ASSERT_FALSE(nobody);
  EXPECT_THAT(nobody.error().message(), HasSubstr("needs someone at the rig"));
  EXPECT_FALSE(fs::exists(dir / "alone"));

  // Through the service (the control API) a client answers each prompt, and the plan completes.
  Service service(*replay, dir / "replay.yaml", dir / "sessions");
  ASSERT_TRUE(service.StartScan("calibration", "answered"));
  std::set<int> answered;
  for (int i = 0; i < 3000 && service.State()["state"] != "idle"; ++i) {
    const nlohmann::json waiting = service.State().value("operator", nlohmann::json());
    if (waiting.is_null()) {
      std::this_thread::sleep_for(5ms);
      continue;
    }
    EXPECT_EQ(waiting["kind"], "board");
    EXPECT_EQ(waiting["count"], 3);
    const int index = waiting["index"];
    auto stale = service.Continue("answered", "board", index + 1);
    ASSERT_FALSE(stale);
    EXPECT_THAT(stale.error().message(), HasSubstr(fmt::format("board {} waits", index)));
    ASSERT_TRUE(service.Continue("answered", "board", index));
    answered.insert(index);
  }
  service.WaitForScan();
  EXPECT_EQ(answered, (std::set<int>{0, 1, 2}));
  auto session = service.Session("answered");
  ASSERT_TRUE(session) << session.error().message();
  EXPECT_EQ((*session)["state"], "success");
  int waited = 0, placed = 0;
  for (const Event& e : service.events().Since(0, 0ms)) {
    if (e.type != "operator") continue;
    EXPECT_EQ(e.data["session"], "answered");
    waited += e.data["state"] == "waiting";
    placed += e.data["state"] == "placed";
  }
  EXPECT_EQ(waited, 3);
  EXPECT_EQ(placed, 3);
  auto idle = service.Continue("answered", "board", 0);
  ASSERT_FALSE(idle);
  EXPECT_THAT(idle.error().message(), HasSubstr("not scanning"));
}

// A placement waited for is given up, cancelled, when the scan is stopped 100 ms later.
void ExpectCancelledByTheStop(Operator& person, const Placement& placement) {
  std::stop_source stop;
  std::jthread cancel([&] {
    std::this_thread::sleep_for(100ms);
    stop.request_stop();
  });
  auto stopped = person.Place(placement, stop.get_token());
  ASSERT_FALSE(stopped);
  EXPECT_EQ(stopped.error().code(), ErrorCode::kCancelled);
}

// The API's operator publishes the prompt, waits for that placement's continue (not another's),
// and gives up when the scan is stopped.
TEST(Toiled, TheApiOperatorWaitsForItsPlacementsContinueOrTheStop) {
  std::vector<nlohmann::json> published;
  std::mutex published_mutex;
  ApiOperator person([&](const nlohmann::json& e) {
    std::lock_guard lock(published_mutex);
    published.push_back(e);
  });
  EXPECT_TRUE(person.Waiting().is_null());
  auto none = person.Continue("board", 0);
  ASSERT_FALSE(none);
  EXPECT_THAT(none.error().message(), HasSubstr("no placement waits"));
  const Placement sphere{Placement::Kind::kSphere, 2, 4, "put the sphere at position 3 of 4"};
  std::jthread plan([&] { EXPECT_TRUE(person.Place(sphere, {})); });
  while (person.Waiting().is_null()) std::this_thread::sleep_for(1ms);
  EXPECT_EQ(person.Waiting()["prompt"], sphere.prompt);
  EXPECT_EQ(person.Waiting()["kind"], "sphere");
  auto other = person.Continue("board", 2);
  ASSERT_FALSE(other);
  EXPECT_THAT(other.error().message(), HasSubstr("sphere 2 waits (3 of 4"));
  EXPECT_TRUE(person.Continue("sphere", 2));
  plan.join();
  EXPECT_TRUE(person.Waiting().is_null());
  {
    std::lock_guard lock(published_mutex);
    ASSERT_EQ(published.size(), 2u);
    EXPECT_EQ(published[0]["state"], "waiting");
    EXPECT_EQ(published[1]["state"], "placed");
  }

  ExpectCancelledByTheStop(person, sphere);
  EXPECT_TRUE(person.Waiting().is_null());
  std::lock_guard lock(published_mutex);
  EXPECT_EQ(published.back()["state"], "cancelled");
}

// Every registered plan, run as a session under its one name, records the frames it counts
// (the disk estimate and the progress are right) and says whether it is processed into a copy.
TEST(Plans, EveryRegisteredPlanRecordsTheFramesItCountsUnderItsOwnName) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path(), "", kCalibrationPlans);
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options) << options.error().message();
  auto rig = sim::LoadSimRig(dir / "rig.yaml");
  ASSERT_TRUE(rig) << rig.error().message();
  auto patterns = acquisition::MakeGeometryPatterns(options->scan, rig->projector.intrinsics.width,
                                                    rig->projector.intrinsics.height);
  ASSERT_TRUE(patterns) << patterns.error().message();
  std::set<std::string> names;
  for (const acquisition::ScanPlan* plan : acquisition::Plans()) {
    const std::string name(plan->name());
    EXPECT_TRUE(names.insert(name).second) << "two plans named " << name;
    auto found = acquisition::FindPlan(name);
    ASSERT_TRUE(found && *found == plan) << name;
    SessionOptions o{dir / name, false, config, name};
    int total = -1;
    auto report =
        RunSession(*options, o, {}, [&](const acquisition::ScanProgress& p) { total = p.total; });
    ASSERT_TRUE(report) << name << ": " << report.error().message();
    EXPECT_EQ(report->exit, ExitStatus::kSuccess) << name << ": " << report->reason;
    EXPECT_EQ(report->plan, name);
    auto recording = ReadRecording(dir / name);
    ASSERT_TRUE(recording) << recording.error().message();
    EXPECT_EQ(recording->start.plan, name);
    const int counted = plan->FrameCount(options->plan_inputs(), patterns->size());
    EXPECT_EQ(int(recording->events.size()), counted) << name << ": the frames it counted";
    EXPECT_EQ(total, counted) << name << ": the progress's total";
  }
  EXPECT_TRUE((*acquisition::FindPlan("standard"))->makes_a_copy());
  EXPECT_TRUE((*acquisition::FindPlan("geometry"))->makes_a_copy());
  EXPECT_FALSE((*acquisition::FindPlan("calibration"))->makes_a_copy());
  EXPECT_TRUE((*acquisition::FindPlan("arm"))->needs_operator());
  auto unknown = acquisition::FindPlan("everything");
  ASSERT_FALSE(unknown);
  EXPECT_THAT(unknown.error().message(), HasSubstr("standard, geometry, reflectance"));
}

// A session recorded when the standard plan was called "geometry+reflectance" resumes as the
// standard plan.
TEST(Plans, TheStandardPlansEarlierNameStillResumes) {
  auto found = acquisition::FindPlan("geometry+reflectance");
  ASSERT_TRUE(found);
  EXPECT_EQ((*found)->name(), "standard");
}

// `toile sim scan --resume` where there is no session refuses, and starts nothing.
TEST(Toiled, SimScanResumeWhereThereIsNoSessionIsRefused) {
  testing::TempDir dir;
  const std::string command = fmt::format(
      "{}/daemon/toile sim scan --config {}/tests/sim/data/small-rig.yaml --out {} --resume > {} "
      "2>&1",
      TOILE_BINARY_DIR, TOILE_SOURCE_DIR, (dir / "typo").string(), (dir / "log").string());
  const int status = std::system(command.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1);
  EXPECT_THAT(FileBytes(dir / "log"), HasSubstr("no session to resume"));
  EXPECT_FALSE(fs::exists(dir / "typo"));
}

TEST(Toiled, TheTerminalOperatorWaitsForEnterAndNamesAClosedInput) {
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  std::FILE* out = std::tmpfile();
  TerminalOperator person(fds[0], out);
  const Placement board{Placement::Kind::kBoard, 1, 12, "put the board in pose 2 of 12"};
  std::jthread enter([&] {
    std::this_thread::sleep_for(200ms);
    ASSERT_EQ(write(fds[1], "\n", 1), 1);
  });
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(person.Place(board, {}));
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 150ms) << "it waited for Enter";
  enter.join();
  std::rewind(out);
  char prompt[256] = {};
  ASSERT_GT(std::fread(prompt, 1, sizeof prompt - 1, out), 0u);
  EXPECT_THAT(prompt, HasSubstr("pose 2 of 12"));

  ExpectCancelledByTheStop(person, board);

  close(fds[1]);
  auto closed = person.Place(board, {});
  ASSERT_FALSE(closed);
  EXPECT_THAT(closed.error().message(), HasSubstr("standard input is closed"));
  close(fds[0]);
  std::fclose(out);
}

TEST(Jobs, TheQueueIsBoundedAndJobsAreCancelledQueuedOrRunning) {
  std::vector<JobInfo> seen;
  std::mutex seen_mutex;
  JobPool pool({.workers = 1, .max_pending = 1}, [&](const JobInfo& info) {
    std::lock_guard lock(seen_mutex);
    seen.push_back(info);
  });
  std::atomic<bool> started = false;
  // Runs until cancelled, reporting its stage and progress.
  auto running = pool.Submit("runs", [&](JobContext& context) -> Status {
    context.BeginStage("waiting", 1, 1);
    started = true;
    for (int i = 0; !context.stop().stop_requested(); ++i) {
      context.Progress(i % 100, 100);
      std::this_thread::sleep_for(1ms);
    }
    return MakeError(ErrorCode::kCancelled, "cancelled");
  });
  ASSERT_TRUE(running);
  while (!started) std::this_thread::sleep_for(1ms);
  auto queued = pool.Submit("waits", [](JobContext&) { return Ok(); });
  ASSERT_TRUE(queued);
  auto refused = pool.Submit("refused", [](JobContext&) { return Ok(); });
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code(), ErrorCode::kBusy);
  EXPECT_THAT(refused.error().message(), HasSubstr("max_pending"));

  auto info = pool.Info(*running);
  ASSERT_TRUE(info);
  EXPECT_EQ(info->state, JobState::kRunning);
  EXPECT_EQ(info->stage, "waiting");
  ASSERT_TRUE(pool.Cancel(*queued));
  EXPECT_EQ(pool.Info(*queued)->state, JobState::kCancelled);
  ASSERT_TRUE(pool.Cancel(*running));
  auto ended = pool.Wait(*running);
  ASSERT_TRUE(ended);
  EXPECT_EQ(ended->state, JobState::kCancelled);
  EXPECT_GT(ended->seconds, 0);

  // A job that fails or throws is failed with its reason; the worker goes on.
  auto fails = pool.Submit(
      "fails", [](JobContext&) -> Status { return MakeError(ErrorCode::kIo, "disk gone"); });
  ASSERT_TRUE(fails);
  EXPECT_EQ(pool.Wait(*fails)->error, "disk gone");
  auto throws =
      pool.Submit("throws", [](JobContext&) -> Status { throw std::runtime_error("a bug"); });
  ASSERT_TRUE(throws);
  EXPECT_THAT(pool.Wait(*throws)->error, HasSubstr("a bug"));
  EXPECT_EQ(pool.Wait(*throws)->state, JobState::kFailed);
  EXPECT_EQ(pool.Info(12345).error().code(), ErrorCode::kNotFound);
  EXPECT_EQ(pool.Cancel(12345).error().code(), ErrorCode::kNotFound);
  std::lock_guard lock(seen_mutex);
  EXPECT_TRUE(std::any_of(seen.begin(), seen.end(), [](const JobInfo& i) {
    return i.total == 100;
  })) << "progress reached the listener";
}

TEST(Jobs, ProcessingCancelledMidFitLeavesNoHalfProductAndRunsAgain) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  auto options = LoadDaemonConfig(config);
  ASSERT_TRUE(options);
  ASSERT_TRUE(RunSession(*options, {dir / "session", false, config}));
  auto calibration = SessionCalibration(*options, dir / "session");
  ASSERT_TRUE(calibration) << calibration.error().message();
  std::atomic<uint64_t> cancel_id = 0;
  JobPool* pool_ptr = nullptr;
  JobPool pool(options->processing.jobs, [&](const JobInfo& info) {
    if (info.stage == "fit" && info.done > 2 && cancel_id == 0) {
      cancel_id = info.id;
      (void)pool_ptr->Cancel(info.id);
    }
  });
  pool_ptr = &pool;
  auto job = pool.Submit("process", [&](JobContext& context) -> Status {
    TOILE_ASSIGN_OR_RETURN(
        auto report, ProcessSession(dir / "session", *calibration, options->processing, context));
    return Ok();
  });
  ASSERT_TRUE(job);
  auto ended = pool.Wait(*job);
  ASSERT_TRUE(ended);
  EXPECT_EQ(ended->state, JobState::kCancelled) << ended->error;
  EXPECT_EQ(ended->stage, "fit");
  const SessionProducts products = SessionProducts::Of(dir / "session");
  EXPECT_TRUE(fs::exists(products.heightfield / "heightfield.exr"));
  EXPECT_FALSE(fs::exists(products.reflectance)) << "no half-written reflectance";
  EXPECT_FALSE(fs::exists(products.copy));

  auto again = Process(*options, dir / "session");
  ASSERT_TRUE(again) << again.error().message();
  ExpectAValidCopy(dir / "session");
}

}  // namespace
}  // namespace toile::daemon
