// Photometric normals and their fusion with the structured light's positions (Nehab et al.
// 2005), on synthetic surfaces whose truth is known exactly: the end-to-end figures on the
// simulated rig are the demo's (tests/daemon/demo_test.cc).
#include "toile/processing/heightfield/fusion.h"

#include <gtest/gtest.h>

#include <array>
#include <numbers>
#include <random>

#include "toile/core/heightfield.h"
#include "toile/processing/reflectance/photometric.h"

namespace toile::processing {
namespace {

double AngleDeg(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return std::acos(std::clamp(double(a.normalized().dot(b.normalized())), -1.0, 1.0)) * 180 /
         std::numbers::pi;
}

// Lamp directions over the hemisphere: rings of 10 to 80 degrees of elevation.
std::vector<Eigen::Vector3f> Hemisphere() {
  std::vector<Eigen::Vector3f> l;
  for (int ring = 0; ring < 8; ++ring)
    for (int k = 0; k < 8; ++k) {
      const double e = (10 + 10 * ring) * std::numbers::pi / 180,
                   a = (k + 0.5 * ring) * std::numbers::pi / 4;
      l.emplace_back(float(std::cos(e) * std::cos(a)), float(std::cos(e) * std::sin(a)),
                     float(std::sin(e)));
    }
  return l;
}

TEST(PhotometricNormal, LambertsLawRecoversTheNormalPastHighlightsAndMissedShadows) {
  const Eigen::Vector3f truth = Eigen::Vector3f(0.3f, -0.2f, 1).normalized();
  const auto lamps = Hemisphere();
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0, 0.003f);
  std::vector<float> shading, specular;
  const float albedo = 0.4f;
  for (size_t k = 0; k < lamps.size(); ++k) {
    const float cos_theta = truth.dot(lamps[k]);
    float d = albedo * std::max(0.f, cos_theta) + noise(rng);
    float fraction = 0;
    if (k % 13 == 0) {  // a highlight the lobe explains most of
      d += 2;
      fraction = 0.8f;
    }
    if (k % 17 == 5 && cos_theta > 0.3f) d = 0.01f;                   // a shadow the rays missed
    if (cos_theta <= 0) d = std::numeric_limits<float>::quiet_NaN();  // dark: rejected before
    shading.push_back(d);
    specular.push_back(fraction);
  }
  PhotometricNormalOptions options;
  const auto n = EstimatePhotometricNormal({lamps, shading, specular}, options);
  ASSERT_TRUE(n);
  EXPECT_LT(AngleDeg(n->normal, truth), 0.5);
  EXPECT_NEAR(n->albedo, albedo, 0.01);

