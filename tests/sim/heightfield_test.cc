// The heightfield stage against the simulator's truth: the canvas mask, the heightfield and its
// normals once the frames are aligned, the boxes; on a structured-light scan of the default
// optics, and on true maps (with the decoder's noise) of tilted, off-centre and flat canvases.
// The tests named DISABLED_ assert the goals of the heightfield work that are not met yet (run
// them with --gtest_also_run_disabled_tests; TOILE_HEIGHTFIELD_DEBUG=DIR writes the mask against
// the truth there, and prints the neighbourhood of every frame or wall pixel kept).
#include "toile/core/heightfield.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <random>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/core/image_io.h"
#include "toile/processing/heightfield/relief.h"
#include "toile/processing/structured_light/scan_decode.h"
#include "toile/sim/capture.h"
#include "toile/sim/scores.h"

namespace toile::sim {
namespace {

using processing::CanvasExtraction;
using processing::Heightfield;
using processing::Map3D;

SimRigOptions AccuracyRig() {
  auto rig = LoadSimRig(std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/accuracy-rig.yaml");
  EXPECT_TRUE(rig) << rig.error().message();
  return rig ? *rig : SimRigOptions{};
}

// The true points the projector reaches, each moved along its ray by Gaussian noise of
// `sigma_mm` (what a decoder gives, without its footprint errors).
Map3D TrueMap(const TruePoints& truth, double sigma_mm, uint64_t seed = 1) {
  const int w = truth.surface.width(), h = truth.surface.height();
  Map3D map;
  map.xyz = Image<float>(w, h, 3, std::numeric_limits<float>::quiet_NaN());
  map.confidence = Image<float>(w, h, 1, 0.f);
  map.valid = Image<uint8_t>(w, h, 1, uint8_t(0));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, sigma_mm);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d p(truth.xyz(x, y, 0), truth.xyz(x, y, 1), truth.xyz(x, y, 2));
      if (!truth.projector_lit(x, y) || !p.allFinite()) continue;
      const Eigen::Vector3d q = p + noise(rng) * p.normalized();
      for (int c = 0; c < 3; ++c) map.xyz(x, y, c) = float(q(c));
      map.confidence(x, y) = 1000;
      map.valid(x, y) = 255;
    }
  return map;
}

// The simulator's surface between its texels: Embree splits each quad (i, j), (i + 1, j),
// (i + 1, j + 1), (i, j + 1) along its (i + 1, j)-(i, j + 1) diagonal (the triangles v0 v1 v3 and
// v2 v3 v1), so a point is on one of two planes, not on a bilinear patch.
float TrueHeight(const Image<float>& heights, double x, double y) {
  const int x0 = std::clamp(int(std::floor(x)), 0, heights.width() - 2),
            y0 = std::clamp(int(std::floor(y)), 0, heights.height() - 2);
  const double fx = std::clamp(x - x0, 0.0, 1.0), fy = std::clamp(y - y0, 0.0, 1.0);
  const double h00 = heights(x0, y0), h10 = heights(x0 + 1, y0), h01 = heights(x0, y0 + 1),
               h11 = heights(x0 + 1, y0 + 1);
  if (fx + fy <= 1) return float(h00 + fx * (h10 - h00) + fy * (h01 - h00));
  return float(h11 + (1 - fx) * (h01 - h11) + (1 - fy) * (h10 - h11));
}

struct Scores {
  double iou = 0;
  sim::MaskScore mask;  // kept_beyond_edge: issue 24's restatement of the mask's goal
  double height_rms_um = 0, normal_rms_deg = 0, normal_median_deg = 0, normal_p90_deg = 0,
         height_median_um = 0;
  // The same away from the truth's steep relief (texels whose 3 x 3 truth neighbourhood spans
  // more than 0.3 mm), where two samplings of a step cannot agree.
  double smooth_height_rms_um = 0, smooth_normal_rms_deg = 0, smooth_fraction = 0;
  size_t significant = 0, boxed = 0;
  double hole_fraction = 0;  // texels inside the canvas that hold no height
};

// Everything measured against the truth. The mask is compared where the projector reaches (no
// map holds anything elsewhere); heights after the best plane between the two canvas frames
// (offset and tilt: "once the frames are aligned").
Scores Score(const CanvasExtraction& e, const processing::Relief& relief, const SimWorld& world) {
  const TruePoints truth = world.renderer().RenderTruePoints();
  const Painting& painting = *world.painting();
  Scores s;
  auto mask = sim::ScoreCanvasMask(e.mask, truth.surface);
  EXPECT_TRUE(mask) << mask.error().message();
  if (mask) s.mask = *mask;
  size_t inter = 0, uni = 0;
  for (int y = 0; y < truth.surface.height(); ++y)
    for (int x = 0; x < truth.surface.width(); ++x) {
      const bool canvas = truth.surface(x, y) == uint8_t(SurfaceCode::kCanvas),
                 mine = e.mask(x, y) != 0;
      if (!truth.projector_lit(x, y)) continue;
      inter += canvas && mine;
      uni += canvas || mine;
    }
  s.iou = uni ? double(inter) / double(uni) : 0;
  if (const char* dump = std::getenv("TOILE_HEIGHTFIELD_DEBUG")) {
    Image<uint8_t> cmp(truth.surface.width(), truth.surface.height(), 3, uint8_t(0));
    for (int y = 0; y < cmp.height(); ++y)
      for (int x = 0; x < cmp.width(); ++x) {
        const bool canvas = truth.surface(x, y) == uint8_t(SurfaceCode::kCanvas),
                   mine = e.mask(x, y) != 0;
        cmp(x, y, 0) = mine && !canvas ? 255 : 0;  // red: kept, not canvas
        cmp(x, y, 1) = mine && canvas ? 160 : 0;   // green: right
        cmp(x, y, 2) =
            !mine && canvas ? (truth.projector_lit(x, y) ? 255 : 90) : 0;  // blue: missed
      }
    (void)WriteImage(std::string(dump) + "/mask_vs_truth.png", cmp.view());
    // Around each kept pixel that is not canvas: the truth (c canvas, f frame, w wall), upper
    // case where kept, and the heights in the first frame (um).
    for (int y = 0; y < cmp.height(); ++y)
      for (int x = 0; x < cmp.width(); ++x) {
        if (!cmp(x, y, 0)) continue;
        {
          const auto& r = world.renderer();
          const Eigen::Vector3d t =
              ((r.rig_from_canvas().Inverse() * r.rig_from_camera()) *
               Point3<frame::Camera>(
                   Eigen::Vector3d(truth.xyz(x, y, 0), truth.xyz(x, y, 1), truth.xyz(x, y, 2))))
                  .xyz;
          const double ti = t.x() / painting.pitch_mm + painting.canvas_x0,
                       tj = t.y() / painting.pitch_mm + painting.canvas_y0;
          std::printf("true point %.4f %.4f %.4f texel %.3f %.3f:", t.x(), t.y(), t.z(), ti, tj);
          for (int dj = 0; dj <= 1; ++dj)
            for (int di = 0; di <= 1; ++di)
              std::printf(" r%d h%.4f", int(painting.region(int(ti) + di, int(tj) + dj)),
                          painting.height_mm(int(ti) + di, int(tj) + dj));
          std::printf("\n");
        }
        std::printf("kept non-canvas (%d, %d):\n", x, y);
        for (int yy = std::max(0, y - 4); yy <= std::min(cmp.height() - 1, y + 4); ++yy) {
          for (int xx = std::max(0, x - 4); xx <= std::min(cmp.width() - 1, x + 4); ++xx) {
            const char c = " cfwt"[std::min<int>(truth.surface(xx, yy), 4)];
            std::printf(" %c%7.0f", e.mask(xx, yy) ? char(std::toupper(c)) : c,
                        1000 * e.first_heights(xx, yy));
          }
          std::printf("\n");
        }
      }
  }
  // Our texels in the true canvas frame.
  const Heightfield& hf = e.heightfield;
  {
    cv::Mat outside = cv::Mat(ToMat(hf.valid) == 0) / 255;
    cv::copyMakeBorder(outside, outside, 1, 1, 1, 1, cv::BORDER_CONSTANT, 1);
    cv::floodFill(outside, cv::Point(0, 0), 0);  // what is left: the holes
    s.hole_fraction =
        double(cv::countNonZero(outside)) / double(std::max<size_t>(1, hf.ValidCount()));
  }
  const auto& r = world.renderer();
  const Rigid3<frame::Canvas, frame::Camera> true_canvas_from_camera =
      r.rig_from_canvas().Inverse() * r.rig_from_camera();
  const Rigid3<frame::Canvas, frame::Canvas> true_from_ours =
      true_canvas_from_camera * hf.canvas_from_camera.Inverse();
  auto true_texel = [&](const Eigen::Vector3d& t) {
    return Eigen::Vector2d(t.x() / painting.pitch_mm + painting.canvas_x0,
                           t.y() / painting.pitch_mm + painting.canvas_y0);
  };
  std::vector<Eigen::Vector3d> residuals;  // true x, y and the height difference
  double normal_squares = 0;
  size_t normals = 0;
  std::vector<double> angles, height_errors;
  std::vector<bool> smooth;
  Image<float> truth_on_grid(hf.width(), hf.height_texels(), 1,
                             std::numeric_limits<float>::quiet_NaN());
  std::vector<std::pair<int, int>> texels;
  for (int j = 0; j < hf.height_texels(); ++j)
    for (int i = 0; i < hf.width(); ++i) {
      if (!hf.valid(i, j)) continue;
      const Eigen::Vector2d uv = hf.TexelToCanvas(i, j);
      const Eigen::Vector3d t =
          (true_from_ours * Point3<frame::Canvas>(Eigen::Vector3d(uv.x(), uv.y(), hf.height(i, j))))
              .xyz;
      const Eigen::Vector2d k = true_texel(t);
      const int ki = int(std::lround(k.x())), kj = int(std::lround(k.y()));
      if (ki < painting.canvas_x0 || kj < painting.canvas_y0 ||
          ki >= painting.canvas_x0 + painting.canvas_width ||
          kj >= painting.canvas_y0 + painting.canvas_height) {
        continue;
      }
      residuals.emplace_back(t.x(), t.y(), t.z() - TrueHeight(painting.height_mm, k.x(), k.y()));
      float lo = 1e30f, hi = -1e30f;
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          const float v = painting.height_mm(std::clamp(ki + di, 0, painting.width() - 1),
                                             std::clamp(kj + dj, 0, painting.height() - 1));
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
      smooth.push_back(hi - lo <= 0.3f);
      truth_on_grid(i, j) = TrueHeight(painting.height_mm, k.x(), k.y());
      texels.emplace_back(i, j);
    }
  // Normals against those of the true heights sampled on our grid (the truth's own grid, at
  // another pitch and phase, samples relief as fine as the weave differently).
  const Image<float> true_normals = NormalsFromHeights(truth_on_grid.view(), hf.pitch_mm);
  for (const auto& [i, j] : texels) {
    const Eigen::Vector3d n(hf.normal(i, j, 0), hf.normal(i, j, 1), hf.normal(i, j, 2));
    const Eigen::Vector3d nt(true_normals(i, j, 0), true_normals(i, j, 1), true_normals(i, j, 2));
    const double angle = std::acos(std::clamp(n.normalized().dot(nt.normalized()), -1.0, 1.0));
    angles.push_back(angle * 180 / std::numbers::pi);
    normal_squares += angle * angle;
    ++normals;
  }
  // The best plane through the residuals (offset and tilt), then the RMS about it.
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& q : residuals) {
    const Eigen::Vector3d row(1, q.x(), q.y());
    a += row * row.transpose();
    b += row * q.z();
  }
  const Eigen::Vector3d plane = a.ldlt().solve(b);
  double squares = 0, smooth_squares = 0, smooth_angles = 0;
  size_t smooth_count = 0;
  for (size_t k = 0; k < residuals.size(); ++k) {
    const auto& q = residuals[k];
    const double d = q.z() - plane.dot(Eigen::Vector3d(1, q.x(), q.y()));
    squares += d * d;
    height_errors.push_back(1000 * std::abs(d));
    if (smooth[k]) {
      smooth_squares += d * d;
      smooth_angles += angles[k] * angles[k];
      ++smooth_count;
    }
  }
  s.smooth_fraction = residuals.empty() ? 0 : double(smooth_count) / double(residuals.size());
  s.smooth_height_rms_um =
      smooth_count ? 1000 * std::sqrt(smooth_squares / double(smooth_count)) : 1e9;
  s.smooth_normal_rms_deg = smooth_count ? std::sqrt(smooth_angles / double(smooth_count)) : 1e9;
  auto quantile = [](std::vector<double>& v, double q) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + size_t(q * (v.size() - 1)), v.end());
    return v[size_t(q * (v.size() - 1))];
  };
  s.normal_median_deg = quantile(angles, 0.5);
  s.normal_p90_deg = quantile(angles, 0.9);
  s.height_median_um = quantile(height_errors, 0.5);
  s.height_rms_um = residuals.empty() ? 1e9 : 1000 * std::sqrt(squares / double(residuals.size()));
  s.normal_rms_deg =
      normals ? std::sqrt(normal_squares / double(normals)) * 180 / std::numbers::pi : 1e9;
  // The truth's significant texels (above delta0 of its maximum, small components dropped)
  // that our heightfield measured must all lie in a box.
  const float bump = std::max(float(relief.options.delta0 * painting.canvas_max_height_mm),
                              float(relief.options.min_relief_mm));
  Image<uint8_t> above(painting.canvas_width, painting.canvas_height, 1, uint8_t(0));
  for (int j = 0; j < painting.canvas_height; ++j)
    for (int i = 0; i < painting.canvas_width; ++i)
      above(i, j) =
          painting.height_mm(i + painting.canvas_x0, j + painting.canvas_y0) > bump ? 255 : 0;
  cv::Mat labels, stats, centroids;
  cv::connectedComponentsWithStats(ToMat(above), labels, stats, centroids, 8, CV_32S);
  Image<uint8_t> boxed(hf.width(), hf.height_texels(), 1, uint8_t(0));
  for (const auto& box : relief.boxes)
    for (int j = box.v; j < box.v + box.height; ++j)
      for (int i = box.u; i < box.u + box.width; ++i) boxed(i, j) = 1;
  const Rigid3<frame::Canvas, frame::Canvas> ours_from_true = true_from_ours.Inverse();
  for (int j = 0; j < painting.canvas_height; ++j)
    for (int i = 0; i < painting.canvas_width; ++i) {
      if (!above(i, j) || stats.at<int>(labels.at<int>(j, i), cv::CC_STAT_AREA) <
                              relief.options.min_component_texels)
        continue;
      const float h = painting.height_mm(i + painting.canvas_x0, j + painting.canvas_y0);
      const Eigen::Vector3d o =
          (ours_from_true *
           Point3<frame::Canvas>(Eigen::Vector3d(i * painting.pitch_mm, j * painting.pitch_mm, h)))
              .xyz;
      const int oi = int(std::lround((o.x() - hf.origin_u_mm) / hf.pitch_mm));
      const int oj = int(std::lround((o.y() - hf.origin_v_mm) / hf.pitch_mm));
      if (oi < 0 || oj < 0 || oi >= hf.width() || oj >= hf.height_texels() || !hf.valid(oi, oj))
        continue;
      ++s.significant;
      s.boxed += boxed(oi, oj);
    }
  return s;
}

