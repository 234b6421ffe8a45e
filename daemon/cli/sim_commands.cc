// toile sim generate | scan: the simulated rig without the daemon.
#include <atomic>
#include <csignal>
#include <filesystem>
#include <thread>

#include "commands.h"
#include "toile/core/log.h"
#include "toile/core/progress.h"
#include "toile/core/recording.h"
#include "toile/daemon/session.h"
#include "toile/sim/devices.h"
#include "toile/sim/scan.h"

namespace toile::cli {
namespace {

namespace fs = std::filesystem;

std::atomic<bool> g_interrupted{false};
void OnSignal(int) { g_interrupted = true; }

// Turns SIGINT/SIGTERM into a stop request that the scan sees between frames.
class InterruptWatch {
 public:
  InterruptWatch() {
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    thread_ = std::jthread([this](std::stop_token own) {
      while (!own.stop_requested()) {
        if (g_interrupted) {
          source_.request_stop();
          return;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  std::stop_token token() const { return source_.get_token(); }

 private:
  std::stop_source source_;
  std::jthread thread_;
};

Result<sim::SimRigOptions> LoadRig(const std::string& path) {
  if (path.empty()) return sim::SimRigOptions{};
  return sim::LoadSimRig(path);
}

int Generate(const std::string& config, std::optional<uint64_t> seed, const std::string& out) {
  auto rig = LoadRig(config);
  if (!rig) return Fail(rig.error().message());
  if (seed) rig->painting.seed = *seed;
  ProgressBar bar("generating painting", 2);
  auto painting = sim::GeneratePainting(rig->painting);
  if (!painting) return Fail(painting.error().message());
  bar.Update(1, "writing ground truth");
  if (auto ok = sim::WriteGroundTruth(*painting, out); !ok) return Fail(ok.error().message());
  bar.Finish(fmt::format("{}x{} texels at {} mm, {} materials, highest paint {:.2f} mm -> {}",
                         painting->canvas_width, painting->canvas_height, painting->pitch_mm,
                         painting->materials.size(), painting->canvas_max_height_mm, out));
  return 0;
}

int Scan(const std::string& config, const std::string& out, const std::string& plan,
         bool geometry_only, bool reflectance_only, bool resume) {
  auto rig = LoadRig(config);
  if (!rig) return Fail(rig.error().message());
  if (plan != "standard" && plan != "calibration" && plan != "arm" && plan != "radiometry")
    return Fail(fmt::format("--plan '{}': standard, calibration, arm or radiometry", plan));
  const bool standard = plan == "standard";
  if (!standard && (geometry_only || reflectance_only)) {
    return Fail("--geometry-only and --reflectance-only belong to the standard plan");
  }
  if (geometry_only && reflectance_only)
    return Fail("--geometry-only and --reflectance-only exclude each other");
  if (geometry_only) rig->scan.reflectance = false;
  if (reflectance_only) rig->scan.geometry = false;
  if (auto ok = rig->scan.Validate(); !ok) return Fail("scan: " + ok.error().message());

  auto geometry = daemon::MakeGeometryPatterns(rig->scan, rig->projector.intrinsics.width,
                                               rig->projector.intrinsics.height);
  if (!geometry) return Fail("scan patterns: " + geometry.error().message());
  const drivers::PatternSequence& sequence = geometry->sequence;
  const nlohmann::json& descriptor = geometry->descriptor;

  const bool resuming = resume && fs::exists(fs::path(out) / kJournalFileName);
  Result<RecordingWriter> writer = [&]() -> Result<RecordingWriter> {
    if (resuming) return RecordingWriter::Resume(out);
    StartDoc start;
    start.plan = !standard                                     ? plan
                 : rig->scan.geometry && rig->scan.reflectance ? "geometry+reflectance"
                 : rig->scan.geometry                          ? "geometry"
                                                               : "reflectance";
    start.config = ToJson(*rig);
    start.metadata = {{"source", "toile sim scan"},
                      {"rig_file", config.empty() ? "<defaults>" : config},
                      {"painting_seed", rig->painting.seed}};
    return RecordingWriter::Create(out, std::move(start));
  }();
  if (!writer) return Fail(writer.error().message());

  ProgressBar setup("building the simulated world", 1);
  auto world = sim::SimWorld::Create(*rig);
  if (!world) return Fail(world.error().message());
  setup.Finish();
  if (auto ok = sim::WriteGroundTruth(*(*world)->painting(), fs::path(out) / "truth"); !ok)
    return Fail(ok.error().message());
  if (auto ok = sim::WriteCameraTruth((*world)->renderer(), fs::path(out) / "truth"); !ok)
    return Fail(ok.error().message());
  sim::SimDeviceOptions device_options{"sim", config, "SIM-0001", {}};
  sim::SimCamera camera(*world, device_options);
  sim::SimProjector projector(*world, device_options);
  sim::SimLightArm arm(*world, device_options);

  InterruptWatch interrupt;
  const auto poses = rig->BoardPoses();
  const auto spheres = rig->SpherePositions();
  const auto lamps = rig->scan.LampPositions();
  const int patterns = static_cast<int>(sequence.patterns.size());
  const int frames =
      plan == "calibration"
          ? int(poses.size()) * patterns * int(rig->calibration_scan.exposures_us.size())
      : plan == "arm"        ? rig->arm_scan.FrameCount(int(spheres.size()), int(lamps.size()))
      : plan == "radiometry" ? rig->radiometry_scan.FrameCount(patterns, int(lamps.size()))
                             : rig->scan.FrameCount(patterns);
  ProgressBar bar(resuming ? "resuming scan" : fmt::format("{} scan", plan), frames);
  auto on_progress = [&](const sim::ScanProgress& p) { bar.Update(p.done, p.step_id); };
  const sim::ScanDevices devices{camera, projector, arm};
  auto status = [&]() -> Status {
    if (plan == "arm") {
      return sim::RunArmScan(
          rig->arm_scan, devices, lamps, rig->targets.sphere_radius_mm, int(spheres.size()),
          [&](int k) { return (*world)->SetTargets(sim::TargetState::Sphere(spheres[size_t(k)])); },
          *writer, on_progress, interrupt.token());
    }
    if (plan == "radiometry") {
      return sim::RunRadiometryScan(
          rig->radiometry_scan, devices, sequence, descriptor, lamps,
          rig->targets.white_target_albedo,
          [&] { return (*world)->SetTargets(sim::TargetState::WhiteTarget()); }, *writer,
          on_progress, interrupt.token());
    }
    if (plan == "calibration") {
      return sim::RunCalibrationScan(
          rig->calibration_scan, devices, sequence, descriptor,
          rig->targets.board.Describe(), int(poses.size()),
          [&](int k) { return (*world)->SetTargets(sim::TargetState::Board(poses[size_t(k)])); },
          *writer, on_progress, interrupt.token());
    }
    return sim::RunScan(rig->scan, devices, sequence, descriptor, *writer, on_progress,
                        interrupt.token());
  }();
  if (!status) {
    const bool aborted = status.error().code() == ErrorCode::kCancelled;
    if (auto stopped = writer->Stop(aborted ? ExitStatus::kAbort : ExitStatus::kFail,
                                    status.error().message());
        !stopped) {
      Logger("cli")->error("could not write the stop document: {}", stopped.error().message());
    }
    bar.Finish(aborted ? "aborted" : "failed");
    return Fail(status.error().message());
  }
  if (auto stopped = writer->Stop(ExitStatus::kSuccess); !stopped)
    return Fail(stopped.error().message());
  bar.Finish(fmt::format("{} frames in {}", writer->recording().events.size(), out));
  return 0;
}

}  // namespace

void AddSimCommands(CLI::App& app, int& exit_code) {
  CLI::App* sim = app.add_subcommand(
      "sim", "the simulated rig: synthetic paintings with ground truth, simulated scans");
  sim->require_subcommand(1);

  auto* generate =
      sim->add_subcommand("generate", "write the ground truth of a synthetic painting");
  auto config_g = std::make_shared<std::string>();
  auto seed = std::make_shared<uint64_t>(0);
  auto out_g = std::make_shared<std::string>();
  generate
      ->add_option("--config", *config_g,
                   "simulated rig file (its painting section); defaults if absent")
      ->check(CLI::ExistingFile);
  auto* seed_option = generate->add_option("--seed", *seed, "painting seed (overrides the file's)");
  generate->add_option("--out", *out_g, "output directory")->required();
  generate->footer(
      "Example: toile sim generate --seed 7 --out truth/\n"
      "Writes heightfield.exr, normals.exr, canvas_mask.png, rho_d.exr, rho_s.exr, lobe.exr, "
      "preview.png, truth.json.");
  generate->callback([=, &exit_code] {
    exit_code = Generate(
        *config_g, seed_option->count() ? std::optional<uint64_t>(*seed) : std::nullopt, *out_g);
  });

  auto* scan = sim->add_subcommand(
      "scan", "run the standard geometry and reflectance captures on the simulated rig");
  auto config = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto geometry_only = std::make_shared<bool>(false);
  auto reflectance_only = std::make_shared<bool>(false);
  auto resume = std::make_shared<bool>(false);
  auto plan = std::make_shared<std::string>("standard");
  scan->add_option("--config", *config, "simulated rig file (etc/sim-rig.yaml)")
      ->check(CLI::ExistingFile);
  scan->add_option("--plan", *plan,
                   "standard (geometry and reflectance), calibration (the board in every pose of "
                   "targets.board_poses, under the codes) or arm (the chrome sphere at every "
                   "targets.sphere_positions_mm, the lamp over the scan's hemisphere plan) or "
                   "radiometry (the white target: the codes, an exposure series, every lamp "
                   "position)");
  scan->add_option("--out", *out, "session directory to write (a recording)")->required();
  scan->add_flag("--geometry-only", *geometry_only, "only the structured-light captures");
  scan->add_flag("--reflectance-only", *reflectance_only, "only the lamp captures");
  scan->add_flag("--resume", *resume, "continue an interrupted session in --out");
  scan->footer(
      "Example: toile sim scan --config etc/sim-rig.yaml --out sessions/first\n"
      "         toile sim scan --plan calibration --out sessions/calibration\n"
      "         toile sim scan --plan arm --out sessions/arm\n"
      "         toile sim scan --plan radiometry --out sessions/radiometry\n"
      "Ctrl-C stops after the current frame and the session ends with exit status 'abort'.\n"
      "--resume continues a session that a crash interrupted (no stop document).\n");
  scan->callback([=, &exit_code] {
    exit_code = Scan(*config, *out, *plan, *geometry_only, *reflectance_only, *resume);
  });
}

}  // namespace toile::cli
