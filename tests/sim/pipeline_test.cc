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
  const TruePoints truth = (*world)->renderer().RenderTruePoints();
  std::vector<double> errors_um;
  int canvas = 0;
  for (int y = 0; y < truth.surface.height(); ++y)
    for (int x = 0; x < truth.surface.width(); ++x) {
      if (truth.surface(x, y) != uint8_t(SurfaceCode::kCanvas) || !truth.projector_lit(x, y)) continue;
      ++canvas;
      if (!map->valid(x, y)) continue;
      const Eigen::Vector3d p(map->xyz(x, y, 0), map->xyz(x, y, 1), map->xyz(x, y, 2));
      const Eigen::Vector3d t(truth.xyz(x, y, 0), truth.xyz(x, y, 1), truth.xyz(x, y, 2));
      errors_um.push_back(1000 * (p - t).norm());
    }
  ASSERT_GT(canvas, 1000);
  std::sort(errors_um.begin(), errors_um.end());
  const double valid = double(errors_um.size()) / canvas;
  const double median = errors_um[errors_um.size() / 2];
  std::printf("canvas pixels %d, valid %.4f, median error %.1f um, 90th percentile %.1f um\n", canvas, valid, median,
              errors_um[errors_um.size() * 9 / 10]);
  EXPECT_GT(valid, 0.85);
  EXPECT_LT(median, 50.0);
}

}  // namespace
}  // namespace toile::sim