void Report(const char* what, const Scores& s, const processing::Relief& relief) {
  std::printf(
      "%s: mask IoU %.5f, frame or wall pixels kept %zu (%zu beyond the canvas edge), heightfield "
      "RMS %.2f um (median %.2f), "
      "normals RMS "
      "%.2f deg (median %.2f, 90th percentile %.2f), significant texels boxed %zu of %zu; boxes "
      "for n = 5, 10, "
      "20, 50, 100:",

      what, s.iou, s.mask.frame_or_wall_kept, s.mask.kept_beyond_edge, s.height_rms_um,
      s.height_median_um, s.normal_rms_deg, s.normal_median_deg, s.normal_p90_deg, s.boxed,
      s.significant);
  for (int n : {5, 10, 20, 50, 100}) std::printf(" %zu", processing::CountBoxes(relief, n));
  std::printf(
      "\n  holes %.3f %% of the valid texels; away from steep relief (%.1f %% of the texels): "
      "heightfield RMS %.2f um, normals RMS %.2f deg\n",
      100 * s.hole_fraction, 100 * s.smooth_fraction, s.smooth_height_rms_um,
      s.smooth_normal_rms_deg);
}

void ExpectGoals(const Scores& s) {
  EXPECT_GE(s.iou, 0.995);
  EXPECT_EQ(s.mask.kept_beyond_edge, 0u) << s.mask.frame_or_wall_kept << " kept in all";
  EXPECT_GT(s.significant, 0u);
  EXPECT_EQ(s.boxed, s.significant);
}