  // The highlights kept (no specular fraction given): plain least squares would be far off;
  // the robust rounds hold it within a few degrees, and leaving them out does better.
  const auto unflagged = EstimatePhotometricNormal({lamps, shading, {}}, options);
  ASSERT_TRUE(unflagged);
  EXPECT_GT(AngleDeg(unflagged->normal, truth), AngleDeg(n->normal, truth));
}

TEST(PhotometricNormal, RefusesTooFewOrCoplanarLamps) {
  PhotometricNormalOptions options;
  const std::vector<Eigen::Vector3f> few(4, Eigen::Vector3f::UnitZ());
  const std::vector<float> shading(4, 0.3f);
  EXPECT_FALSE(EstimatePhotometricNormal({few, shading, {}}, options));
  const std::vector<Eigen::Vector3f> same(20, Eigen::Vector3f(0.1f, 0, 1).normalized());
  const std::vector<float> twenty(20, 0.3f);
  EXPECT_FALSE(EstimatePhotometricNormal({same, twenty, {}}, options)) << "no spread";
  options.min_samples = 2;
  EXPECT_FALSE(options.Validate());
}

// A relief of long waves and fine ripples, its noisy positions and its biased normals.
struct Surface {
  Heightfield truth, positions;
  Image<float> measured;
};

Surface MakeSurface(double position_noise_mm, double normal_bias_deg, double normal_noise_deg) {
  const int w = 160, h = 120;
  Surface s;
  Heightfield& t = s.truth;
  t.pitch_mm = 0.1;
  t.height = Image<float>(w, h, 1);
  t.valid = Image<uint8_t>(w, h, 1, uint8_t(255));
  constexpr double kTau = 2 * std::numbers::pi;
  // h(i, j) and its gradient: the photometric normals measure the surface's own orientation.
  auto height = [&](double i, double j) {
    return 0.3 * std::sin(kTau * i / 70) * std::cos(kTau * j / 50) +
           0.02 * std::sin(kTau * (i + 0.5 * j) / 5);
  };
  auto gradient = [&](double i, double j) {  // mm per mm
    const double ripple = 0.02 * kTau / 5 * std::cos(kTau * (i + 0.5 * j) / 5);
    const double gi = 0.3 * kTau / 70 * std::cos(kTau * i / 70) * std::cos(kTau * j / 50) + ripple,
                 gj = -0.3 * kTau / 50 * std::sin(kTau * i / 70) * std::sin(kTau * j / 50) +
                      0.5 * ripple;
    return std::array<double, 2>{gi / t.pitch_mm, gj / t.pitch_mm};
  };
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) t.height(i, j) = float(height(i, j));
  t.normal = Image<float>(w, h, 3);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const auto [gu, gv] = gradient(i, j);
      const Eigen::Vector3d n = Eigen::Vector3d(-gu, -gv, 1).normalized();
      for (int c = 0; c < 3; ++c) t.normal(i, j, c) = float(n[c]);
    }
  s.positions.pitch_mm = t.pitch_mm;
  s.positions.height = t.height.Clone();
  s.positions.valid = t.valid.Clone();
  std::mt19937 rng(11);
  std::normal_distribution<float> dz(0, float(position_noise_mm));
  for (float& v : s.positions.height.values()) v += dz(rng);
  s.positions.normal = NormalsFromHeights(s.positions.height.view(), t.pitch_mm);
  // The photometric normals: tilted as a miscalibrated lamp would tilt them, and noisy.
  const Eigen::AngleAxisf bias(float(normal_bias_deg * std::numbers::pi / 180),
                               Eigen::Vector3f(1, 1, 0).normalized());
  std::normal_distribution<float> dn(0, float(normal_noise_deg * std::numbers::pi / 180));
  s.measured = Image<float>(w, h, 3);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      Eigen::Vector3f n(t.normal(i, j, 0), t.normal(i, j, 1), t.normal(i, j, 2));
      n = (bias * n + Eigen::Vector3f(dn(rng), dn(rng), 0)).normalized();
      for (int c = 0; c < 3; ++c) s.measured(i, j, c) = n[c];
    }
  return s;
}

struct Errors {
  double height_um = 0, normal_deg = 0;
};
Errors Against(const Heightfield& truth, const Heightfield& hf) {
  double dh = 0, dn = 0;
  size_t n = 0;
  for (int j = 2; j < truth.height_texels() - 2; ++j)
    for (int i = 2; i < truth.width() - 2; ++i) {
      dh += std::pow(1000.0 * (hf.height(i, j) - truth.height(i, j)), 2);
      dn +=
          std::pow(AngleDeg({hf.normal(i, j, 0), hf.normal(i, j, 1), hf.normal(i, j, 2)},
                            {truth.normal(i, j, 0), truth.normal(i, j, 1), truth.normal(i, j, 2)}),
                   2);
      ++n;
    }
  return {std::sqrt(dh / double(n)), std::sqrt(dn / double(n))};
}

