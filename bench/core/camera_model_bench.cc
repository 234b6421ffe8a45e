// The camera model against OpenCV on the same points: projection (cv::projectPoints) and
// undistortion (cv::undistortPoints run to convergence, so both give the exact inverse).
#include <benchmark/benchmark.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "../../tests/core/strong_lens.h"
#include "toile/core/camera_model.h"

namespace {

using toile::testing::StrongDistortion;

constexpr int kPoints = 100000;

std::vector<cv::Point3d> Points() {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> xy(-0.45, 0.45), z(200, 900);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < kPoints; ++i) {
    const double depth = z(rng);
    points.emplace_back(xy(rng) * depth, xy(rng) * depth * 0.75, depth);
  }
  return points;
}

std::vector<cv::Point2d> Pixels() {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(0, 2047), v(0, 1535);
  std::vector<cv::Point2d> pixels;
  for (int i = 0; i < kPoints; ++i) pixels.emplace_back(u(rng), v(rng));
  return pixels;
}

cv::Mat K(const toile::PinholeIntrinsics& k) {
  return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
}
cv::Mat D(const toile::PinholeIntrinsics& k) {
  auto d = k.distortion.AsArray();
  return (cv::Mat_<double>(1, 5) << d[0], d[1], d[2], d[3], d[4]);
}

void BM_Project_Baseline(benchmark::State& state) {
  const auto k = StrongDistortion();
  const auto points = Points();
  std::vector<cv::Point2d> out;
  for (auto _ : state) {
    cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K(k), D(k), out);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_Project_Baseline)->Unit(benchmark::kMillisecond);

void BM_Project_Toile(benchmark::State& state) {
  const auto k = StrongDistortion();
  const auto points = Points();
  std::vector<Eigen::Vector2d> out(points.size());
  for (auto _ : state) {
    for (size_t i = 0; i < points.size(); ++i)
      out[i] = *k.Project({points[i].x, points[i].y, points[i].z});
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_Project_Toile)->Unit(benchmark::kMillisecond);

void BM_UndistortToConvergence_Baseline(benchmark::State& state) {
  const auto k = StrongDistortion();
  const auto pixels = Pixels();
  std::vector<cv::Point2d> out;
  for (auto _ : state) {
    cv::undistortPoints(
        pixels, out, K(k), D(k), cv::noArray(), cv::noArray(),
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 2000, 1e-13));
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_UndistortToConvergence_Baseline)->Unit(benchmark::kMillisecond);

void BM_UndistortToConvergence_Toile(benchmark::State& state) {
  const auto k = StrongDistortion();
  const auto pixels = Pixels();
  std::vector<Eigen::Vector2d> out(pixels.size());
  for (auto _ : state) {
    for (size_t i = 0; i < pixels.size(); ++i)
      out[i] = *k.PixelToNormalized({pixels[i].x, pixels[i].y});
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_UndistortToConvergence_Toile)->Unit(benchmark::kMillisecond);

}  // namespace
