// The whole structured-light chain at 2048 x 1536 (8-bit), in one run: 2 exposures x the full
// sequence (white, black, Gray code for columns and rows with inverses, 8-step phase shift; a
// 1024 x 768 projector: 58 frames an exposure) decoded, phase-refined, merged and triangulated,
// against one streaming read of the same input bytes, the memory floor (goal: within 4x).
#include <benchmark/benchmark.h>

#include <chrono>
#include <numeric>

#include "../../tests/processing/plane_scene.h"
#include "toile/processing/structured_light/decode.h"
#include "toile/processing/structured_light/triangulate.h"

namespace {

using namespace toile;
using namespace toile::processing;

struct Input {
  testing::PlaneScene scene = testing::PlaneScene::Make(2048, 1536, 1024, 768);
  PatternDescriptor descriptor;
  std::vector<std::vector<AnyImage>> exposures;
  Input() {
    PatternOptions o;
    o.width = 1024;
    o.height = 768;
    descriptor = DescribePatterns(o).value();
    exposures.push_back(scene.Frames(descriptor, 10, 120));  // dim
    exposures.push_back(scene.Frames(descriptor, 20, 250));  // bright
  }
};

const Input& Shared() {
  static const Input input;
  return input;
}

void BM_Chain2048x1536_Baseline(benchmark::State& state) {
  const Input& in = Shared();
  for (auto _ : state) {
    uint64_t sum = 0;
    for (const auto& frames : in.exposures)
      for (const auto& f : frames) {
        const auto& image = std::get<Image<uint8_t>>(f);
        const uint8_t* p = image.data();
        uint64_t s = 0;
        for (size_t i = 0; i < image.size(); ++i) s += p[i];
        sum += s;
      }
    benchmark::DoNotOptimize(sum);
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(in.exposures.size()) *
                          int64_t(in.exposures[0].size()) * 2048 * 1536);
}
BENCHMARK(BM_Chain2048x1536_Baseline)->Unit(benchmark::kMillisecond)->MinTime(3)->UseRealTime();

void BM_Chain2048x1536_Toile(benchmark::State& state) {
  const Input& in = Shared();
  auto triangulator = Triangulator::Create(in.scene.calibration, TriangulationOptions{}).value();
  std::vector<ProjectorCoordinates> decoded(in.exposures.size());
  Map3D map;
  double decode_s = 0, merge_s = 0;
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    for (size_t e = 0; e < in.exposures.size(); ++e) {
      std::vector<const AnyImage*> frames;
      for (const auto& f : in.exposures[e]) frames.push_back(&f);
      if (!DecodeExposureInto(in.descriptor, frames, 8, DecodeOptions{}, decoded[e]))
        state.SkipWithError("decode");
      decoded[e].exposure_index = int(e);
    }
    const auto t1 = Clock::now();
    // Merged and triangulated in one pass (MergeExposuresInto gives the merged coordinates
    // themselves, for figures and the CLI).
    if (!triangulator.RunInto(decoded, map)) state.SkipWithError("merge and triangulate");
    const auto t2 = Clock::now();
    decode_s += std::chrono::duration<double>(t1 - t0).count();
    merge_s += std::chrono::duration<double>(t2 - t1).count();
    benchmark::DoNotOptimize(map.xyz.data());
  }
  state.counters["decode_ms"] = 1000 * decode_s / double(state.iterations());
  state.counters["merge_triangulate_ms"] = 1000 * merge_s / double(state.iterations());
  state.counters["valid"] = double(map.ValidCount()) / double(map.valid.pixel_count());
  // Depth error against the plane, for the record.
  double se = 0;
  size_t n = 0;
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x)
      if (map.valid(x, y)) {
        const double e = map.xyz(x, y, 2) - in.scene.plane_z_mm;
        se += e * e;
        ++n;
      }
  state.counters["rms_um"] = n ? 1000 * std::sqrt(se / n) : 0;
}
BENCHMARK(BM_Chain2048x1536_Toile)->Unit(benchmark::kMillisecond)->MinTime(3)->UseRealTime();

}  // namespace
