// A small simulated scan killed with SIGKILL at random moments, resumed after each, until it
// completes: nothing lost, nothing duplicated — the steps of an uninterrupted scan, each once,
// in order, every frame whole. TOILE_CRASH_KILLS sets how many kills (12 here; make crash runs
// 100).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>

#include <csignal>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "../core/test_dir.h"
#include "small_rig.h"
#include "toile/core/recording.h"

namespace toile::daemon {
namespace {

namespace fs = std::filesystem;

fs::path WriteConfig(const fs::path& dir) {
  testing::SmallRig rig;
  rig.frame_interval_ms = 20;
  rig.rings = "[{elevation_deg: 40, count: 8}]";
  rig.extra = "processing: {after_scan: false}\n";
  return testing::WriteSmallRig(dir, rig);
}

pid_t Start(const fs::path& config, const fs::path& session, bool resume) {
  return testing::SpawnSessionToiled(config, session, resume);
}

int Wait(pid_t pid) { return testing::WaitExit(pid); }

TEST(Crash, KilledAtRandomMomentsAndResumedLosesAndDuplicatesNothing) {
  const char* wanted = std::getenv("TOILE_CRASH_KILLS");
  const int kills = wanted ? std::atoi(wanted) : 12;
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  const auto started = std::chrono::steady_clock::now();
  ASSERT_EQ(Wait(Start(config, dir / "reference", false)), 0);
  const auto scan_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                           std::chrono::steady_clock::now() - started)
                           .count();
  auto reference = ReadRecording(dir / "reference");
  ASSERT_TRUE(reference) << reference.error().message();
  std::vector<std::string> expected;
  for (const auto& e : reference->events) expected.push_back(e.step_id);

  // Moments anywhere from the start (devices opening, the session's first lines) to past the
  // end of a whole scan, drawn from a fixed seed.
  std::mt19937 random(2026);
  std::uniform_int_distribution<int> moment(0, int(scan_ms));
  const fs::path session = dir / "killed";
  int killed = 0, completed_early = 0;
  for (int k = 0; k < kills; ++k) {
    const bool resume = fs::exists(session / std::string(kJournalFileName));
    const pid_t pid = Start(config, session, resume);
    ASSERT_GT(pid, 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(moment(random)));
    kill(pid, SIGKILL);
    const int status = Wait(pid);
    killed += status == 128 + SIGKILL;
    auto read = ReadRecording(session);
    if (!read) {
      // Killed before the journal's first line: nothing was recorded, start again.
      EXPECT_FALSE(fs::exists(session / "frames") && !fs::is_empty(session / "frames"))
          << "frames without a journal: " << read.error().message();
      fs::remove_all(session);
      continue;
    }
    for (const auto& e : read->events) {
      if (e.frame.empty()) continue;
      EXPECT_TRUE(read->LoadFrame(e)) << "kill " << k << ": the frame of " << e.step_id;
    }
    if (read->stop) {  // it finished before the kill: start a new one
      ++completed_early;
      EXPECT_EQ(read->events.size(), expected.size());
      fs::remove_all(session);
    }
  }
  const bool resume = fs::exists(session / std::string(kJournalFileName));
  ASSERT_EQ(Wait(Start(config, session, resume)), 0);
  auto resumed = ReadRecording(session);
  ASSERT_TRUE(resumed) << resumed.error().message();
  ASSERT_TRUE(resumed->stop);
  EXPECT_EQ(resumed->stop->exit_status, ExitStatus::kSuccess);
  std::vector<std::string> steps;
  for (const auto& e : resumed->events) steps.push_back(e.step_id);
  EXPECT_EQ(steps, expected) << "every step once, in order";
  for (const auto& e : resumed->events) {
    if (!e.frame.empty()) {
      EXPECT_TRUE(resumed->LoadFrame(e)) << e.step_id;
    }
  }
  for (const auto& entry : fs::recursive_directory_iterator(session))
    EXPECT_NE(entry.path().extension(), ".tmp") << entry.path();
  EXPECT_GE(killed, kills / 2) << "most kills landed while toiled ran";
  std::printf("%d kills (%d landed, %d after the scan had ended), %zu resumes in the journal\n",
              kills, killed, completed_early, resumed->resumes.size());
}

}  // namespace
}  // namespace toile::daemon