// The heightfield of a structured-light scan of the default optics, scored against the truth.
Scores ScanAndScore(const SimRigOptions& rig) {
  auto world = SimWorld::Create(rig);
  EXPECT_TRUE(world) << world.error().message();
  if (!world) return {};
  toile::testing::TempDir dir;
  testing::ScanInto(rig, *world, dir / "scan");
  auto recording = ReadRecording(dir / "scan");
  EXPECT_TRUE(recording);
  if (!recording) return {};
  auto decoded = processing::DecodeGeometryScan(*recording, processing::DecodeOptions{});
  EXPECT_TRUE(decoded) << decoded.error().message();
  if (!decoded) return {};
  auto map = processing::Triangulate(decoded->merged, (*world)->renderer().TrueCalibration(), {});
  EXPECT_TRUE(map) << map.error().message();
  if (!map) return {};
  auto e = processing::ExtractHeightfield(*map, {});
  EXPECT_TRUE(e) << e.error().message();
  if (!e) return {};
  auto relief = processing::ClassifyRelief(e->heightfield, {});
  EXPECT_TRUE(relief) << relief.error().message();
  if (!relief) return {};
  const Scores s = Score(*e, *relief, **world);
  Report("scan", s, *relief);
  return s;
}

// The mask (issue 24's restatement) and the heights on the scan.
TEST(Heightfield, AScanOfTheDefaultOpticsFindsTheCanvasAndItsHeights) {
  const Scores s = ScanAndScore(AccuracyRig());
  ExpectGoals(s);
  EXPECT_LE(s.height_rms_um, 15.0);
}

