#include "toile/sim/capture.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <thread>

#include "sim_test_util.h"
#include "toile/core/heightfield.h"
#include "toile/sim/world.h"

namespace toile::sim {
namespace {

constexpr double kPi = std::numbers::pi;

std::unique_ptr<CaptureRenderer> Renderer(const SimRigOptions& rig,
                                          std::shared_ptr<const Painting> painting) {
  auto renderer = CaptureRenderer::Create(rig, std::move(painting));
  EXPECT_TRUE(renderer) << renderer.error().message();
  return renderer ? std::move(*renderer) : nullptr;
}

std::shared_ptr<const Painting> Paint(const SimRigOptions& rig) {
  auto p = GeneratePainting(rig.painting);
  EXPECT_TRUE(p);
  return std::make_shared<const Painting>(std::move(*p));
}

// The first capture of a world lit from a settled arm position, from a given rig.
AnyImage FirstCapture(const SimRigOptions& rig, std::shared_ptr<const Painting> painting) {
  auto world = SimWorld::Create(rig, std::move(painting));
  EXPECT_TRUE(world);
  (*world)->SetLamp(true, 1);
  (*world)->StartMove({40, 35});
  while (!(*world)->Arm().settled) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  return (*world)->Capture(5000, 0, rig.camera.sensor);
}

bool SameBytes(const AnyImage& a, const AnyImage& b) {
  const auto& ia = std::get<Image<uint16_t>>(a);
  const auto& ib = std::get<Image<uint16_t>>(b);
  return ia.size() == ib.size() &&
         std::equal(ia.values().begin(), ia.values().end(), ib.values().begin());
}

TEST(Capture, SameSeedGivesIdenticalBytes) {
  const auto rig = testing::SmallRig();
  // Two paintings generated from the same seed, two worlds, the same capture: the same bytes.
  const AnyImage a = FirstCapture(rig, Paint(rig));
  const AnyImage b = FirstCapture(rig, Paint(rig));
  EXPECT_TRUE(SameBytes(a, b));
  SimRigOptions other = rig;
  other.noise_seed += 1;
  EXPECT_FALSE(SameBytes(a, FirstCapture(other, Paint(rig)))) << "another noise seed, other noise";
}

// The truth's radiometry is that of the scan's frames: a 12-bit sensor scanned in 8 bits reads
// out at 8 (the simulated camera's frames, devices.cc), and so does its truth calibration.
TEST(Capture, TheTruthsRadiometryIsAtTheScansDepth) {
  SimRigOptions rig = testing::SmallRig();
  ASSERT_EQ(rig.camera.sensor.bit_depth, 12);
  for (const auto& [format, full_scale] : {std::pair{drivers::PixelFormat::kBayerRG12, 4095.0},
                                           {drivers::PixelFormat::kBayerRG8, 255.0},
                                           {drivers::PixelFormat::kMono16, 65535.0}}) {
    rig.scan.pixel_format = format;
    auto world = SimWorld::Create(rig);
    ASSERT_TRUE(world) << world.error().message();
    const auto radiometry = (*world)->renderer().TrueCalibration().radiometry;
    ASSERT_TRUE(radiometry);
    EXPECT_EQ(radiometry->full_scale_dn, full_scale);
    const SensorOptions read_out = rig.camera.sensor.AtDepth(drivers::BitDepth(format));
    EXPECT_EQ(radiometry->dark_level_dn, read_out.dark_level_dn);
  }
}

// A Lambertian target under the lamp: the pixel value must be the analytic radiance
// (albedo / pi) I cos(theta) / d^2, through the sensor's gain, within the noise.
TEST(Capture, LambertianTargetMatchesAnalyticRadiance) {
  auto rig = testing::SmallRig();
  rig.ambient_irradiance = 0;
  auto renderer = Renderer(rig, Paint(rig));
  ASSERT_TRUE(renderer);
  TargetState targets;
  targets.white_target = true;
  ASSERT_TRUE(renderer->SetTargets(targets));
  Lighting lighting;
  lighting.lamp_on = true;
  lighting.lamp_intensity_w_sr = rig.arm.lamp_intensity_w_sr;
  lighting.lamp_position = rig.arm.LampPosition({30, 50});
  const Image<float> radiance = renderer->RenderRadiance(lighting, 1);

  // The point the central pixel sees on the target plane z = z0.
  const int u = 100, v = 80;
  auto ray = renderer->camera().RayThroughPixel({double(u), double(v)});
  ASSERT_TRUE(ray);
  const Ray3<frame::Rig> ray_in_rig = renderer->rig_from_camera() * *ray;
  const double z0 = rig.targets.white_target_center_mm[2];
  const double t = (z0 - ray_in_rig.origin.z()) / ray_in_rig.direction.z();
  const Point3<frame::Rig> point = ray_in_rig.At(t);
  const Vector3<frame::Rig> to_lamp = lighting.lamp_position - point;
  const double d_m = to_lamp.norm() * 1e-3;
  const double cos_theta = to_lamp.z() / to_lamp.norm();
  const double expected = rig.targets.white_target_albedo / kPi * lighting.lamp_intensity_w_sr *
                          cos_theta / (d_m * d_m);
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(radiance(u, v, c), expected, expected * 2e-3) << "channel " << c;

  // Through the sensor, with noise: the mean of a patch is the expected DN within 4 standard
  // errors.
  SensorOptions sensor = rig.camera.sensor;
  const double exposure_us = 4000;
  AnyImage frame = Expose(radiance, sensor, exposure_us, 0, 9);
  const auto& image = std::get<Image<uint16_t>>(frame);
  const double electrons = expected * sensor.electrons_per_radiance_us * exposure_us;
  const double expected_dn = sensor.dark_level_dn + electrons / sensor.electrons_per_dn();
  double sum = 0;
  int n = 0;
  for (int y = v - 5; y < v + 5; ++y)
    for (int x = u - 5; x < u + 5; ++x) {
      sum += image(x, y, 1);
      ++n;
    }
  const double sigma_dn =
      std::sqrt(electrons + sensor.read_noise_e * sensor.read_noise_e) / sensor.electrons_per_dn();
  EXPECT_NEAR(sum / n, expected_dn, 4 * sigma_dn / std::sqrt(n) + 0.5 * 1.0);
}

// A tall ridge under a grazing lamp darkens the canvas behind it, and only behind it.
TEST(Capture, TallStrokeCastsAShadowBehindIt) {
  auto rig = testing::SmallRig();
  rig.ambient_irradiance = 0;
  rig.painting.brush_strokes = 0;
  rig.painting.knife_strokes = 0;
  rig.painting.extreme_paint_fraction = 0;
  rig.painting.underpainting_regions = 0;
  rig.painting.frame_height_mm = 1;  // low, so that its own shadow stays near the edges
  auto generated = GeneratePainting(rig.painting);
  ASSERT_TRUE(generated);
  Painting painting = std::move(*generated);
  // A 2 mm ridge across the canvas at x = 10 mm (1 mm wide).
  for (int j = painting.canvas_y0; j < painting.canvas_y0 + painting.canvas_height; ++j)
    for (int i = painting.canvas_x0 + 95; i < painting.canvas_x0 + 105; ++i)
      painting.height_mm(i, j) += 2.0f;
  painting.normal = NormalsFromHeights(painting.height_mm.view(), painting.pitch_mm);
  auto shared = std::make_shared<const Painting>(std::move(painting));
  auto renderer = Renderer(rig, shared);
  ASSERT_TRUE(renderer);

  auto pixel_of = [&](double x_mm, double y_mm) {
    const Point3<frame::Rig> p =
        renderer->rig_from_canvas() * Point3<frame::Canvas>(x_mm, y_mm, 0.03);
    auto px = renderer->camera().Project(renderer->rig_from_camera().Inverse() * p);
    EXPECT_TRUE(px);
    return Eigen::Vector2i(int(std::lround(px->x())), int(std::lround(px->y())));
  };
  auto brightness = [&](const Image<float>& radiance, Eigen::Vector2i px) {
    double sum = 0;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) sum += radiance(px.x() + dx, px.y() + dy, 1);
    return sum / 9;
  };
  // Lamp low in the +x direction (azimuth 0 in the rig = +x of the canvas here): the ridge at
  // x = 10 mm shadows x < 10 mm for 2 / tan(12 deg) = 9.4 mm.
  Lighting from_plus_x{nullptr, true, rig.arm.LampPosition({0, 12}), rig.arm.lamp_intensity_w_sr,
                       0};
  Lighting from_minus_x{nullptr, true, rig.arm.LampPosition({180, 12}), rig.arm.lamp_intensity_w_sr,
                        0};
  const Image<float> lit_plus = renderer->RenderRadiance(from_plus_x, 1);
  const Image<float> lit_minus = renderer->RenderRadiance(from_minus_x, 1);
  const auto behind = pixel_of(7.0, 7.5);   // 3 mm behind the ridge, seen from the +x lamp
  const auto before = pixel_of(13.0, 7.5);  // 3 mm in front of it
  EXPECT_LT(brightness(lit_plus, behind), 0.02 * brightness(lit_plus, before))
      << "the ridge must shadow what is behind it";
  EXPECT_GT(brightness(lit_minus, behind), 0.5 * brightness(lit_plus, before))
      << "lit from the other side it is not in shadow";
  EXPECT_LT(brightness(lit_minus, before), 0.02 * brightness(lit_minus, behind));
}

TEST(Sensor, NoiseStatisticsAsConfigured) {
  SensorOptions sensor;
  sensor.bit_depth = 16;
  sensor.color = false;
  sensor.full_well_e = 60000;
  sensor.read_noise_e = 5;
  sensor.dark_level_dn = 100;
  for (double electrons : {10.0, 2000.0, 30000.0}) {
    const double exposure_us = 1000;
    Image<float> radiance(256, 256, 3,
                          float(electrons / (sensor.electrons_per_radiance_us * exposure_us)));
    const auto frame = Expose(radiance, sensor, exposure_us, 0, 42);
    const auto& image = std::get<Image<uint16_t>>(frame);
    double sum = 0, sum2 = 0;
    for (uint16_t v : image.values()) {
      sum += v;
      sum2 += double(v) * v;
    }
    const double n = image.size();
    const double mean = sum / n, variance = sum2 / n - mean * mean;
    const double g = sensor.electrons_per_dn();
    const double expected_mean = sensor.dark_level_dn + electrons / g;
    const double expected_variance =
        (electrons + sensor.read_noise_e * sensor.read_noise_e) / (g * g) + 1.0 / 12;
    EXPECT_NEAR(mean, expected_mean, 0.02 * std::sqrt(expected_variance) + 0.05)
        << electrons << " e-";
    EXPECT_NEAR(variance, expected_variance, 0.03 * expected_variance) << electrons << " e-";
  }
}

TEST(Sensor, SaturatesAtFullWellAndClipsToTheRange) {
  SensorOptions sensor;  // 12 bit
  Image<float> radiance(64, 64, 3, 1e6f);
  for (double gain_db : {0.0, 12.0}) {
    const auto frame = Expose(radiance, sensor, 10000, gain_db, 1);
    const auto& image = std::get<Image<uint16_t>>(frame);
    for (uint16_t v : image.values()) ASSERT_EQ(v, 4095);
  }
  Image<float> dark(64, 64, 3, 0.f);
  sensor.noise = false;
  const auto frame = Expose(dark, sensor, 10000, 0, 1);
  for (uint16_t v : std::get<Image<uint16_t>>(frame).values()) ASSERT_EQ(v, 64);
  sensor.bit_depth = 8;
  sensor.dark_level_dn = 4;
  const auto eight = Expose(radiance, sensor, 10000, 0, 1);
  ASSERT_TRUE(std::holds_alternative<Image<uint8_t>>(eight));
  EXPECT_EQ(std::get<Image<uint8_t>>(eight)(3, 3, 0), 255);
}

TEST(Capture, ChromeSphereShowsTheLampHighlight) {
  auto rig = testing::SmallRig();
  auto renderer = Renderer(rig, Paint(rig));
  ASSERT_TRUE(renderer);
  TargetState targets;
  targets.sphere = true;
  ASSERT_TRUE(renderer->SetTargets(targets));
  Lighting lighting{nullptr, true, rig.arm.LampPosition({0, 60}), rig.arm.lamp_intensity_w_sr,
                    0.05};
  const Image<float> radiance = renderer->RenderRadiance(lighting, 1);
  // The brightest pixel lies on the sphere, on the side of the lamp (+x), and is far brighter
  // than any diffuse surface.
  float best = 0;
  int bx = 0;
  for (int y = 0; y < radiance.height(); ++y)
    for (int x = 0; x < radiance.width(); ++x)
      if (radiance(x, y, 0) > best) {
        best = radiance(x, y, 0);
        bx = x;
      }
  EXPECT_GT(best, 1000.f);
  EXPECT_GT(bx, radiance.width() / 2);
}

}  // namespace
}  // namespace toile::sim

