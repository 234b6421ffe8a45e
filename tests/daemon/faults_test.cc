// A failing disk, injected: the k-th open, write, fsync, fdatasync or rename under the session
// fails once with ENOSPC, EIO or EMFILE (tests/fault/fail_io.cc, preloaded into toiled), swept
// over k on a small simulated scan. For every k the recording reads back, every event's frame
// exists and decodes, no .tmp is left, and the session resumes to the steps of an uninterrupted
// scan, each once, with frames of the same scene.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>

#include <fstream>
#include <set>
#include <sstream>

#include "../core/test_dir.h"
#include "small_rig.h"
#include "toile/core/recording.h"

namespace toile::daemon {
namespace {

namespace fs = std::filesystem;

fs::path WriteConfig(const fs::path& dir) {
  testing::SmallRig rig;
  rig.extra = "processing: {after_scan: false}\n";
  return testing::WriteSmallRig(dir, rig);
}

// toiled on `session`, with `fault` ("write:7:ENOSPC") injected under it when not empty; its
// exit status, and whether the fault was hit.
std::pair<int, bool> Toiled(const fs::path& config, const fs::path& session, bool resume,
                            const std::string& fault = "") {
  const fs::path log = session.string() + ".log";
  std::vector<std::string> env;
  if (!fault.empty())
    env = {std::string("LD_PRELOAD=") + TOILE_FAIL_IO_LIB, "TOILE_FAIL_IO=" + fault,
           "TOILE_FAIL_IO_UNDER=" + session.string()};
  const pid_t pid = testing::SpawnSessionToiled(config, session, resume, log, env);
  if (pid == 0) return {-1, false};
  const int status = testing::WaitExit(pid);
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  return {status, text.str().find("fail_io: ") != std::string::npos};
}

std::vector<std::string> Steps(const Recording& recording) {
  std::vector<std::string> steps;
  for (const auto& e : recording.events) steps.push_back(e.step_id);
  return steps;
}

// Every event's frame exists and decodes; no temporary file is left.
void ExpectWhole(const Recording& recording, const std::string& what) {
  for (const auto& e : recording.events) {
    if (e.frame.empty()) continue;
    auto frame = recording.LoadFrame(e);
    EXPECT_TRUE(frame) << what << ": " << e.step_id << ": " << frame.error().message();
  }
  for (const auto& entry : fs::recursive_directory_iterator(recording.directory))
    EXPECT_NE(entry.path().extension(), ".tmp") << what << ": " << entry.path();
}

double MeanDifference(const AnyImage& a, const AnyImage& b) {
  const auto* x = std::get_if<Image<uint16_t>>(&a);
  const auto* y = std::get_if<Image<uint16_t>>(&b);
  if (!x || !y || x->width() != y->width() || x->height() != y->height() ||
      x->channels() != y->channels())
    return 1e9;
  double sum = 0;
  const size_t n = size_t(x->width()) * x->height() * x->channels();
  for (size_t i = 0; i < n; ++i) sum += std::abs(double(x->data()[i]) - y->data()[i]);
  return sum / double(n) / 65535;
}

TEST(Faults, AFailingDiskNeverLosesAFrameAndTheSessionResumes) {
#ifdef TOILE_SANITIZED
  GTEST_SKIP() << "the sanitizers' runtime must come first: no shim can be preloaded";
#endif
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  ASSERT_EQ(Toiled(config, dir / "reference", false).first, 0);
  auto reference = ReadRecording(dir / "reference");
  ASSERT_TRUE(reference) << reference.error().message();
  const std::vector<std::string> expected = Steps(*reference);
  ASSERT_GT(expected.size(), 20u);

  // A sample of k over the session's calls: its first ones (the session made), the middle of
  // the geometry scan, the reflectance scan and the stop document.
  const std::vector<std::string> faults = {
      "open:1:EMFILE",   "open:3:ENOSPC",       "open:60:EIO",      "write:1:ENOSPC",
      "write:30:EIO",    "write:120:ENOSPC",    "fsync:2:EIO",      "fsync:50:EIO",
      "fdatasync:1:EIO", "fdatasync:25:ENOSPC", "fdatasync:60:EIO", "rename:1:ENOSPC",
      "rename:40:EIO"};
  int hit = 0;
  for (const std::string& fault : faults) {
    SCOPED_TRACE(fault);
    const fs::path session =
        dir / ("s-" + fault.substr(0, fault.find(':')) + "-" +
               fault.substr(fault.find(':') + 1, fault.rfind(':') - fault.find(':') - 1));
    const auto [status, injected] = Toiled(config, session, false, fault);
    hit += injected;
    EXPECT_NE(status, 128 + SIGSEGV);
    EXPECT_NE(status, 128 + SIGABRT);
    auto partial = ReadRecording(session);
    if (partial) {
      ExpectWhole(*partial, "after the fault");
      if (injected) {
        EXPECT_TRUE(partial->interrupted() || partial->stop->exit_status == ExitStatus::kSuccess)
            << "a storage error pauses the session, it never fails it for good: "
            << (partial->stop ? partial->stop->reason : "");
      }
    }
    // Resumed, or started again where the fault came before the journal's first line.
    const bool resumable = partial && partial->interrupted();
    if (!partial || resumable) {
      if (!resumable) fs::remove_all(session);
      ASSERT_EQ(Toiled(config, session, resumable).first, 0);
    }
    auto resumed = ReadRecording(session);
    ASSERT_TRUE(resumed) << resumed.error().message();
    ASSERT_TRUE(resumed->stop);
    EXPECT_EQ(resumed->stop->exit_status, ExitStatus::kSuccess) << resumed->stop->reason;
    EXPECT_EQ(Steps(*resumed), expected) << "every step once, in order";
    ExpectWhole(*resumed, "resumed");
    for (size_t i = 0; i < resumed->events.size() && i < reference->events.size(); ++i) {
      if (resumed->events[i].frame.empty()) continue;
      auto a = resumed->LoadFrame(resumed->events[i]);
      auto b = reference->LoadFrame(reference->events[i]);
      ASSERT_TRUE(a && b);
      // The simulator's noise is drawn by capture count, so a restarted scan's frames differ by
      // the sensor's noise, and by nothing else.
      EXPECT_LT(MeanDifference(*a, *b), 0.01) << resumed->events[i].step_id;
    }
  }
  EXPECT_GE(hit, int(faults.size()) - 2) << "most faults were injected";
}

}  // namespace
}  // namespace toile::daemon