// The normals of the structured light's heightfield alone (3.7 deg): issue 24 gives this goal to
// the heightfield fused with photometric normals, which needs the lamp captures this rig skips.
TEST(Heightfield, DISABLED_AScanOfTheDefaultOpticsHasItsNormalsToTwoDegrees) {
  EXPECT_LE(ScanAndScore(AccuracyRig()).normal_rms_deg, 2.0);
}

TEST(Heightfield, WritesReadsAndDrawsItsResults) {
  auto world = SimWorld::Create(AccuracyRig());
  ASSERT_TRUE(world) << world.error().message();
  auto e =
      processing::ExtractHeightfield(TrueMap((*world)->renderer().RenderTruePoints(), 0.005), {});
  ASSERT_TRUE(e) << e.error().message();
  auto relief = processing::ClassifyRelief(e->heightfield, {});
  ASSERT_TRUE(relief) << relief.error().message();
  EXPECT_FALSE(relief->boxes.empty());
  for (const auto& box : relief->boxes) {
    ASSERT_LE(box.hmax_mm, box.top_mm + 1e-6f);
    ASSERT_TRUE(box.umax >= box.u && box.umax < box.u + box.width && box.vmax >= box.v &&
                box.vmax < box.v + box.height);
  }
  toile::testing::TempDir dir;
  ASSERT_TRUE(processing::WriteHeightfield(dir / "h.exr", e->heightfield));
  auto back = processing::ReadHeightfield(dir / "h.exr");
  ASSERT_TRUE(back) << back.error().message();
  EXPECT_EQ(back->width(), e->heightfield.width());
  EXPECT_EQ(back->ValidCount(), e->heightfield.ValidCount());
  EXPECT_NEAR(back->pitch_mm, e->heightfield.pitch_mm, 1e-12);
  EXPECT_FLOAT_EQ(back->max_height_mm, e->heightfield.max_height_mm);
  EXPECT_LT(RotationAngle(back->canvas_from_camera, e->heightfield.canvas_from_camera), 1e-9);
  // A file that is not a heightfield is refused by name.
  processing::Map3D map = TrueMap((*world)->renderer().RenderTruePoints(), 0.005);
  ASSERT_TRUE(processing::WriteMap(dir / "map.exr", map));
  auto wrong = processing::ReadHeightfield(dir / "map.exr");
  ASSERT_FALSE(wrong);
  EXPECT_NE(wrong.error().message().find("map.exr"), std::string::npos) << wrong.error().message();
  ASSERT_TRUE(processing::WriteRelief(dir / "relief.json", *relief));
  ASSERT_TRUE(processing::WriteHeightfieldFigures(dir / "figures", *e, *relief));
  for (const char* f : {"heights.png", "threshold.png", "significant.png", "boxes.png",
                        "canvas_mask.png", "gradient.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "figures" / f)) << f;
  }
  // Smaller cells, more boxes.
  EXPECT_GT(processing::CountBoxes(*relief, 5), processing::CountBoxes(*relief, 20));
  EXPECT_GT(processing::CountBoxes(*relief, 20), processing::CountBoxes(*relief, 100));
}

struct Placement {
  const char* name;
  double tilt_deg, offset_fraction;
};

class HeightfieldPlacement : public ::testing::TestWithParam<Placement> {};

TEST_P(HeightfieldPlacement, TheCanvasIsFoundAndMeasured) {
  SimRigOptions rig = AccuracyRig();
  rig.placement.tilt_deg = GetParam().tilt_deg;
  rig.placement.offset_mm = {GetParam().offset_fraction * rig.painting.width_mm, 0};
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  const Map3D map = TrueMap((*world)->renderer().RenderTruePoints(), 0.005);
  auto e = processing::ExtractHeightfield(map, {});
  ASSERT_TRUE(e) << e.error().message();
  auto relief = processing::ClassifyRelief(e->heightfield, {});
  ASSERT_TRUE(relief) << relief.error().message();
  const Scores s = Score(*e, *relief, **world);
  Report(GetParam().name, s, *relief);
  ExpectGoals(s);
  EXPECT_LE(s.height_rms_um, 15.0);
}

auto PlacementName = [](const auto& p) { return std::string(p.param.name); };
INSTANTIATE_TEST_SUITE_P(Placements, HeightfieldPlacement,
                         ::testing::Values(Placement{"Centred", 0, 0},
                                           Placement{"OffCentre20", 0, 0.2}),
                         PlacementName);
// Tilted, two or three pixels of the frame's foot are kept, each beside the canvas edge (see
// docs/heightfield.md).
INSTANTIATE_TEST_SUITE_P(Tilted, HeightfieldPlacement,
                         ::testing::Values(Placement{"Tilted15", 15, 0},
                                           Placement{"TiltedAndOffCentre", 15, 0.2}),
                         PlacementName);

TEST(Heightfield, AFlatCanvasHasNoBoxes) {
  SimRigOptions rig = AccuracyRig();
  rig.painting.brush_strokes = 0;  // the bare canvas: its weave alone
  rig.painting.knife_strokes = 0;
  rig.painting.underpainting_regions = 0;
  rig.painting.extreme_paint_fraction = 0;
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  auto e =
      processing::ExtractHeightfield(TrueMap((*world)->renderer().RenderTruePoints(), 0.005), {});
  ASSERT_TRUE(e) << e.error().message();
  auto relief = processing::ClassifyRelief(e->heightfield, {});
  ASSERT_TRUE(relief) << relief.error().message();
  EXPECT_TRUE(relief->boxes.empty())
      << relief->boxes.size() << " boxes; maximum height " << e->heightfield.max_height_mm
      << ", true " << (*world)->painting()->canvas_max_height_mm;
  EXPECT_GT(e->heightfield.ValidCount(), 0u);
}

TEST(Heightfield, ACentreOffTheCanvasSeedsNearby) {
  const SimRigOptions rig = AccuracyRig();
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  Map3D map = TrueMap((*world)->renderer().RenderTruePoints(), 0.005);
  const int cx = map.width() / 2, cy = map.height() / 2;
  for (int y = cy - 10; y <= cy + 10; ++y)
    for (int x = cx - 10; x <= cx + 10; ++x) map.valid(x, y) = 0;
  auto e = processing::ExtractHeightfield(map, {});
  ASSERT_TRUE(e) << e.error().message();
  EXPECT_NE(e->seed, Eigen::Vector2i(cx, cy));
  EXPECT_LE((e->seed - Eigen::Vector2i(cx, cy)).cwiseAbs().maxCoeff(), 12);
  EXPECT_TRUE(e->mask(cx, cy)) << "the hole at the centre is inside the canvas";
}

TEST(Heightfield, AMapWithNoCanvasIsAClearError) {
  Map3D empty;
  empty.xyz = Image<float>(64, 48, 3, 0.f);
  empty.confidence = Image<float>(64, 48, 1, 0.f);
  empty.valid = Image<uint8_t>(64, 48, 1, uint8_t(0));
  auto none = processing::ExtractHeightfield(empty, {});
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message().find("no valid point"), std::string::npos)
      << none.error().message();
  // Valid points, but rough everywhere: steps of 10 mm between neighbours.
  Map3D rough = std::move(empty);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      rough.xyz(x, y, 0) = x * 0.1f;
      rough.xyz(x, y, 1) = y * 0.1f;
      rough.xyz(x, y, 2) =
          400 + float(((uint32_t(x) * 73856093u) ^ (uint32_t(y) * 19349663u)) % 7u) * 10.f;
      rough.valid(x, y) = 255;
    }
  auto no_canvas = processing::ExtractHeightfield(rough, {});
  ASSERT_FALSE(no_canvas) << "a canvas of " << no_canvas->heightfield.ValidCount() << " texels";
  EXPECT_NE(no_canvas.error().message().find("canvas"), std::string::npos)
      << no_canvas.error().message();
}

TEST(Heightfield, OptionsAreValidated) {
  processing::CanvasOptions c;
  c.max_step_mm = 0;
  EXPECT_EQ(c.Validate().error().key(), "max_step_mm");
  processing::ReliefOptions r;
  r.delta0 = 1;
  EXPECT_EQ(r.Validate().error().key(), "delta0");
  r = {};
  r.cell_texels = 1;
  EXPECT_EQ(r.Validate().error().key(), "cell_texels");
  r = {};
  r.margin_texels = -1;
  EXPECT_EQ(r.Validate().error().key(), "margin_texels");
}

}  // namespace
}  // namespace toile::sim
