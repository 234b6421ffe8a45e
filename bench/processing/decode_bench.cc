// Gray-code decoding of one exposure at 2048 x 1536 (8-bit, a 1024 x 768 projector: 40 Gray
// images), in one run: OpenCV contrib's GrayCodePattern::getProjPixel called for every pixel, the
// way its single-camera users decode (the baseline), against ours on the same images (goal:
// >= 30x faster). The counters say how many pixels both call valid and on how many the whole
// projector pixels differ (goal: none).
#include <benchmark/benchmark.h>

#include "../../tests/processing/opencv_gray_code.h"

namespace {

using namespace toile;
using namespace toile::processing;

constexpr int kWidth = 2048, kHeight = 1536;

const testing::GrayCodeCaptures& Captures() {
  static const testing::GrayCodeCaptures captures =
      testing::MakeGrayCodeCaptures(kWidth, kHeight, 1024, 768, 7);
  return captures;
}

void BM_GrayDecode2048x1536_Baseline(benchmark::State& state) {
  const auto& c = Captures();
  std::vector<cv::Point> decoded(size_t(kWidth) * kHeight);
  std::vector<uint8_t> valid(decoded.size());
  for (auto _ : state) {
    for (int y = 0; y < kHeight; ++y)
      for (int x = 0; x < kWidth; ++x) {
        const size_t i = size_t(y) * kWidth + x;
        valid[i] = !c.opencv_decoder->getProjPixel(c.opencv, x, y, decoded[i]);
      }
    benchmark::DoNotOptimize(decoded.data());
  }
  // Agreement with ours, outside the timed loop.
  std::vector<const AnyImage*> frames;
  for (const auto& f : c.frames) frames.push_back(&f);
  auto ours = DecodeExposure(c.descriptor, frames, 8, DecodeOptions{}).value();
  double both = 0, differ = 0;
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const size_t i = size_t(y) * kWidth + x;
      if (!valid[i] || !ours.valid(x, y)) continue;
      ++both;
      differ +=
          decoded[i].x != int(ours.gray_column(x, y)) || decoded[i].y != int(ours.gray_row(x, y));
    }
  state.counters["both_valid"] = both;
  state.counters["differ"] = differ;
}
BENCHMARK(BM_GrayDecode2048x1536_Baseline)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2)
    ->UseRealTime();

void BM_GrayDecode2048x1536_Toile(benchmark::State& state) {
  const auto& c = Captures();
  std::vector<const AnyImage*> frames;
  for (const auto& f : c.frames) frames.push_back(&f);
  ProjectorCoordinates decoded;  // one exposure after another into the same buffers
  for (auto _ : state) {
    if (!DecodeExposureInto(c.descriptor, frames, 8, DecodeOptions{}, decoded))
      state.SkipWithError("decode failed");
    benchmark::DoNotOptimize(decoded.flags.data());
  }
}
BENCHMARK(BM_GrayDecode2048x1536_Toile)->Unit(benchmark::kMillisecond)->MinTime(2)->UseRealTime();

}  // namespace
