// A failing disk, injected: the k-th open, write, fsync, fdatasync or rename under the session
// fails once with ENOSPC, EIO or EMFILE (tests/fault/fail_io.cc, preloaded into toiled), swept
// over k on a small simulated scan (its first, middle and last call of each kind here; every k
// with TOILE_FAULT_SWEEP=all, make faults). For every k the recording reads back, every event's
// frame exists and decodes, no .tmp is left, and the session resumes to the steps of an
// uninterrupted scan, each once, with frames of the same scene.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>

#include <fstream>
#include <map>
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

struct ToiledRun {
  int status = -1;
  std::string log;  // its standard error
  // Whether the shim failed a call.
  bool injected() const {
    return log.find("fail_io: ") != std::string::npos &&
           log.find(" fails with ") != std::string::npos;
  }
};

// toiled on `session`, with `fault` ("write:7:ENOSPC", or "count") injected under it when not
// empty.
ToiledRun Toiled(const fs::path& config, const fs::path& session, bool resume,
                 const std::string& fault = "") {
  const fs::path log = session.string() + ".log";
  std::vector<std::string> env;
  if (!fault.empty())
    env = {std::string("LD_PRELOAD=") + TOILE_FAIL_IO_LIB, "TOILE_FAIL_IO=" + fault,
           "TOILE_FAIL_IO_UNDER=" + session.string()};
  const pid_t pid = testing::SpawnSessionToiled(config, session, resume, log, env);
  if (pid == 0) return {};
  ToiledRun run;
  run.status = testing::WaitExit(pid);
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  run.log = text.str();
  return run;
}

// The shim's count of each call from its line "fail_io: counted open 12 write 340 ...".
std::map<std::string, long> Counts(const std::string& log) {
  std::map<std::string, long> counts;
  constexpr std::string_view kHead = "fail_io: counted";
  const size_t at = log.find(kHead);
  if (at == std::string::npos) return counts;
  const size_t from = at + kHead.size();
  std::istringstream line(log.substr(from, log.find('\n', from) - from));
  std::string call;
  long n = 0;
  while (line >> call >> n) counts[call] = n;
  return counts;
}

// The faults to inject: for every call, every k of its count (`all`, make faults), or its
// first, middle and last. The errors cycle with k; only open can fail with EMFILE.
std::vector<std::string> Faults(const std::map<std::string, long>& counts, bool all) {
  std::vector<std::string> faults;
  for (const auto& [call, n] : counts) {
    std::set<long> ks;
    if (all)
      for (long k = 1; k <= n; ++k) ks.insert(k);
    else if (n > 0)
      ks = {1, (n + 1) / 2, n};
    for (long k : ks) {
      static constexpr const char* kOpenErrors[] = {"EMFILE", "ENOSPC", "EIO"};
      static constexpr const char* kIoErrors[] = {"ENOSPC", "EIO"};
      const char* error = call == "open" ? kOpenErrors[k % 3] : kIoErrors[k % 2];
      faults.push_back(call + ":" + std::to_string(k) + ":" + error);
    }
  }
  return faults;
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

// One fault: toiled under it, then resumed (or started again) without it, and compared with the
// uninterrupted scan. Whether the fault was hit.
bool InjectAndResume(const fs::path& config, const fs::path& session, const std::string& fault,
                     const Recording& reference) {
  SCOPED_TRACE(fault);
  const ToiledRun run = Toiled(config, session, false, fault);
  EXPECT_NE(run.status, 128 + SIGSEGV);
  EXPECT_NE(run.status, 128 + SIGABRT);
  auto partial = ReadRecording(session);
  if (partial) {
    ExpectWhole(*partial, "after the fault");
    if (run.injected()) {
      EXPECT_TRUE(partial->interrupted() || partial->stop->exit_status == ExitStatus::kSuccess)
          << "a storage error pauses the session, it never fails it for good: "
          << (partial->stop ? partial->stop->reason : "");
    }
  }
  // Resumed, or started again where the fault came before the journal's first line.
  const bool resumable = partial && partial->interrupted();
  if (!partial || resumable) {
    if (!resumable) fs::remove_all(session);
    EXPECT_EQ(Toiled(config, session, resumable).status, 0);
  }
  auto resumed = ReadRecording(session);
  EXPECT_TRUE(resumed) << resumed.error().message();
  if (!resumed) return run.injected();
  EXPECT_TRUE(resumed->stop);
  if (resumed->stop) {
    EXPECT_EQ(resumed->stop->exit_status, ExitStatus::kSuccess) << resumed->stop->reason;
  }
  EXPECT_EQ(Steps(*resumed), Steps(reference)) << "every step once, in order";
  ExpectWhole(*resumed, "resumed");
  for (size_t i = 0; i < resumed->events.size() && i < reference.events.size(); ++i) {
    if (resumed->events[i].frame.empty()) continue;
    auto a = resumed->LoadFrame(resumed->events[i]);
    auto b = reference.LoadFrame(reference.events[i]);
    EXPECT_TRUE(a && b) << resumed->events[i].step_id;
    // The simulator's noise is drawn by capture count, so a restarted scan's frames differ by
    // the sensor's noise, and by nothing else.
    if (a && b) {
      EXPECT_LT(MeanDifference(*a, *b), 0.01) << resumed->events[i].step_id;
    }
  }
  return run.injected();
}

TEST(Faults, AFailingDiskNeverLosesAFrameAndTheSessionResumes) {
#ifdef TOILE_SANITIZED
  GTEST_SKIP() << "the sanitizers' runtime must come first: no shim can be preloaded";
#endif
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  const ToiledRun counted = Toiled(config, dir / "reference", false, "count");
  ASSERT_EQ(counted.status, 0) << counted.log;
  const auto counts = Counts(counted.log);
  ASSERT_EQ(counts.size(), 5u) << "the shim's count: " << counted.log;
  auto reference = ReadRecording(dir / "reference");
  ASSERT_TRUE(reference) << reference.error().message();
  ASSERT_GT(reference->events.size(), 20u);

  // TOILE_FAULT_SWEEP=all (make faults) sweeps every k; the suite takes each call's first,
  // middle and last.
  const char* sweep = std::getenv("TOILE_FAULT_SWEEP");
  const std::vector<std::string> faults = Faults(counts, sweep && std::string(sweep) == "all");
  int hit = 0, done = 0;
  for (const std::string& fault : faults) {
    const std::string name = fault.substr(0, fault.rfind(':'));
    const fs::path session =
        dir / ("s-" + name.substr(0, name.find(':')) + "-" + name.substr(name.find(':') + 1));
    hit += InjectAndResume(config, session, fault, *reference);
    fs::remove_all(session);
    if (++done % 50 == 0) std::fprintf(stderr, "faults: %d of %zu\n", done, faults.size());
    if (::testing::Test::HasFatalFailure()) break;
  }
  std::fprintf(stderr, "faults: %zu injected (%d hit) over", faults.size(), hit);
  for (const auto& [call, n] : counts) std::fprintf(stderr, " %s %ld", call.c_str(), n);
  std::fprintf(stderr, "\n");
  // A call counted in one run may not come in the next (the timing of the frames' threads).
  EXPECT_GE(hit, int(faults.size() * 9 / 10)) << "most faults were injected";
}

}  // namespace
}  // namespace toile::daemon
