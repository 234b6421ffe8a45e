// The structured-light goals, on the simulated rig against its truth: depth accuracy and
// coverage with the default optics (0.1 mm pitch, noise on), and the exposure bracket on a
// painting of very dark and very bright paint.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/processing/structured_light/scan_decode.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::sim {
namespace {

SimRigOptions LoadRig(const std::string& name) {
  auto rig = LoadSimRig(std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/" + name);
  EXPECT_TRUE(rig) << rig.error().message();
  return rig ? *rig : SimRigOptions{};
}

// Scans `rig` (geometry only), decodes every exposure and the bracket, and scores each.
struct ScanScores {
  std::vector<MapScore> per_exposure;
  MapScore merged;
};

ScanScores ScanAndScore(const SimRigOptions& rig) {
  toile::testing::TempDir dir;
  auto world = SimWorld::Create(rig);
  EXPECT_TRUE(world) << world.error().message();
  if (!world) return {};
  testing::ScanInto(rig, *world, dir / "scan");
  auto recording = ReadRecording(dir / "scan");
  EXPECT_TRUE(recording) << recording.error().message();
  if (!recording) return {};
  auto decoded = processing::DecodeGeometryScan(*recording, processing::DecodeOptions{});
  EXPECT_TRUE(decoded) << decoded.error().message();
  if (!decoded) return {};
  auto triangulator = processing::Triangulator::Create((*world)->renderer().TrueCalibration(), {});
  EXPECT_TRUE(triangulator) << triangulator.error().message();
  if (!triangulator) return {};
  const TruePoints truth = (*world)->renderer().RenderTruePoints();
  ScanScores run;
  for (const auto& exposure : decoded->per_exposure) {
    auto map = triangulator->Run(exposure);
    EXPECT_TRUE(map) << map.error().message();
    if (map) run.per_exposure.push_back(testing::ScoreMap(*map, exposure, truth));
  }
  auto merged = triangulator->Run(decoded->merged);
  EXPECT_TRUE(merged) << merged.error().message();
  if (merged) run.merged = testing::ScoreMap(*merged, decoded->merged, truth);
  return run;
}

TEST(StructuredLightGoals, DefaultOpticsMeasureTheReliefToFifteenMicrons) {
  const ScanScores run = ScanAndScore(LoadRig("accuracy-rig.yaml"));
  const MapScore& s = run.merged;
  std::printf("canvas pixels the projector reaches: %zu, valid %.3f %%, RMS depth error %.2f um\n",
              s.canvas, 100 * s.valid_fraction(), s.rms_um);
  for (const auto& e : run.per_exposure)
    std::printf("  exposure: valid %.3f %%, RMS %.2f um, median %.2f, p90 %.2f, p99 %.2f\n",
                100 * e.valid_fraction(), e.rms_um, e.median_um, e.p90_um, e.p99_um);
  std::printf("  merged: median %.2f, p90 %.2f, p99 %.2f um\n", s.median_um, s.p90_um, s.p99_um);
  ASSERT_GT(s.canvas, 100000u);
  EXPECT_GE(s.valid_fraction(), 0.995);
  EXPECT_LE(s.rms_um, 15.0);
}

TEST(StructuredLightGoals, TheBracketMeasuresDarkAndBrightPaintThatNoSingleExposureDoes) {
  const SimRigOptions rig = LoadRig("dark-bright-rig.yaml");
  ASSERT_GE(rig.scan.geometry_exposures_us.size(), 2u);
  const ScanScores run = ScanAndScore(rig);
  ASSERT_EQ(run.per_exposure.size(), rig.scan.geometry_exposures_us.size());
  for (size_t e = 0; e < run.per_exposure.size(); ++e) {
    const MapScore& s = run.per_exposure[e];
    std::printf(
        "exposure %.0f us alone: %.2f %% of the canvas invalid (saturated %zu, low contrast %zu)\n",
        rig.scan.geometry_exposures_us[e], 100 * (1 - s.valid_fraction()), s.refused[0],
        s.refused[1]);
    EXPECT_GE(1 - s.valid_fraction(), 0.05) << "exposure " << e;
  }
  const MapScore& m = run.merged;
  std::printf(
      "merged bracket: %.2f %% invalid; refused pixels by reason (saturated, low contrast, "
      "doubtful bit, low "
      "modulation, phase mismatch, out of range, bit mismatch): %zu %zu %zu %zu %zu %zu %zu\n",
      100 * (1 - m.valid_fraction()), m.refused[0], m.refused[1], m.refused[2], m.refused[3],
      m.refused[4], m.refused[5], m.refused[6]);
  EXPECT_LE(1 - run.merged.valid_fraction(), 0.005);
}

}  // namespace
}  // namespace toile::sim