TEST(Fusion, HeightsFromPositionsAndNormalsBeatEitherAlone) {
  const Surface s = MakeSurface(0.01, 3, 0.5);
  auto fused = FusePositionsAndNormals(s.positions, s.measured, {});
  ASSERT_TRUE(fused) << fused.error().message();
  const Errors before = Against(s.truth, s.positions), after = Against(s.truth, fused->heightfield);
  std::printf("positions: %.1f um, %.2f deg; fused: %.1f um, %.2f deg; %d iterations\n",
              before.height_um, before.normal_deg, after.height_um, after.normal_deg,
              fused->report.iterations);
  EXPECT_LT(after.height_um, 0.5 * before.height_um) << "the normals remove the positions' noise";
  EXPECT_LT(after.normal_deg, 1.0) << "and the positions remove the normals' 3 degree bias";
  EXPECT_LT(after.normal_deg, 0.3 * before.normal_deg);
  EXPECT_GE(fused->report.normals, 0.95 * double(s.positions.ValidCount()));
  EXPECT_NEAR(fused->report.correction_rms_deg, 3, 0.5) << "step 1 found the bias";
}

TEST(Fusion, TexelsWithoutANormalKeepTheirPositionsAndWrongNormalsAreLeftOut) {
  Surface s = MakeSurface(0.01, 0, 0.5);
  for (int j = 40; j < 80; ++j)
    for (int i = 40; i < 80; ++i)
      for (int c = 0; c < 3; ++c)
        s.measured(i, j, c) = (i + j) % 2 ? std::numeric_limits<float>::quiet_NaN()
                                          : (c == 2 ? 0.5f : 0.6f);  // none, or 45 deg off
  s.positions.valid(0, 0) = 0;
  s.positions.height(0, 0) = std::numeric_limits<float>::quiet_NaN();
  auto fused = FusePositionsAndNormals(s.positions, s.measured, {});
  ASSERT_TRUE(fused) << fused.error().message();
  EXPECT_EQ(fused->report.disagreeing, 800u);
  EXPECT_FALSE(fused->heightfield.valid(0, 0));
  EXPECT_TRUE(std::isnan(fused->heightfield.height(0, 0)));
  const Errors after = Against(s.truth, fused->heightfield);
  EXPECT_LT(after.height_um, 10) << "no worse than the positions where normals are missing";

  FusionOptions bad;
  bad.position_weight = 0;
  auto refused = FusePositionsAndNormals(s.positions, s.measured, bad);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().key(), "position_weight");
  auto wrong_size = FusePositionsAndNormals(s.positions, Image<float>(3, 3, 3), {});
  ASSERT_FALSE(wrong_size);
  EXPECT_NE(wrong_size.error().message().find("texels"), std::string::npos);
}

TEST(Fusion, ACliffKeepsItsHeightWhereTheNormalsCannotSeeIt) {
  // A 0.5 mm cliff along v between i = 79 and 80. The positions blur it into a ramp over three
  // texels, as the camera's resampling does; the normals (each a footprint's mean) miss it.
  Surface s = MakeSurface(0.01, 0, 0.3);
  for (int j = 0; j < s.truth.height_texels(); ++j)
    for (int i = 78; i < s.truth.width(); ++i) {
      s.truth.height(i, j) += i >= 80 ? 0.5f : 0.f;
      s.positions.height(i, j) += i == 78 ? 0.125f : i == 79 ? 0.25f : i == 80 ? 0.375f : 0.5f;
    }
  s.truth.normal = NormalsFromHeights(s.truth.height.view(), s.truth.pitch_mm);
  s.positions.normal = NormalsFromHeights(s.positions.height.view(), s.positions.pitch_mm);
  auto error_beside_cliff = [&](const Heightfield& hf) {  // 2 to 5 texels either side
    double squares = 0;
    int n = 0;
    for (int j = 10; j < 110; ++j)
      for (int i : {73, 74, 75, 76, 83, 84, 85, 86}) {
        squares += std::pow(1000.0 * (hf.height(i, j) - s.truth.height(i, j)), 2);
        ++n;
      }
    return std::sqrt(squares / n);
  };
  FusionOptions plain;  // Nehab's energy as published: every pair, every normal
  plain.step_mm = 0;
  plain.disagreement_scale = 0;
  plain.max_disagreement_deg = 90;
  auto smeared = FusePositionsAndNormals(s.positions, s.measured, plain);
  auto kept = FusePositionsAndNormals(s.positions, s.measured, {});
  ASSERT_TRUE(smeared && kept);
  const double positions = error_beside_cliff(s.positions),
               without = error_beside_cliff(smeared->heightfield),
               with = error_beside_cliff(kept->heightfield);
  std::printf(
      "2-5 texels beside the cliff: positions %.1f um, plain fusion %.1f um, fusion %.1f um\n",
      positions, without, with);
  EXPECT_GT(without, 1.3 * positions) << "the plain energy spreads the cliff's ramp";
  EXPECT_LT(with, 0.8 * positions) << "the normals left out beside the cliff cannot";
  EXPECT_GT(kept->report.near_steps, 0u);
}

