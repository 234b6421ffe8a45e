// A scan of 10,000 frames keeps toiled's memory bounded: what it holds per frame (the journal's
// events, a thread a frame write) would grow with the scan, which a painting's reflectance scan
// at full resolution makes a hundred thousand frames long.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "../core/test_dir.h"
#include "small_rig.h"
#include "toile/core/recording.h"

namespace toile::daemon {
namespace {

namespace fs = std::filesystem;

size_t FilesIn(const fs::path& dir) {
  std::error_code ec;
  size_t n = 0;
  for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::directory_iterator();
       it.increment(ec))
    ++n;
  return n;
}

TEST(Soak, TenThousandFramesKeepToiledsMemoryBounded) {
  testing::TempDir dir;
  testing::SmallRig rig;
  rig.rings = "[{elevation_deg: 40, count: 100}]";
  rig.reflectance_exposures_us = "[";  // 99 exposures for each of 101 lamp positions
  for (int k = 0; k < 99; ++k)
    rig.reflectance_exposures_us += (k ? ", " : "") + std::to_string(5000 + k);
  rig.reflectance_exposures_us += "]";
  rig.extra = "processing: {after_scan: false}\n";
  const fs::path config = testing::WriteSmallRig(dir.path(), rig);
  const fs::path session = dir / "session";
  const pid_t pid = testing::SpawnSessionToiled(config, session, false, dir / "toiled.log");
  ASSERT_GT(pid, 0);

  // The resident set once the scan has settled (its first 2,000 frames written), then its
  // largest until toiled ends.
  constexpr size_t kSettled = 2000;
  long settled_kib = 0, largest_kib = 0;
  size_t frames_at_largest = 0;
  for (long kib; (kib = testing::ResidentKib(pid)) > 0;) {
    const size_t frames = FilesIn(session / "frames");
    if (!settled_kib && frames >= kSettled) settled_kib = kib;
    if (settled_kib && kib > largest_kib) largest_kib = kib, frames_at_largest = frames;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  const int exit_status = testing::WaitExit(pid);
  EXPECT_EQ(exit_status, 0) << "see " << (dir / "toiled.log");
  auto recording = ReadRecording(session);
  ASSERT_TRUE(recording) << recording.error().message();
  EXPECT_GE(recording->events.size(), 10000u);
  ASSERT_GT(settled_kib, 0) << "toiled ended before its 2,000th frame";
  const double growth_mib = (largest_kib - settled_kib) / 1024.0;
  std::printf(
      "toiled's resident set: %.1f MiB after %zu frames, at most %.1f MiB (+%.1f, at %zu of %zu)\n",
      settled_kib / 1024.0, kSettled, largest_kib / 1024.0, growth_mib, frames_at_largest,
      recording->events.size());
#ifndef TOILE_SANITIZED  // the sanitizers' own allocators and shadow memory grow beside it
  EXPECT_LT(growth_mib, 4.0) << "toiled's memory grows with the scan's frames";
#endif
}

}  // namespace
}  // namespace toile::daemon
