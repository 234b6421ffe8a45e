// A whole session's processing (issue 28), frames to digital copy, against its floor: every frame
// of the same session read and decoded once, streaming, on both cores. The session is the demo's:
// the default rig (etc/sim-rig.yaml) in the demo's 8-bit Bayer format, scanned once by
// `toile sim scan` and cached under the build directory (bench-cache/, about two minutes to
// make; delete it to scan again). The processing is toiled's (daemon::ProcessSessionAndWait) with
// the demo's options (every 8th lamp position held out) and the simulator's calibration. Reported:
// each stage's seconds, the total, the ratio to the floor (bench_main's pair ratio) and the peak
// resident memory after each; and the fit stage's sampling with each texel tracing its own
// shadow rays one at a time, as issue 28 found them (its baseline), against shared ones, both on
// the same heightfield.
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <sys/resource.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <variant>

#include "toile/core/calibration.h"
#include "toile/core/recording.h"
#include "toile/daemon/config.h"
#include "toile/daemon/processing.h"
#include "toile/daemon/stages.h"

namespace {

namespace fs = std::filesystem;
using namespace toile;

const fs::path kCache = TOILE_BENCH_CACHE;

double PeakRssMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;  // KiB on Linux
}

// The cached session, scanned first where it is missing or incomplete; an error says why not.
Result<fs::path> DemoSession() {
  const fs::path session = kCache / "session";
  if (auto recording = ReadRecording(session);
      recording && recording->stop && recording->stop->exit_status == ExitStatus::kSuccess)
    return session;
  fs::create_directories(kCache);
  std::ifstream in(std::string(TOILE_SOURCE_DIR) + "/etc/sim-rig.yaml");
  std::stringstream rig;
  rig << in.rdbuf();
  std::string text = rig.str();
  const std::string format = "pixel_format: BayerRG12";
  if (const size_t at = text.find(format); at != std::string::npos)
    text.replace(at, format.size(), "pixel_format: BayerRG8");  // as the demo streams it
  std::ofstream(kCache / "rig.yaml") << text;
  auto quoted = [](const fs::path& p) { return fmt::format("'{}'", p.string()); };
  const std::string command = quoted(TOILE_CLI) + " sim scan --config " +
                              quoted(kCache / "rig.yaml") + " --out " + quoted(session) + " > " +
                              quoted(kCache / "scan.log") + " 2>&1";
  std::fprintf(stderr, "scanning the benchmark's session into %s (once)\n", session.c_str());
  if (std::system(command.c_str()) != 0)
    return MakeError(ErrorCode::kInternal, "'{}' failed: see {}", command,
                     (kCache / "scan.log").string());
  return session;
}

// The floor: every frame of the session read and decoded, streaming, on every core.
void BM_DemoSession_Baseline(benchmark::State& state) {
  auto session = DemoSession();
  if (!session) return state.SkipWithError(session.error().message().c_str());
  auto recording = ReadRecording(*session);
  if (!recording) return state.SkipWithError(recording.error().message().c_str());
  std::vector<const EventDoc*> frames;
  for (const EventDoc& e : recording->events)
    if (!e.frame.empty()) frames.push_back(&e);
  std::atomic<uint64_t> bytes{0}, failed{0};
  for (auto _ : state) {
    tbb::parallel_for(size_t(0), frames.size(), [&](size_t i) {
      auto frame = recording->LoadFrame(*frames[i]);
      if (!frame) {
        ++failed;
        return;
      }
      std::visit([&](const auto& im) { bytes += im.size() * sizeof(im.values()[0]); }, *frame);
    });
  }
  if (failed) return state.SkipWithError("a frame of the session could not be read");
  state.counters["frames"] = double(frames.size());
  state.counters["decoded_MB"] = double(bytes) / 1e6;
  state.counters["peak_rss_MB"] = PeakRssMb();
}

void BM_DemoSession_Toile(benchmark::State& state) {
  auto session = DemoSession();
  if (!session) return state.SkipWithError(session.error().message().c_str());
  auto calibration = daemon::SessionCalibration({}, *session);  // as toiled: the simulator's
  if (!calibration) return state.SkipWithError(calibration.error().message().c_str());
  daemon::ProcessingOptions options;
  options.reflectance.holdout = 8;  // as the demo
  std::optional<daemon::ProcessingReport> report;
  for (auto _ : state) {
    auto ended = daemon::ProcessSessionAndWait(*session, *calibration, options);
    if (!ended || !ended->report)
      return state.SkipWithError(ended ? ended->job.error.c_str()
                                       : ended.error().message().c_str());
    report = std::move(ended->report);
  }
  for (const auto& [stage, seconds] : report->stage_seconds) state.counters[stage + "_s"] = seconds;
  if (report->reflectance) state.counters["held_out_dB"] = report->reflectance->holdout_psnr_db;
  if (report->copy) state.counters["copy_MB"] = double(report->copy->written.total_bytes) / 1e6;
  state.counters["peak_rss_MB"] = PeakRssMb();
}

// The fit stage on the processed session's fused heightfield, timed by its sampling (photos
// read, texels projected, shadow and occlusion rays): `shared` its shadow rays shared between
// neighbouring texels' footprints and traced as packets, else each texel tracing its own one at
// a time (the rays as issue 28 found them, its baseline; the rest of the sampling is the same).
void FitSampling(benchmark::State& state, bool shared) {
  auto session = DemoSession();
  if (!session) return state.SkipWithError(session.error().message().c_str());
  auto calibration = daemon::SessionCalibration({}, *session);  // as toiled: the simulator's
  if (!calibration) return state.SkipWithError(calibration.error().message().c_str());
  const daemon::SessionProducts products = daemon::SessionProducts::Of(*session);
  if (!fs::exists(products.fused))
    return state.SkipWithError("no fused heightfield: BM_DemoSession_Toile processes it first");
  processing::ReflectanceOptions options;
  options.holdout = 8;
  options.share_footprint_rays = shared;
  const fs::path out = kCache / (shared ? "fit-shared" : "fit-per-texel");
  fs::remove_all(out);
  fs::create_directories(out);
  std::optional<processing::ReflectanceReport> report;
  for (auto _ : state) {
    auto fit = daemon::RunFitStage({*session, {}, products.fused}, *calibration, options, out);
    if (!fit) return state.SkipWithError(fit.error().message().c_str());
    state.SetIterationTime(fit->sample_seconds);
    report = std::move(*fit);
  }
  state.counters["fit_s"] = report->fit_seconds;
  state.counters["held_out_dB"] = report->holdout_psnr_db;
  state.counters["fitted"] = double(report->fitted);
}
void BM_DemoFitSampling_Baseline(benchmark::State& state) { FitSampling(state, false); }
void BM_DemoFitSampling_Toile(benchmark::State& state) { FitSampling(state, true); }

// One run each: a run is tens of seconds. The floor first, so that its peak memory is its own.
BENCHMARK(BM_DemoSession_Baseline)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_DemoSession_Toile)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_DemoFitSampling_Baseline)->Iterations(1)->Unit(benchmark::kSecond)->UseManualTime();
BENCHMARK(BM_DemoFitSampling_Toile)->Iterations(1)->Unit(benchmark::kSecond)->UseManualTime();

}  // namespace
