// The simulated camera: one 1280 x 1024 frame of the default rig (etc/sim-rig.yaml) with 4
// stratified samples a pixel, the lamp on and its shadow rays, Lafortune shading (goal: under
// 1 s on 2 cores), against the renderer's floor in the same run: 1 sample a pixel, ambient light
// only (primary rays alone, no shadow rays). Embree's rays/s are reported for both.
// A projector pattern with the lamp off (structured light, calibration boards), rendered by
// tracing the scene (the baseline) and through the scene's projector transport, traced once.
// The sensor's exposure of that frame (shot and read noise, 12-bit RGB), against its floor in
// the same run: the same conversion to DN without the noise.
#include <benchmark/benchmark.h>

#include "toile/sim/capture.h"

namespace {

using namespace toile;
using namespace toile::sim;

struct Fixture {
  SimRigOptions rig;
  std::shared_ptr<const Painting> painting;
  Fixture() {
    rig = LoadSimRig(std::string(TOILE_SOURCE_DIR) + "/etc/sim-rig.yaml").value();
    painting = std::make_shared<const Painting>(GeneratePainting(rig.painting).value());
  }
};

Fixture& Shared() {
  static Fixture fixture;
  return fixture;
}

void Render(benchmark::State& state, int samples, bool lamp) {
  Fixture& f = Shared();
  SimRigOptions rig = f.rig;
  rig.camera.samples_per_pixel = samples;
  auto renderer = CaptureRenderer::Create(rig, f.painting).value();
  Lighting lighting;
  lighting.lamp_on = lamp;
  lighting.lamp_intensity_w_sr = rig.arm.lamp_intensity_w_sr;
  lighting.lamp_position = rig.arm.LampPosition({30, 35});
  lighting.ambient_irradiance = rig.ambient_irradiance;
  uint64_t rays = 0;
  double seconds = 0;
  uint64_t key = 0;
  for (auto _ : state) {
    RenderStats stats;
    auto radiance = renderer->RenderRadiance(lighting, ++key, &stats);
    benchmark::DoNotOptimize(radiance.data());
    rays += stats.rays;
    seconds += stats.seconds;
  }
  state.counters["Mrays/s"] = rays / seconds / 1e6;
  state.counters["rays/frame"] = double(rays) / state.iterations();
}

void BM_Frame1280x1024_Baseline(benchmark::State& state) { Render(state, 1, false); }
BENCHMARK(BM_Frame1280x1024_Baseline)->Unit(benchmark::kMillisecond)->MinTime(4)->UseRealTime();

void BM_Frame1280x1024_Toile(benchmark::State& state) { Render(state, 4, true); }
BENCHMARK(BM_Frame1280x1024_Toile)->Unit(benchmark::kMillisecond)->MinTime(4)->UseRealTime();

// A projector frame of the default rig: stripes, the lamp off.
struct ProjectorScene {
  std::unique_ptr<CaptureRenderer> renderer;
  Image<float> emission;
  Lighting lighting;
  ProjectorScene() {
    Fixture& f = Shared();
    renderer = CaptureRenderer::Create(f.rig, f.painting).value();
    Image<uint8_t> stripes(renderer->projector().width(), renderer->projector().height(), 1);
    for (int y = 0; y < stripes.height(); ++y)
      for (int x = 0; x < stripes.width(); ++x) stripes(x, y) = (x / 4) % 2 ? 255 : 0;
    emission = ProjectorEmission(stripes.view(), f.rig.projector);
    lighting.projector = &emission;
    lighting.ambient_irradiance = f.rig.ambient_irradiance;
  }
};

void BM_ProjectorFrame1280x1024_Baseline(benchmark::State& state) {
  ProjectorScene scene;
  for (auto _ : state) {
    auto radiance = scene.renderer->RenderRadiance(scene.lighting, 1);
    benchmark::DoNotOptimize(radiance.data());
  }
}
BENCHMARK(BM_ProjectorFrame1280x1024_Baseline)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(4)
    ->UseRealTime();

void BM_ProjectorFrame1280x1024_Toile(benchmark::State& state) {
  ProjectorScene scene;
  RenderStats traced;
  const ProjectorTransport transport =
      scene.renderer->TraceProjectorTransport(scene.lighting.ambient_irradiance, 1, &traced);
  for (auto _ : state) {
    auto radiance = RenderThrough(transport, &scene.emission);
    benchmark::DoNotOptimize(radiance.data());
  }
  state.counters["trace_ms"] = 1000 * traced.seconds;
  state.counters["transport_MB"] = double(transport.bytes()) / 1e6;
}
BENCHMARK(BM_ProjectorFrame1280x1024_Toile)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(4)
    ->UseRealTime();

void Exposure(benchmark::State& state, bool noise) {
  ProjectorScene scene;
  const Image<float> radiance = scene.renderer->RenderRadiance(scene.lighting, 1);
  SensorOptions sensor = Shared().rig.camera.sensor;
  sensor.noise = noise;
  uint64_t key = 0;
  for (auto _ : state) {
    AnyImage frame = Expose(radiance, sensor, 20000, 0, ++key);
    benchmark::DoNotOptimize(frame);
  }
  state.counters["s/sample"] =
      benchmark::Counter(double(radiance.size()), benchmark::Counter::kIsIterationInvariantRate |
                                                      benchmark::Counter::kInvert);
}

void BM_Exposure1280x1024_Baseline(benchmark::State& state) { Exposure(state, false); }
BENCHMARK(BM_Exposure1280x1024_Baseline)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Exposure1280x1024_Toile(benchmark::State& state) { Exposure(state, true); }
BENCHMARK(BM_Exposure1280x1024_Toile)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
