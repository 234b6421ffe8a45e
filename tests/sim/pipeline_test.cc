// The simulated rig through the structured-light chain: scan -> decode -> triangulate with the
// exact calibration, measured against the renderer's truth. A regression check of the chain's
// conventions (frames, coordinates, units); the accuracy goals of the structured-light work are
// asserted with that work.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <numbers>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/acquisition/plans.h"
#include "toile/processing/structured_light/patterns.h"
#include "toile/processing/structured_light/scan_decode.h"
#include "toile/processing/structured_light/triangulate.h"
#include "toile/sim/devices.h"

namespace toile::sim {
namespace {

using namespace toile::acquisition;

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

// The truth moved, turned and scaled as a calibration's small errors would, with a patch raised
// 50 um: the alignment takes out the similarity and leaves the patch, the form's error.
TEST(Pipeline, TheAlignmentTakesOutASimilarityAndLeavesTheFormsError) {
  auto world = SimWorld::Create(testing::SmallRig());
  ASSERT_TRUE(world);
  const TruePoints truth = (*world)->renderer().RenderTruePoints();
  const int w = truth.xyz.width(), h = truth.xyz.height();
  const Eigen::Matrix3d turn =
      Eigen::AngleAxisd(0.02 * std::numbers::pi / 180, Eigen::Vector3d(1, 2, 0).normalized())
          .toRotationMatrix();
  Image<float> xyz(w, h, 3);
  Image<uint8_t> valid(w, h, 1, uint8_t(1));
  size_t raised = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      Eigen::Vector3d p(truth.xyz(x, y, 0), truth.xyz(x, y, 1), truth.xyz(x, y, 2));
      if (x >= w / 2 && x < w / 2 + 10 && y >= h / 2 && y < h / 2 + 10 &&
          truth.surface(x, y) == uint8_t(SurfaceCode::kCanvas) && truth.projector_lit(x, y)) {
        p.z() -= 0.05;
        ++raised;
      }
      p = 1.0005 * (turn * p) + Eigen::Vector3d(0.1, -0.05, 0.2);
      for (int c = 0; c < 3; ++c) xyz(x, y, c) = float(p[c]);
    }
  ASSERT_GT(raised, 50u);
  const MapScore before = ScoreMap(xyz, valid, truth);
  const MapAlignment aligned = AlignMapToTruth(xyz, valid, truth);
  const MapScore after = ScoreMap(aligned.xyz, valid, truth);
  std::printf(
      "before %.1f um RMS, aligned %.2f um RMS (median %.2f): %.1f ppm, %.1f um, %.4f deg\n",
      before.rms_um, after.rms_um, after.median_um, aligned.scale_ppm, aligned.translation_um,
      aligned.rotation_deg);
  EXPECT_GT(before.median_um, 100);
  EXPECT_NEAR(aligned.scale_ppm, 1e6 * (1 / 1.0005 - 1), 5);
  EXPECT_NEAR(aligned.rotation_deg, 0.02, 0.002);
  EXPECT_LT(after.median_um, 1);
  // The patch's 50 um is all that is left: its share of the canvas in the RMS.
  const double expected = 50 * std::sqrt(double(raised) / double(after.valid));
  EXPECT_NEAR(after.rms_um, expected, 0.2 * expected);
}

}  // namespace
}  // namespace toile::sim
