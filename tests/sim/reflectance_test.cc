// The reflectance fit against the simulated painting's truth: samples, shadow rejection and the
// per-texel Lafortune fit, with the true geometry and calibration (the scan is the only
// measurement), and what shadow rejection buys.
#include "toile/processing/reflectance/reflectance.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <tuple>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/core/image_io.h"
#include "toile/daemon/sim_truth.h"
#include "toile/processing/reflectance/rti.h"

namespace toile::sim {
namespace {

using processing::Heightfield;
using processing::ReflectanceOptions;
using processing::ReflectanceResult;

// The canvas's true heightfield and its surroundings (daemon/sim_truth.h).
std::pair<Heightfield, Heightfield> TrueGeometry(const CaptureRenderer& renderer) {
  daemon::TrueGeometry truth = daemon::TrueGeometryOf(renderer);
  return {std::move(truth.heightfield), std::move(truth.surroundings)};
}

// Median relative errors against the truth over the fitted texels; rho_s and k where the true
// rho_s > 0.05; the signed rho_d error over the texels where some light was shadowed.
struct TruthScore {
  double rho_d = 0, rho_s = 0, k = 0, rho_d_bias_shadowed = 0;
  size_t texels = 0, specular = 0, shadowed = 0;
};

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TruthScore Score(const Painting& p, const ReflectanceResult& r) {
  std::vector<double> d, s, k, bias;
  TruthScore out;
  const auto& m = r.maps;
  for (int j = 0; j < m.fitted.height(); ++j)
    for (int i = 0; i < m.fitted.width(); ++i) {
      if (!m.fitted(i, j)) continue;
      ++out.texels;
      const LafortuneMaterial& truth = p.MaterialAt(p.canvas_x0 + i, p.canvas_y0 + j);
      for (int c = 0; c < 3; ++c) {
        d.push_back(std::abs(m.rho_d(i, j, c) / truth.rho_d[c] - 1));
        if (m.shadowed(i, j) >= ReflectanceOptions{}.shadowed_texel_lights)
          bias.push_back(m.rho_d(i, j, c) / truth.rho_d[c] - 1);
      }
      out.shadowed += m.shadowed(i, j) >= ReflectanceOptions{}.shadowed_texel_lights;
      if (truth.rho_s[0] > 0.05) {
        ++out.specular;
        for (int c = 0; c < 3; ++c) s.push_back(std::abs(m.rho_s(i, j, c) / truth.rho_s[c] - 1));
        k.push_back(std::abs(m.lobe(i, j, 3) / truth.lobe.k - 1));
      }
    }
  out.rho_d = Median(d);
  out.rho_s = Median(s);
  out.k = Median(k);
  out.rho_d_bias_shadowed = Median(bias);
  return out;
}

void Print(const char* name, const ReflectanceResult& r, const TruthScore& t) {
  const auto& rep = r.report;
  std::printf(
      "%s: %zu texels fitted (%zu too few), %d lights (%d held out); samples ok %zu shadowed %zu "
      "occluded %zu grazing %zu saturated %zu dark %zu outside %zu mixed %zu partly shadowed %zu "
      "(%zu texels fitted with them); median errors rho_d %.2f %% "
      "rho_s %.2f %% k %.2f %% (%zu specular texels); rho_d bias where shadowed %+.2f %% (%zu "
      "texels); held-out PSNR %.2f dB (shadowed texels %.2f dB); fit RMS median %.4f; %.2f s "
      "sampling, %.2f s fitting\n",
      name, rep.fitted, rep.too_few, rep.lights, rep.held_out_lights, rep.samples[0],
      rep.samples[1], rep.samples[2], rep.samples[4], rep.samples[5], rep.samples[6],
      rep.samples[3], rep.samples[7], rep.samples[8], rep.fitted_second_class, 100 * t.rho_d,
      100 * t.rho_s, 100 * t.k, t.specular, 100 * t.rho_d_bias_shadowed, t.shadowed,
      rep.holdout_psnr_db, rep.holdout_psnr_shadowed_texels_db, rep.rms_median, rep.sample_seconds,
      rep.fit_seconds);
}

SimRigOptions ReflectanceRig() {
  SimRigOptions rig = testing::SmallRig();
  rig.scan.geometry = false;
  rig.scan.rings = acquisition::ScanOptions{}.rings;  // the standard 64 positions
  rig.scan.reflectance_exposures_us = {400, 3000, 20000};
  // A pixel of 0.05 mm, finer than the truth's 0.1 mm texels: each texel's samples are close to
  // point samples of its own surface, as a heightfield measured at the camera's pitch is.
  rig.camera.intrinsics.width = 440;
  rig.camera.intrinsics.height = 340;
  rig.camera.intrinsics.fx = rig.camera.intrinsics.fy = 9400;
  return rig;
}

// The reflectance scan of ReflectanceRig with the truth's geometry and calibration, fitted with
// and without shadow rejection (every 8th lamp position held out).
struct Fits {
  ReflectanceResult with, without, banded;  // banded: with, in bands of 16 MB of samples
  ReflectanceResult unshared;  // with, each texel tracing its footprint's shadow rays itself
  TruthScore t_with, t_without;
  // With `ablations`: with, but each sample in its texel's own normal (footprint_px 0), and
  // with every lobe kept however it extrapolates (lobe_evidence 0, max_peak_ratio 0).
  ReflectanceResult own_normal, every_lobe;
};

Fits ScanAndFit(const std::filesystem::path& dir, bool ablations = false) {
  const SimRigOptions rig = ReflectanceRig();
  auto world = SimWorld::Create(rig);
  EXPECT_TRUE(world) << world.error().message();
  testing::ScanInto(rig, *world, dir / "scan");
  auto rec = ReadRecording(dir / "scan");
  EXPECT_TRUE(rec) << rec.error().message();
  const CaptureRenderer& renderer = (*world)->renderer();
  const auto [hf, surroundings] = TrueGeometry(renderer);
  const RigCalibration calibration = renderer.TrueCalibration();
  const std::vector<processing::ReflectanceView> views{{&*rec, {}}};
  ReflectanceOptions options;
  options.holdout = 8;
  Fits out;
  for (bool rejection : {true, false}) {
    options.shadow_rejection = rejection;
    auto fit = processing::FitReflectance(views, hf, &surroundings, calibration, options);
    EXPECT_TRUE(fit) << fit.error().message();
    if (!fit) return out;
    const TruthScore score = Score(renderer.painting(), *fit);
    Print(rejection ? "shadow rejection on" : "shadow rejection off", *fit, score);
    (rejection ? out.with : out.without) = std::move(*fit);
    (rejection ? out.t_with : out.t_without) = score;
  }
  options.shadow_rejection = true;
  options.max_sample_memory_mb = 8;
  auto banded = processing::FitReflectance(views, hf, &surroundings, calibration, options);
  EXPECT_TRUE(banded) << banded.error().message();
  if (banded) out.banded = std::move(*banded);
  options.max_sample_memory_mb = ReflectanceOptions{}.max_sample_memory_mb;
  options.share_footprint_rays = false;
  auto unshared = processing::FitReflectance(views, hf, &surroundings, calibration, options);
  EXPECT_TRUE(unshared) << unshared.error().message();
  if (unshared) out.unshared = std::move(*unshared);
  options.share_footprint_rays = true;
  EXPECT_TRUE(processing::WriteReflectanceFigures(dir / "figures", out.with.maps));
  if (ablations) {
    options.max_sample_memory_mb = ReflectanceOptions{}.max_sample_memory_mb;
    ReflectanceOptions own = options, every = options;
    own.footprint_px = 0;
    every.fit.lobe_evidence = 0;
    every.fit.max_peak_ratio = 0;
    for (auto [o, target, name] : {std::tuple{&own, &out.own_normal, "the texel's own normal"},
                                   std::tuple{&every, &out.every_lobe, "every lobe kept"}}) {
      auto fit = processing::FitReflectance(views, hf, &surroundings, calibration, *o);
      EXPECT_TRUE(fit) << fit.error().message();
      if (!fit) return out;
      Print(name, *fit, Score(renderer.painting(), *fit));
      *target = std::move(*fit);
    }
  }
  return out;
}

TEST(Reflectance, FitMatchesTheTruthAndShadowRejectionPaysForItself) {
  toile::testing::TempDir dir;
  const Fits f = ScanAndFit(dir.path());
  const auto& with = f.with.report;
  EXPECT_GT(with.fitted, 0.95 * double(with.texels));
  EXPECT_GT(with.samples[size_t(processing::SampleStatus::kShadowed)], 0u);
  EXPECT_GT(with.ambient_frames, 0u);
  // Bounded memory: in bands, each reading every photo again, the same maps.
  EXPECT_EQ(with.bands, 1);
  EXPECT_GT(f.banded.report.bands, 1);
  EXPECT_EQ(f.banded.report.fitted, with.fitted);
  ASSERT_EQ(f.banded.maps.rho_d.size(), f.with.maps.rho_d.size());
  EXPECT_TRUE(std::equal(f.banded.maps.lobe.values().begin(), f.banded.maps.lobe.values().end(),
                         f.with.maps.lobe.values().begin(), [](float a, float b) {
                           return a == b || (std::isnan(a) && std::isnan(b));
                         }));
  // A texel's shadow ray shared with its neighbours' footprints decides as each tracing its own:
  // every sample's status, and so every map, the same.
  EXPECT_TRUE(std::equal(std::begin(with.samples), std::end(with.samples),
                         std::begin(f.unshared.report.samples)));
  EXPECT_EQ(f.unshared.report.fitted, with.fitted);
  EXPECT_TRUE(std::equal(f.unshared.maps.lobe.values().begin(), f.unshared.maps.lobe.values().end(),
                         f.with.maps.lobe.values().begin(), [](float a, float b) {
                           return a == b || (std::isnan(a) && std::isnan(b));
                         }));
  // The goals on the material.
  EXPECT_LE(f.t_with.rho_d, 0.02);
  EXPECT_GT(f.t_with.specular, 1000u);
  EXPECT_LE(f.t_with.rho_s, 0.10);
  EXPECT_LE(f.t_with.k, 0.15);
  // What the rejection buys behind the strokes: a better held-out rendering, no dark bias.
  EXPECT_GT(f.t_with.shadowed, 1000u);
  EXPECT_GT(with.holdout_psnr_shadowed_texels_db,
            f.without.report.holdout_psnr_shadowed_texels_db + 0.5);
  EXPECT_LT(f.t_without.rho_d_bias_shadowed, -0.01);
  EXPECT_GT(f.t_with.rho_d_bias_shadowed, -0.005);
}

// The held-out goal: the fit rendered for the lamp positions it never saw, against their
// captures. Each part of what reaches it is measured against its absence in the same test:
// the footprint's normal (footprint_px 0: the texel's own), the lobe's evidence and peak bounds.
TEST(Reflectance, HeldOutPsnrReaches38Db) {
  toile::testing::TempDir dir;
  const Fits f = ScanAndFit(dir.path(), /*ablations=*/true);
  EXPECT_GE(f.with.report.holdout_psnr_db, 38.0);
  EXPECT_GT(f.with.report.samples[size_t(processing::SampleStatus::kMixed)], 0u);
  EXPECT_GT(f.with.report.holdout_psnr_db, f.own_normal.report.holdout_psnr_db + 1);
  EXPECT_GT(f.with.report.holdout_psnr_db, f.every_lobe.report.holdout_psnr_db + 0.5);
  // Each held-out lamp position's score, and the whole one made of theirs.
  const auto& r = f.with.report;
  ASSERT_EQ(r.holdout_lights.size(), size_t(r.held_out_lights));
  size_t samples = 0;
  double squared_error = 0;
  for (const processing::HeldOutLight& l : r.holdout_lights) {
    EXPECT_EQ(l.light % 8, 7) << "every 8th lamp position";
    EXPECT_GT(l.elevation_deg, 5);
    EXPECT_LT(l.elevation_deg, 90);
    std::printf("  held out: lamp position %d at %.1f deg: %.2f dB over %zu samples\n", l.light,
                l.elevation_deg, l.psnr_db, l.samples);
    // The frame stands 15 mm over this small canvas: at 10 degrees its shadow covers it all.
    EXPECT_TRUE(l.samples > 0 || l.elevation_deg < 11) << l.light;
    samples += l.samples;
    squared_error += double(l.samples) * std::pow(10.0, -l.psnr_db / 10);
  }
  EXPECT_EQ(samples, r.holdout_samples);
  EXPECT_NEAR(10 * std::log10(double(samples) / squared_error), r.holdout_psnr_db, 1e-6);
}

// One texel's exact samples of `truth` seen from `v`, under lamps at random over the hemisphere
// above 8.6 degrees of elevation.
struct SyntheticTexel {
  std::vector<float> px, py, pz, value[3];