namespace toile::sim {
namespace {

// An exposure bracket of an unchanged scene renders once; any change of the lighting renders again.
TEST(Capture, BracketOfAnUnchangedSceneRendersOnce) {
  const auto rig = testing::SmallRig();
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world);
  SimWorld& w = **world;
  w.SetLamp(true, 1);
  auto short_exposure =
      w.Capture(200, 0, rig.camera.sensor);  // short enough that nothing saturates
  auto long_exposure = w.Capture(800, 0, rig.camera.sensor);
  EXPECT_EQ(w.captures(), 2u);
  EXPECT_EQ(w.renders(), 1u);
  double sums[2] = {0, 0};
  for (int k = 0; k < 2; ++k)
    for (uint16_t v : std::get<Image<uint16_t>>(k ? long_exposure : short_exposure).values())
      sums[k] += v - 64.0;
  EXPECT_NEAR(sums[1] / sums[0], 4.0, 0.2);  // four times the exposure, four times the signal
  w.SetLamp(true, 0.5);
  (void)w.Capture(2000, 0, rig.camera.sensor);
  EXPECT_EQ(w.renders(), 2u);
  ASSERT_TRUE(w.SetTargets(TargetState::Sphere()));
  (void)w.Capture(2000, 0, rig.camera.sensor);
  EXPECT_EQ(w.renders(), 3u);
}

}  // namespace
}  // namespace toile::sim

