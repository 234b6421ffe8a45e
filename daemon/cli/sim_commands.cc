// toile sim generate | scan: the simulated rig without the daemon.
#include <atomic>
#include <csignal>
#include <filesystem>
#include <thread>

#include "commands.h"
#include "demo.h"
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

// What `toile sim scan` changes in the rig file's rig.
struct ScanOverrides {
  std::optional<uint64_t> seed;
  std::vector<double> camera_at;  // x, y, z (mm), or empty
};

int Scan(const std::string& config, const std::string& out, const std::string& plan_name,
         bool geometry_only, bool reflectance_only, bool resume, const ScanOverrides& overrides) {
  auto rig = LoadRig(config);
  if (!rig) return Fail(rig.error().message());
  const std::optional<uint64_t>& seed = overrides.seed;
  if (seed) rig->painting.seed = *seed;
  if (overrides.camera_at.size() == 3) {
    std::copy(overrides.camera_at.begin(), overrides.camera_at.end(),
              rig->camera.pose.position_mm.begin());
    if (auto valid = rig->Validate(); !valid)
      return Fail(fmt::format("--camera-at: {}", valid.error().message()));
  }
  const std::map<std::string, daemon::Plan> plans{{"standard", daemon::Plan::kStandard},
                                                  {"calibration", daemon::Plan::kCalibration},
                                                  {"arm", daemon::Plan::kArm},
                                                  {"radiometry", daemon::Plan::kRadiometry}};
  if (!plans.contains(plan_name))
    return Fail(fmt::format("--plan '{}': standard, calibration, arm or radiometry", plan_name));
  daemon::Plan plan = plans.at(plan_name);
  if (plan != daemon::Plan::kStandard && (geometry_only || reflectance_only)) {
    return Fail("--geometry-only and --reflectance-only belong to the standard plan");
  }
  if (geometry_only && reflectance_only)
    return Fail("--geometry-only and --reflectance-only exclude each other");
  if (geometry_only) plan = daemon::Plan::kGeometry;
  if (reflectance_only) plan = daemon::Plan::kReflectance;
  const daemon::DaemonConfig plans_config = PlansOf(*rig);
  if (auto ok = plans_config.scan.Validate(); !ok) return Fail("scan: " + ok.error().message());

  auto geometry = daemon::MakeGeometryPatterns(rig->scan, rig->projector.intrinsics.width,
                                               rig->projector.intrinsics.height);
  if (!geometry) return Fail("scan patterns: " + geometry.error().message());

  if (resume && !fs::exists(fs::path(out) / kJournalFileName)) {
    return Fail(
        fmt::format("{}: no session to resume (no {}); leave out --resume to start one there", out,
                    kJournalFileName));
  }
  if (!resume) {
    if (auto ok = PrepareOutputDir(out, "--out"); !ok) return Fail(ok.error().message());
  }
  const bool resuming = resume;
  Result<RecordingWriter> writer = [&]() -> Result<RecordingWriter> {
    if (resuming) return RecordingWriter::Resume(out);
    StartDoc start;
    start.plan = std::string(EnumToString(plan));
    start.config = ToJson(*rig);
    start.metadata = {{"source", "toile sim scan"},
                      {"rig_file", config.empty() ? "<defaults>" : config},
                      {"painting_seed", rig->painting.seed}};
    return RecordingWriter::Create(out, std::move(start));
  }();
  if (!writer) return Fail(writer.error().message());

  ProgressBar setup("building the simulated world", 1);
  auto world = sim::SimWorld::Create(*rig);
  if (!world) return Fail(setup, world.error().message());
  setup.Finish(fmt::format("the painting of seed {} ({})", rig->painting.seed,
                           seed             ? "--seed"
                           : config.empty() ? "the default rig's"
                                            : "painting.seed of " + config));
  if (auto ok = sim::WriteGroundTruth(*(*world)->painting(), fs::path(out) / "truth"); !ok)
    return Fail(ok.error().message());
  if (auto ok = sim::WriteCameraTruth((*world)->renderer(), fs::path(out) / "truth"); !ok)
    return Fail(ok.error().message());
  sim::SimDeviceOptions device_options{"sim", config, "SIM-0001", {}};
  sim::SimCamera camera(*world, device_options);
  sim::SimProjector projector(*world, device_options);
  sim::SimLightArm arm(*world, device_options);
  daemon::SimulatedOperator person(*world);

  InterruptWatch interrupt;
  const int frames =
      daemon::PlanFrames(plans_config, plan, static_cast<int>(geometry->sequence.patterns.size()));
  ProgressBar bar(resuming ? "resuming scan" : fmt::format("{} scan", plan_name), frames);
  const auto status = daemon::RunPlan(
      plans_config, plan, {camera, projector, arm}, *geometry, &person, *writer,
      [&](const sim::ScanProgress& p) { bar.Update(p.done, p.step_id); }, interrupt.token());
  if (!status) {
    const bool aborted = status.error().code() == ErrorCode::kCancelled;
    if (auto stopped = writer->Stop(aborted ? ExitStatus::kAbort : ExitStatus::kFail,
                                    status.error().message());
        !stopped) {
      Logger("cli")->error("could not write the stop document: {}", stopped.error().message());
    }
    bar.Stop(aborted ? "aborted" : "failed");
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
  auto* resume_flag =
      scan->add_flag("--resume", *resume, "continue an interrupted session in --out");
  auto scan_seed = std::make_shared<uint64_t>(0);
  auto* scan_seed_option =
      scan->add_option("--seed", *scan_seed,
                       "the painting's seed (overrides the rig file's painting.seed; toile sim "
                       "generate --seed N shows the same painting)")
          ->excludes(resume_flag);
  auto camera_at = std::make_shared<std::vector<double>>();
  scan->add_option("--camera-at", *camera_at,
                   "the camera moved to X Y Z (mm, rig frame), still looking where the rig file "
                   "says: a second viewpoint (toile localise finds it)")
      ->expected(3)
      ->delimiter(',')
      ->excludes(resume_flag);
  scan->footer(
      "Example: toile sim scan --config etc/sim-rig.yaml --out sessions/first\n"
      "         toile sim scan --plan calibration --out sessions/calibration\n"
      "         toile sim scan --plan arm --out sessions/arm\n"
      "         toile sim scan --plan radiometry --out sessions/radiometry\n"
      "         toile sim scan --geometry-only --camera-at 70,-50,455 --out sessions/two\n"
      "Ctrl-C stops after the current frame and the session ends with exit status 'abort'.\n"
      "--resume continues a session that a crash interrupted (no stop document).\n");
  scan->callback([=, &exit_code] {
    ScanOverrides overrides{
        scan_seed_option->count() ? std::optional<uint64_t>(*scan_seed) : std::nullopt, *camera_at};
    exit_code = Scan(*config, *out, *plan, *geometry_only, *reflectance_only, *resume, overrides);
  });
}

}  // namespace toile::cli