  SyntheticTexel(const LafortuneMaterial& truth, const double* v, int n, std::mt19937& rng)
      : truth_(truth), v_{v[0], v[1], v[2]} {
    std::uniform_real_distribution<double> uniform(0, 1);
    for (int i = 0; i < n; ++i) {
      const double az = 2 * M_PI * uniform(rng), el = std::asin(0.15 + 0.85 * uniform(rng));
      const double l[3] = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
      Add(l);
    }
  }
  // Sample i lit from l instead.
  void Set(size_t i, const double* l) {
    px[i] = float(v_[0] * l[0]);
    py[i] = float(v_[1] * l[1]);
    pz[i] = float(v_[2] * l[2]);
    const auto f = LafortuneBrdfRgb(truth_, v_.data(), l);
    for (int c = 0; c < 3; ++c) value[c][i] = float(f[c]);
  }
  processing::TexelSamples Samples() const {
    return {int(px.size()), px, py, pz, {value[0], value[1], value[2]}};
  }

 private:
  void Add(const double* l) {
    for (auto* x : {&px, &py, &pz, &value[0], &value[1], &value[2]}) x->push_back(0);
    Set(px.size() - 1, l);
  }
  LafortuneMaterial truth_;
  std::array<double, 3> v_;  // its own copy: the caller's array may not outlive it
};

// The fit alone on synthetic samples: exact data give the material back; the Ceres baseline
// solves the same objective to the same cost; too few samples leave the texel unfitted.
TEST(Reflectance, LafortuneFitRecoversAMaterialAndAgreesWithCeres) {
  std::mt19937 rng(4);
  LafortuneMaterial truth;
  truth.rho_d = {0.15, 0.08, 0.03};
  truth.rho_s = {1.2, 1.1, 1.0};
  truth.lobe = {-1.05, -0.95, 1, 35};
  const double v[3] = {0.15, -0.1, std::sqrt(1 - 0.0325)};
  SyntheticTexel texel(truth, v, 64, rng);
  // A few lights near the mirror direction, where the lobe is measured.
  for (int i = 0; i < 6; ++i) {
    const double lx = -v[0] + 0.04 * (i - 3), ly = -v[1] + 0.03 * (i % 2);
    const double l[3] = {lx, ly, std::sqrt(1 - lx * lx - ly * ly)};
    texel.Set(size_t(i), l);
  }
  const processing::TexelSamples samples = texel.Samples();
  processing::LafortuneFitOptions options;
  options.lobe_prior = 0;         // exact data: nothing to hold the lobe to
  options.grey_specular = false;  // the truth's highlight is coloured
  const auto ours = processing::FitLafortune(samples, options);
  ASSERT_TRUE(ours.fitted);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(ours.material.rho_d[c], truth.rho_d[c], 1e-3 * truth.rho_d[c]) << c;
    EXPECT_NEAR(ours.material.rho_s[c], truth.rho_s[c], 1e-2 * truth.rho_s[c]) << c;
  }
  EXPECT_NEAR(ours.material.lobe.k, truth.lobe.k, 0.01 * truth.lobe.k);
  EXPECT_LT(ours.rms, 1e-4);
  const auto ceres = processing::FitLafortuneCeres(samples, options);
  ASSERT_TRUE(ceres.fitted);
  EXPECT_LE(ours.cost, ceres.cost * 1.01 + 1e-10);

