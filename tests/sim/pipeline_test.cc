// The simulated rig through the structured-light chain: scan -> decode -> triangulate with the
// exact calibration, measured against the renderer's truth. A regression check of the chain's
// conventions (frames, coordinates, units); the accuracy goals of the structured-light work are
// asserted with that work.
#include <gtest/gtest.h>

#include <algorithm>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/processing/structured_light/patterns.h"
#include "toile/processing/structured_light/scan_decode.h"
#include "toile/processing/structured_light/triangulate.h"
#include "toile/sim/devices.h"
#include "toile/sim/scan.h"

namespace toile::sim {
namespace {

TEST(Pipeline, ScanDecodeTriangulateRecoversTheSurface) {
  toile::testing::TempDir dir;
  auto options = testing::SmallRig();
  options.scan.reflectance = false;
  options.scan.geometry_exposures_us = {3000, 12000};
  auto world = SimWorld::Create(options);
  ASSERT_TRUE(world);
  testing::ScanInto(options, *world, dir / "s");

  auto recording = ReadRecording(dir / "s");
  ASSERT_TRUE(recording);
  auto decoded = processing::DecodeGeometryScan(*recording, processing::DecodeOptions{});
  ASSERT_TRUE(decoded) << decoded.error().message();
  EXPECT_EQ(decoded->per_exposure.size(), 2u);
  auto map = processing::Triangulate(decoded->merged, (*world)->renderer().TrueCalibration(), {});
  ASSERT_TRUE(map) << map.error().message();
  const MapScore score =
      testing::ScoreMap(*map, decoded->merged, (*world)->renderer().RenderTruePoints());
  ASSERT_GT(score.canvas, 1000u);
  const double valid = score.valid_fraction(), median = score.median_um;
  std::printf("canvas pixels %zu, valid %.4f, median error %.1f um, 90th percentile %.1f um\n",
              score.canvas, valid, median, score.p90_um);
  EXPECT_GT(valid, 0.85);
  EXPECT_LT(median, 50.0);
}

}  // namespace
}  // namespace toile::sim
