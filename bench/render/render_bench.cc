// The renderer on the default painting's copy, 1024 x 768, one ray a pixel, each against its
// baseline in the same process: adaptive against relief mapping of the whole plane at far/front
// (the goal: >= 3x on GL), adaptive against the mesh at framed/grazing, and the GL backend
// against the CPU reference.
#include <benchmark/benchmark.h>

#include "../../tests/render/truth_copy.h"

namespace {

using namespace toile::render;

struct Setup {
  std::shared_ptr<const DigitalCopy> copy = testing::DefaultCopy();
  std::unique_ptr<Renderer> gl, cpu;
  Setup() {
    if (!copy) return;
    if (auto r = MakeGlRenderer(copy)) {
      gl = std::move(*r);
      fmt::print(stderr, "{}\n", gl->Name());
    } else {
      fmt::print(stderr, "GL backend unavailable: {}\n", r.error().message());
    }
    if (auto r = MakeCpuRenderer(copy)) cpu = std::move(*r);
  }
};
Setup& Get() {
  static Setup setup;
  return setup;
}

void Run(benchmark::State& state, bool gl, RenderMode mode, ViewDistance distance, double angle) {
  Setup& s = Get();
  Renderer* r = gl ? s.gl.get() : s.cpu.get();
  if (!r) {
    state.SkipWithError("renderer unavailable");
    return;
  }
  ViewSpec v;
  v.distance = distance;
  v.angle_deg = angle;
  const Camera camera = MakeCamera(*s.copy, v, 1024, 768);
  RenderOptions o;
  o.mode = mode;
  o.supersampling = 1;
  o.blend = s.copy->manifest.blend;
  for (auto _ : state) {
    auto seconds = r->TimeFrames(camera, Light{}, o, gl ? 5 : 1);
    if (!seconds) {
      state.SkipWithError(seconds.error().message().c_str());
      return;
    }
    state.SetIterationTime(*seconds);
  }
}

void BM_FarFrontGl_Baseline(benchmark::State& s) {
  Run(s, true, RenderMode::kRelief, ViewDistance::kFar, 0);
}
void BM_FarFrontGl_Toile(benchmark::State& s) {
  Run(s, true, RenderMode::kAdaptive, ViewDistance::kFar, 0);
}
void BM_FramedGrazingGl_Baseline(benchmark::State& s) {
  Run(s, true, RenderMode::kMesh, ViewDistance::kFramed, kGrazingDeg);
}
void BM_FramedGrazingGl_Toile(benchmark::State& s) {
  Run(s, true, RenderMode::kAdaptive, ViewDistance::kFramed, kGrazingDeg);
}
void BM_FramedFrontAdaptive_Baseline(benchmark::State& s) {
  Run(s, false, RenderMode::kAdaptive, ViewDistance::kFramed, 0);
}
void BM_FramedFrontAdaptive_Toile(benchmark::State& s) {
  Run(s, true, RenderMode::kAdaptive, ViewDistance::kFramed, 0);
}

BENCHMARK(BM_FarFrontGl_Baseline)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(10);
BENCHMARK(BM_FarFrontGl_Toile)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(10);
BENCHMARK(BM_FramedGrazingGl_Baseline)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK(BM_FramedGrazingGl_Toile)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_FramedFrontAdaptive_Baseline)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK(BM_FramedFrontAdaptive_Toile)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

}  // namespace