  // One grey rho_s for the three colours: it cannot fit a coloured highlight as well, and the
  // Ceres baseline solves the same constrained objective.
  options.grey_specular = true;
  const auto grey = processing::FitLafortune(samples, options);
  ASSERT_TRUE(grey.fitted);
  EXPECT_EQ(grey.material.rho_s[0], grey.material.rho_s[1]);
  EXPECT_EQ(grey.material.rho_s[0], grey.material.rho_s[2]);
  EXPECT_NEAR(grey.material.rho_s[0], 1.1, 0.05);
  EXPECT_GT(grey.cost, ours.cost);
  const auto grey_ceres = processing::FitLafortuneCeres(samples, options);
  ASSERT_TRUE(grey_ceres.fitted);
  EXPECT_EQ(grey_ceres.material.rho_s[0], grey_ceres.material.rho_s[2]);
  EXPECT_LE(grey.cost, grey_ceres.cost * 1.01 + 1e-10);
  options.grey_specular = false;

  processing::TexelSamples few{
      5,
      std::span(texel.px).first(5),
      std::span(texel.py).first(5),
      std::span(texel.pz).first(5),
      {std::span(texel.value[0]).first(5), std::span(texel.value[1]).first(5),
       std::span(texel.value[2]).first(5)}};
  EXPECT_FALSE(processing::FitLafortune(few, options).fitted);
  processing::LafortuneFitOptions bad;
  bad.max_k = 0.5;
  EXPECT_FALSE(bad.Validate());
}

// A lobe beyond max_lobe_xy rises towards grazing as |C|^k: the fit holds it at the bound, both
// solvers alike, and the bound's range is validated.
TEST(Reflectance, LafortuneFitHoldsTheLobeWithinItsBound) {
  std::mt19937 rng(11);
  LafortuneMaterial truth;
  truth.rho_d = {0.2, 0.1, 0.05};
  truth.rho_s = {0.5, 0.5, 0.5};
  truth.lobe = {-2.2, -2.2, 1, 12};
  const double v[3] = {0.45, -0.35, std::sqrt(1 - 0.325)};
  const SyntheticTexel texel(truth, v, 64, rng);
  const processing::TexelSamples samples = texel.Samples();
  processing::LafortuneFitOptions options;
  options.lobe_prior = 0;
  options.max_lobe_xy = 3;  // wide enough: the truth comes back
  const auto free = processing::FitLafortune(samples, options);
  ASSERT_TRUE(free.fitted);
  EXPECT_NEAR(free.material.lobe.cx, -2.2, 0.05);
  options.max_lobe_xy = 1.5;
  for (const auto& fit : {processing::FitLafortune(samples, options),
                          processing::FitLafortuneCeres(samples, options)}) {
    ASSERT_TRUE(fit.fitted);
    EXPECT_GE(fit.material.lobe.cx, -1.5);
    EXPECT_GE(fit.material.lobe.cy, -1.5);
    EXPECT_LT(fit.material.lobe.cx, -1.4);  // held at the bound, not pulled back to the mirror
    EXPECT_GT(fit.rms, free.rms);
  }
  for (double bad : {0.5, 3.5, std::nan("")}) {
    options.max_lobe_xy = bad;
    EXPECT_FALSE(options.Validate()) << bad;
  }
}

// Bad input: each refusal names what is missing.
TEST(Reflectance, RefusesWhatItCannotFit) {
  const SimRigOptions rig = testing::SmallRig();
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  const auto [hf, surroundings] = TrueGeometry((*world)->renderer());
  RigCalibration calibration = (*world)->renderer().TrueCalibration();
  Recording empty;
  empty.directory = "/nowhere/session";
  const std::vector<processing::ReflectanceView> views{{&empty, {}}};
  auto no_lamp = processing::FitReflectance(views, hf, &surroundings, calibration, {});
  ASSERT_FALSE(no_lamp);
  EXPECT_NE(no_lamp.error().message().find("/nowhere/session"), std::string::npos);
  EXPECT_NE(no_lamp.error().message().find("no reflectance stream"), std::string::npos);
  calibration.radiometry.reset();
  auto no_radiometry = processing::FitReflectance(views, hf, &surroundings, calibration, {});
  ASSERT_FALSE(no_radiometry);
  EXPECT_NE(no_radiometry.error().message().find("toile calibrate radiometry"), std::string::npos);
  ReflectanceOptions bad;
  bad.fit.min_k = 0.5;
  auto invalid = processing::FitReflectance(views, hf, &surroundings, calibration, bad);
  ASSERT_FALSE(invalid);
  EXPECT_NE(invalid.error().message().find("min_k"), std::string::npos);
}

// A lamp scale far too small (a broken radiometry) puts every sample's value beyond what a
// sample holds (half's 65504): each counts as saturated, none is kept as infinite, nothing is
// fitted on them; the same scan with the true scale has its samples ok.
TEST(Reflectance, ValuesBeyondWhatASampleHoldsCountAsSaturated) {
  SimRigOptions rig = testing::SmallRig();
  rig.scan.geometry = false;
  rig.scan.rings = {{30, 6, 0}, {60, 4, 0}};
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  toile::testing::TempDir dir;
  testing::ScanInto(rig, *world, dir / "scan");
  auto rec = ReadRecording(dir / "scan");
  ASSERT_TRUE(rec) << rec.error().message();
  const auto [hf, surroundings] = TrueGeometry((*world)->renderer());
  RigCalibration calibration = (*world)->renderer().TrueCalibration();
  const std::vector<processing::ReflectanceView> views{{&*rec, {}}};
  ReflectanceOptions options;
  auto fair = processing::FitReflectance(views, hf, &surroundings, calibration, options);
  ASSERT_TRUE(fair) << fair.error().message();
  const size_t ok = fair->report.samples[size_t(processing::SampleStatus::kOk)];
  EXPECT_GT(ok, 1000u);
  EXPECT_GT(fair->report.fitted, 0u);
  for (double& scale : calibration.radiometry->lamp_scale) scale *= 1e-9;
  auto broken = processing::FitReflectance(views, hf, &surroundings, calibration, options);
  ASSERT_TRUE(broken) << broken.error().message();
  EXPECT_EQ(broken->report.samples[size_t(processing::SampleStatus::kOk)], 0u);
  EXPECT_GE(broken->report.samples[size_t(processing::SampleStatus::kSaturated)], ok);
  EXPECT_EQ(broken->report.fitted, 0u);
}

// An RTI capture of an object that is not flat: a painting of tall impasto under the 64-position
// plan, exported as .lp + PNG images into `dir`.
processing::LightFile ExportedRtiCapture(const toile::testing::TempDir& dir) {
  SimRigOptions rig = ReflectanceRig();
  rig.painting.impasto_min_mm = 1;
  rig.painting.impasto_max_mm = 4;
  rig.painting.brush_strokes = 30;
  rig.painting.frame_height_mm = 1;  // an object on a board: its relief, not a frame, in the way
  auto world = SimWorld::Create(rig);
  EXPECT_TRUE(world) << world.error().message();
  if (!world) return {};
  testing::ScanInto(rig, *world, dir / "scan");
  auto rec = ReadRecording(dir / "scan");
  EXPECT_TRUE(rec) << rec.error().message();
  if (!rec) return {};
  const auto [hf, surroundings] = TrueGeometry((*world)->renderer());
  auto exported =
      processing::ExportRti(*rec, hf, (*world)->renderer().TrueCalibration(), dir / "rti");
  EXPECT_TRUE(exported) << exported.error().message();
  return exported ? *exported : processing::LightFile{};
}

void PrintBaselines(const processing::RtiResult& fit) {
  for (const auto& b : fit.baselines)
    std::printf("  %s %s: %.2f dB, %d coefficients a pixel and colour\n", b.name.c_str(),
                b.variant.c_str(), b.psnr_db, b.coefficients);
}

// The capture imported and fitted with every 8th light held out: the Lafortune fit on
// photometric-stereo normals renders the held-out lights better than each of the RTI
// community's bases on the same lights (PTM, HSH 2-4, RBF at its best width), read from PNG or
// JPEG.
TEST(Reflectance, RtiImportBeatsEveryRtiBasisOnHeldOutLights) {
  toile::testing::TempDir dir;
  const processing::LightFile exported = ExportedRtiCapture(dir);
  ASSERT_EQ(exported.images.size(), 64u);
  auto lights = processing::ReadLightFile(dir / "rti" / "lights.lp");
  ASSERT_TRUE(lights) << lights.error().message();
  for (size_t k = 0; k < 64; ++k)
    EXPECT_LT((lights->directions[k] - exported.directions[k]).norm(), 1e-6);
  processing::RtiOptions options;
  options.holdout = 8;
  auto fit = processing::FitRti(*lights, options);
  ASSERT_TRUE(fit) << fit.error().message();
  std::printf("RTI capture (64 lights, %d held out): Lafortune %.2f dB, PTM %.2f dB\n",
              fit->held_out, fit->lafortune_psnr_db, fit->ptm_psnr_db);
  PrintBaselines(*fit);
  ASSERT_EQ(fit->baselines.size(), 5u);  // PTM, HSH2, HSH3, HSH4, RBF
  EXPECT_EQ(fit->baselines[0].name, "PTM");
  EXPECT_EQ(fit->baselines[0].psnr_db, fit->ptm_psnr_db);
  EXPECT_EQ(fit->held_out, 8);
  for (const auto& b : fit->baselines) EXPECT_GT(fit->lafortune_psnr_db, b.psnr_db) << b.name;
  ASSERT_TRUE(processing::WriteRti(dir / "fit", *fit, options));
  EXPECT_TRUE(std::filesystem::exists(dir / "fit" / "normals.png"));

  // The same capture as a camera gives it: JPEG images (quality 95), read as they are.
  std::ofstream lp(dir / "rti" / "jpeg.lp");
  lp << exported.images.size() << "\n";
  for (size_t k = 0; k < exported.images.size(); ++k) {
    const cv::Mat png =
        cv::imread((dir / "rti" / exported.images[k]).string(), cv::IMREAD_UNCHANGED);
    const std::string jpeg = fmt::format("light_{:03}.jpg", k);
    ASSERT_TRUE(cv::imwrite((dir / "rti" / jpeg).string(), png, {cv::IMWRITE_JPEG_QUALITY, 95}));
    const Eigen::Vector3d& d = exported.directions[k];
    lp << fmt::format("{} {:.9f} {:.9f} {:.9f}\n", jpeg, d.x(), d.y(), d.z());
  }
  lp.close();
  auto jpeg_lights = processing::ReadLightFile(dir / "rti" / "jpeg.lp");
  ASSERT_TRUE(jpeg_lights) << jpeg_lights.error().message();
  auto jpeg_fit = processing::FitRti(*jpeg_lights, options);
  ASSERT_TRUE(jpeg_fit) << jpeg_fit.error().message();
  std::printf("the same as JPEG: Lafortune %.2f dB\n", jpeg_fit->lafortune_psnr_db);
  PrintBaselines(*jpeg_fit);
  for (const auto& b : jpeg_fit->baselines)
    EXPECT_GT(jpeg_fit->lafortune_psnr_db, b.psnr_db) << b.name;
  EXPECT_GT(jpeg_fit->lafortune_psnr_db, fit->lafortune_psnr_db - 3);
}

// A .lp's faults, each named by its file and line.
TEST(Reflectance, LightFileFaultsNameTheLine) {
  toile::testing::TempDir dir;
  std::filesystem::create_directories(dir.path());
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
  };
  Image<uint8_t> small(4, 4, 3, uint8_t(100)), other(5, 4, 3, uint8_t(100));
  ASSERT_TRUE(WriteImage(dir / "a.png", small.view()));
  ASSERT_TRUE(WriteImage(dir / "b.png", other.view()));
  auto error_of = [&](const std::filesystem::path& lp) {
    auto r = processing::ReadLightFile(lp);
    return r ? std::string() : r.error().message();
  };
  EXPECT_NE(error_of(write("count.lp", "3\na.png 0 0 1\na.png 0 0.5 0.8\n"))
                .find("count.lp:1: the count says 3 images, the file lists 2"),
            std::string::npos);
  EXPECT_NE(error_of(write("nan.lp", "2\na.png 0 0 1\na.png nan 0 1\n")).find("nan.lp:3"),
            std::string::npos);
  EXPECT_NE(error_of(write("zero.lp", "2\na.png 0 0 1\na.png 0 0 0\n"))
                .find("zero.lp:3: the light direction is zero"),
            std::string::npos);
  EXPECT_NE(error_of(write("missing.lp", "1\nC:\\captures\\gone.jpg 0 0 1\n"))
                .find("missing.lp:2: image 'C:\\captures\\gone.jpg' not found"),
            std::string::npos);
  // A Windows path whose file lies beside the .lp is found there.
  auto beside =
      processing::ReadLightFile(write("beside.lp", "1\r\nH:\\RTI\\a.png 0.1 0.2 0.9\r\n"));
  ASSERT_TRUE(beside) << beside.error().message();
  EXPECT_EQ(beside->images[0].filename(), "a.png");
  EXPECT_NEAR(beside->directions[0].norm(), 1, 1e-12);
  // Images of different sizes: the fit names the odd one.
  std::string lp = "8\n";
  for (int k = 0; k < 8; ++k)
    lp += fmt::format("{} {} {} 1\n", k == 5 ? "b.png" : "a.png", 0.1 * k, 0.05 * k);
  auto sizes = processing::ReadLightFile(write("sizes.lp", lp));
  ASSERT_TRUE(sizes) << sizes.error().message();
  auto fit = processing::FitRti(*sizes, {});
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().message().find("b.png: 5x4, the first image is 4x4"), std::string::npos);
}

}  // namespace
}  // namespace toile::sim
