// The per-texel Lafortune fit at 64 samples a texel (the default hemisphere plan seen by the
// default overhead camera, normals tilted up to 15 degrees, paints drawn like the simulator's,
// 1 % noise): the naive ceres::Solve per texel (autodiff, default options) against ours
// (variable projection), on the same texels at the same thread count (TBB over texels, all
// cores). Goals: >= 20x faster, the same or lower RMSE on >= 99 % of texels.
#include <benchmark/benchmark.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

#include "toile/processing/reflectance/lafortune_fit.h"

namespace {

using namespace toile;
using namespace toile::processing;

constexpr int kTexels = 2000, kSamples = 64;

struct Texel {
  std::vector<float> px, py, pz, value[3], vx, vy, vz;
  TexelSamples Samples() const {
    return {int(px.size()), px, py, pz, {value[0], value[1], value[2]}, vx, vy, vz};
  }
};

const std::vector<Texel>& BenchTexels() {
  static const std::vector<Texel> texels = [] {
    std::mt19937_64 rng(11);
    auto uniform = [&](double lo, double hi) {
      return std::uniform_real_distribution<double>(lo, hi)(rng);
    };
    std::normal_distribution<double> gauss(0, 1);
    // The default plan: 64 lamps on rings from 10 to 80 degrees, 400 mm from the canvas centre.
    std::vector<Eigen::Vector3d> lamps;
    const int rings[7][3] = {{10, 12, 0}, {22, 12, 15}, {35, 12, 0}, {48, 10, 18},
                             {60, 8, 0},  {72, 6, 30},  {80, 4, 45}};
    for (const auto& r : rings)
      for (int k = 0; k < r[1]; ++k) {
        const double el = r[0] * M_PI / 180, az = (r[2] + 360.0 * k / r[1]) * M_PI / 180;
        lamps.emplace_back(400 * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                 std::cos(el) * std::sin(az), std::sin(el)));
      }
    std::vector<Texel> out;
    while (int(out.size()) < kTexels) {
      LafortuneMaterial m;
      const double tint = uniform(0.03, 0.9), spec = uniform(0.02, 0.25);
      const double k = std::exp(uniform(std::log(5), std::log(200)));
      for (int c = 0; c < 3; ++c) m.rho_d[c] = tint * uniform(0.3, 1) / M_PI;
      for (int c = 0; c < 3; ++c) m.rho_s[c] = spec * (k + 2) / (2 * M_PI);
      m.lobe = {-uniform(0.9, 1.1), -uniform(0.9, 1.1), 1, k};
      const Eigen::Vector3d p(uniform(-50, 50), uniform(-37, 37), 0), camera(0, 0, 470);
      const double tilt = uniform(0, 15) * M_PI / 180, turn = uniform(0, 2 * M_PI);
      const Eigen::Vector3d n(std::sin(tilt) * std::cos(turn), std::sin(tilt) * std::sin(turn),
                              std::cos(tilt));
      const Eigen::Vector3d t = (Eigen::Vector3d::UnitX() - n * n.x()).normalized(), b = n.cross(t);
      auto local = [&](const Eigen::Vector3d& d) {
        const Eigen::Vector3d u = d.normalized();
        return Eigen::Vector3d(u.dot(t), u.dot(b), u.dot(n));
      };
      const Eigen::Vector3d v = local(camera - p);
      Texel texel;
      for (const auto& lamp : lamps) {
        const Eigen::Vector3d l = local(lamp - p);
        if (l.z() < 0.05) continue;
        texel.px.push_back(float(v.x() * l.x()));
        texel.py.push_back(float(v.y() * l.y()));
        texel.pz.push_back(float(v.z() * l.z()));
        texel.vx.push_back(float(v.x()));
        texel.vy.push_back(float(v.y()));
        texel.vz.push_back(float(v.z()));
        const auto f = LafortuneBrdfRgb(m, v.data(), l.data());
        for (int c = 0; c < 3; ++c)
          texel.value[c].push_back(float(f[c] * (1 + 0.01 * gauss(rng)) + 0.0005 * gauss(rng)));
      }
      if (int(texel.px.size()) == kSamples) out.push_back(std::move(texel));
    }
    return out;
  }();
  return texels;
}

template <typename Fit>
void FitAll(benchmark::State& state, Fit fit) {
  const auto& texels = BenchTexels();
  std::vector<LafortuneFit> results(texels.size());
  for (auto _ : state) {
    tbb::parallel_for(size_t(0), texels.size(), [&](size_t i) {
      results[i] = fit(texels[i].Samples(), LafortuneFitOptions{});
    });
    benchmark::DoNotOptimize(results.data());
  }
  state.counters["texels_per_s"] =
      benchmark::Counter(double(texels.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_LafortuneFit64_Baseline(benchmark::State& state) { FitAll(state, FitLafortuneCeres); }
BENCHMARK(BM_LafortuneFit64_Baseline)->Unit(benchmark::kMillisecond)->MinTime(3)->UseRealTime();

void BM_LafortuneFit64_Toile(benchmark::State& state) {
  FitAll(state, FitLafortune);
  // The same texels by both: ours reaches the same or a lower RMSE (0.1 % and 1e-6 1/sr of slack
  // for the solvers' stopping points) on this fraction of them. The same objective: every lobe
  // kept and its peak unbounded (the evidence test after the fit drops a lobe the noise alone
  // would give, and the bound clips one that extrapolates; no solver of the objective does).
  // How many lobes the defaults drop or bound is counted beside.
  const auto& texels = BenchTexels();
  std::vector<int> same_or_lower(texels.size());
  std::vector<double> ratio(texels.size());
  // Every texel has a lobe: those the defaults drop, and those where their guards cost fit.
  std::vector<int> dropped(texels.size()), guarded(texels.size()), iterations(texels.size());
  LafortuneFitOptions objective;
  objective.lobe_evidence = 0;
  objective.max_peak_ratio = 0;
  tbb::parallel_for(size_t(0), texels.size(), [&](size_t i) {
    const auto s = texels[i].Samples();
    const auto ours = FitLafortune(s, objective), ceres = FitLafortuneCeres(s, objective);
    same_or_lower[i] = ours.rms <= ceres.rms * 1.001 + 1e-6;
    ratio[i] = ours.rms / std::max(ceres.rms, 1e-12);
    const auto defaults = FitLafortune(s, {});
    const auto& m = defaults.material;
    dropped[i] = m.rho_s[0] == 0 && m.rho_s[1] == 0 && m.rho_s[2] == 0;
    guarded[i] = defaults.rms > ours.rms * 1.001 + 1e-6;
    iterations[i] = defaults.iterations;
  });
  double fraction = 0, worst = 0;
  state.counters["iterations"] =
      std::accumulate(iterations.begin(), iterations.end(), 0.0) / double(texels.size());
  for (size_t i = 0; i < texels.size(); ++i) {
    fraction += same_or_lower[i];
    worst = std::max(worst, ratio[i]);
  }
  state.counters["same_or_lower_rmse"] = fraction / double(texels.size());
  state.counters["worse_texels"] = double(texels.size()) - fraction;
  state.counters["worst_rmse_ratio"] = worst;
  state.counters["lobes_dropped"] = double(std::count(dropped.begin(), dropped.end(), 1));
  state.counters["guards_cost_fit"] = double(std::count(guarded.begin(), guarded.end(), 1));
}
BENCHMARK(BM_LafortuneFit64_Toile)->Unit(benchmark::kMillisecond)->MinTime(3)->UseRealTime();

}  // namespace