// A noisy scan (40 um per texel: neighbours differ by 57 um RMS) has no cliffs: a fixed 0.1 mm
// step would leave out most of its normals, where they help most.
TEST(Fusion, ANoisyScansNoiseIsNoCliff) {
  const Surface s = MakeSurface(0.04, 0, 0.5);
  FusionOptions fixed;
  fixed.step_noise_factor = 0;
  auto masked = FusePositionsAndNormals(s.positions, s.measured, fixed);
  auto aware = FusePositionsAndNormals(s.positions, s.measured, {});
  ASSERT_TRUE(masked && aware);
  const Errors positions = Against(s.truth, s.positions),
               with_fixed = Against(s.truth, masked->heightfield),
               with_aware = Against(s.truth, aware->heightfield);
  std::printf(
      "positions %.1f um; step 100 um: %zu normals used, %.1f um; step %.0f um: %zu, %.1f um\n",
      positions.height_um, masked->report.normals, with_fixed.height_um, aware->report.step_um,
      aware->report.normals, with_aware.height_um);
  EXPECT_LT(masked->report.normals, 0.5 * double(s.positions.ValidCount()));
  EXPECT_GT(aware->report.step_um, 250);
  EXPECT_GE(aware->report.normals, 0.95 * double(s.positions.ValidCount()));
  EXPECT_LT(with_aware.height_um, 0.7 * with_fixed.height_um);
}

TEST(Fusion, TheMapsPointsMoveAlongTheirRaysOntoTheHeightfield) {
  // A camera 500 mm above the canvas, looking down its normal: canvas z = 500 - camera z.
  Heightfield hf;
  hf.pitch_mm = 0.5;
  hf.origin_u_mm = -20;
  hf.origin_v_mm = -20;
  hf.canvas_from_camera = Rigid3<frame::Canvas, frame::Camera>(
      Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX())),
      Eigen::Vector3d(0, 0, 500));
  hf.height = Image<float>(81, 81, 1, 0.05f);
  hf.valid = Image<uint8_t>(81, 81, 1, uint8_t(255));
  hf.normal = NormalsFromHeights(hf.height.view(), hf.pitch_mm);
  Map3D map;
  map.xyz = Image<float>(5, 5, 3);
  map.valid = Image<uint8_t>(5, 5, 1, uint8_t(255));
  map.confidence = Image<float>(5, 5, 1, 1.f);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 5; ++x) {  // on the bare canvas, z = 500 in the camera
      map.xyz(x, y, 0) = float(4 * (x - 2));
      map.xyz(x, y, 1) = float(4 * (y - 2));
      map.xyz(x, y, 2) = 500;
    }
  map.valid(4, 4) = 0;
  map.xyz(0, 0, 0) = 400;  // off the heightfield: kept
  const Map3D moved = MapOnHeightfield(map, hf);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 5; ++x) {
      if (!map.valid(x, y)) continue;
      const Eigen::Vector3f p(moved.xyz(x, y, 0), moved.xyz(x, y, 1), moved.xyz(x, y, 2)),
          q(map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2));
      if (x == 0 && y == 0) {
        EXPECT_EQ(p, q) << "off the heightfield";
        continue;
      }
      const Eigen::Vector3d c =
          (hf.canvas_from_camera * Point3<frame::Camera>(p.cast<double>())).xyz;
      EXPECT_NEAR(c.z(), 0.05, 1e-4) << x << ", " << y;
      EXPECT_LT(p.normalized().cross(q.normalized()).norm(), 1e-6) << "on the same ray";
    }
}

}  // namespace
}  // namespace toile::processing
