// A 4-megapixel 3D map (2400 x 1700: a canvas with ridges and bumps up to 2.5 mm, a 10 mm frame
// and the wall 25 mm below) -> canvas mask, heightfield, normals and boxes (goal: under 1 s on
// 2 cores), against one streaming read of the map's points, the memory floor.
#include <benchmark/benchmark.h>

#include <cmath>

#include "toile/processing/heightfield/relief.h"

namespace {

using namespace toile;
using namespace toile::processing;

constexpr int kWidth = 2400, kHeight = 1700;

// Heights over the canvas plane (mm) at canvas (x, y) mm: strokes as ridges with steep flanks,
// bumps, a weave; the frame beyond |x| > 100 or |y| > 70, the wall beyond the frame.
double SceneHeight(double x, double y) {
  const double ax = std::abs(x), ay = std::abs(y);
  if (ax > 112 || ay > 82) return -25;
  if (ax > 100 || ay > 70) return 10;
  double h = 0.015 * (1 + std::sin(x * 10.5) * std::sin(y * 10.5));
  for (int k = 0; k < 40; ++k) {
    const double cx = -90 + 4.5 * k, cy = 60 * std::sin(k * 1.7), angle = k * 0.9;
    const double across = std::abs(-(x - cx) * std::sin(angle) + (y - cy) * std::cos(angle));
    const double along = std::abs((x - cx) * std::cos(angle) + (y - cy) * std::sin(angle));
    if (across < 1.2 && along < 12)
      h = std::max(h, 2.0 * std::sqrt(1 - (across / 1.2) * (across / 1.2)));
  }
  return h;
}

const Map3D& BenchMap() {
  static const Map3D map = [] {
    Map3D m;
    m.xyz = Image<float>(kWidth, kHeight, 3);
    m.confidence = Image<float>(kWidth, kHeight, 1, 1000.f);
    m.valid = Image<uint8_t>(kWidth, kHeight, 1, uint8_t(255));
    const double f = 4450, depth = 470;  // the default camera's focal length: 0.106 mm a pixel
    for (int v = 0; v < kHeight; ++v)
      for (int u = 0; u < kWidth; ++u) {
        const double nx = (u - kWidth / 2.0) / f, ny = (v - kHeight / 2.0) / f;
        const double x = nx * depth, y = -ny * depth;
        const double z = depth - SceneHeight(x, y);  // the camera looks down the canvas normal
        m.xyz(u, v, 0) = float(nx * z);
        m.xyz(u, v, 1) = float(ny * z);
        m.xyz(u, v, 2) = float(z);
      }
    return m;
  }();
  return map;
}

void BM_Heightfield4MP_Baseline(benchmark::State& state) {
  const Map3D& map = BenchMap();
  for (auto _ : state) {
    double sum = 0;
    const float* p = map.xyz.data();
    for (size_t i = 0; i < map.xyz.size(); ++i) sum += p[i];
    benchmark::DoNotOptimize(sum);
  }
}
BENCHMARK(BM_Heightfield4MP_Baseline)->Unit(benchmark::kMillisecond)->MinTime(2)->UseRealTime();

void BM_Heightfield4MP_Toile(benchmark::State& state) {
  const Map3D& map = BenchMap();
  size_t boxes = 0, texels = 0;
  for (auto _ : state) {
    auto extraction = ExtractHeightfield(map, CanvasOptions{});
    if (!extraction) {
      state.SkipWithError(extraction.error().message().c_str());
      return;
    }
    auto relief = ClassifyRelief(extraction->heightfield, ReliefOptions{});
    if (!relief) {
      state.SkipWithError(relief.error().message().c_str());
      return;
    }
    boxes = relief->boxes.size();
    texels = extraction->heightfield.ValidCount();
    benchmark::DoNotOptimize(relief->boxes.data());
  }
  state.counters["boxes"] = double(boxes);
  state.counters["texels"] = double(texels);
}
BENCHMARK(BM_Heightfield4MP_Toile)->Unit(benchmark::kMillisecond)->MinTime(2)->UseRealTime();

}  // namespace
