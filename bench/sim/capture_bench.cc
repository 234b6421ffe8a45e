// The simulated camera: one 1280 x 1024 frame of the default rig (etc/sim-rig.yaml) with 4
// stratified samples a pixel, the lamp on and its shadow rays, Lafortune shading (goal: under
// 1 s on 2 cores), against the renderer's floor in the same run: 1 sample a pixel, ambient light
// only (primary rays alone, no shadow rays). Embree's rays/s are reported for both.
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

}  // namespace