namespace toile::sim {
namespace {

// The largest difference between two radiance images, relative to the brightest pixel.
double RelativeDifference(const Image<float>& a, const Image<float>& b) {
  double peak = 0, worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    peak = std::max(peak, double(a.values()[i]));
    worst = std::max(worst, std::abs(double(a.values()[i]) - double(b.values()[i])));
  }
  return peak > 0 ? worst / peak : 1;
}

// A projector-lit scene rendered through its transport is the direct render, up to float
// rounding: with the painting (its shadows, the frame, the wall) and with a board before it,
// for a striped pattern, a dark projector and a second pattern on the same transport.
TEST(Capture, TheProjectorsTransportRendersAsTheScene) {
  const auto rig = testing::SmallRig();
  auto renderer = Renderer(rig, Paint(rig));
  ASSERT_TRUE(renderer);
  const int pw = renderer->projector().width(), ph = renderer->projector().height();
  Image<uint8_t> stripes(pw, ph, 1), ramp(pw, ph, 1);
  for (int y = 0; y < ph; ++y)
    for (int x = 0; x < pw; ++x) {
      stripes(x, y) = (x / 5) % 2 ? 255 : 0;
      ramp(x, y) = uint8_t((x + 3 * y) % 256);
    }
  const Image<float> stripe_light = ProjectorEmission(stripes.view(), rig.projector);
  const Image<float> ramp_light = ProjectorEmission(ramp.view(), rig.projector);
  const auto poses = rig.BoardPoses();
  ASSERT_FALSE(poses.empty());
  for (const TargetState& targets : {TargetState{}, TargetState::Board(poses.front())}) {
    ASSERT_TRUE(renderer->SetTargets(targets));
    RenderStats traced;
    const ProjectorTransport transport =
        renderer->TraceProjectorTransport(rig.ambient_irradiance, 5, &traced);
    EXPECT_GT(traced.rays, 0u);
    EXPECT_FALSE(transport.taps.empty());
    for (const Image<float>* light :
         {&stripe_light, &ramp_light, static_cast<const Image<float>*>(nullptr)}) {
      Lighting lighting;
      lighting.projector = light;
      lighting.ambient_irradiance = rig.ambient_irradiance;
      const Image<float> direct = renderer->RenderRadiance(lighting, 5);
      EXPECT_LT(RelativeDifference(direct, RenderThrough(transport, light)), 1e-5)
          << (targets.board ? "board" : "painting") << (light ? "" : ", projector dark");
    }
  }
}

// The world traces the transport once per placement of the targets while the lamp is off; the
// lamp's frames are rendered directly.
TEST(Capture, ProjectorFramesOfOnePlacementTraceOnce) {
  const auto rig = testing::SmallRig();
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world);
  SimWorld& w = **world;
  const int pw = w.renderer().projector().width(), ph = w.renderer().projector().height();
  RenderStats stats;
  uint64_t traced = 0;
  for (int k = 0; k < 3; ++k) {
    Image<uint8_t> pattern(pw, ph, 1, uint8_t(80 * k));
    w.SetProjection(
        std::make_shared<const Image<float>>(ProjectorEmission(pattern.view(), rig.projector)));
    (void)w.Capture(2000, 0, rig.camera.sensor, &stats);
    traced += stats.rays > 0;
  }
  EXPECT_EQ(w.renders(), 3u);
  EXPECT_EQ(traced, 1u) << "one trace for three patterns";
  ASSERT_TRUE(w.SetTargets(TargetState::Board(rig.BoardPoses().front())));
  (void)w.Capture(2000, 0, rig.camera.sensor, &stats);
  EXPECT_GT(stats.rays, 0u) << "a new placement, a new trace";
  w.SetLamp(true, 1);
  (void)w.Capture(2000, 0, rig.camera.sensor, &stats);
  EXPECT_GT(stats.rays, 0u) << "the lamp's frame is traced";
}

}  // namespace
}  // namespace toile::sim
