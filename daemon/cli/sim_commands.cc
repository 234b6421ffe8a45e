// toile sim generate | scan: the simulated rig without the daemon.
#include <filesystem>

#include "commands.h"
#include "demo.h"
#include "toile/core/log.h"
#include "toile/core/progress.h"
#include "toile/core/recording.h"
#include "toile/core/signals.h"
#include "toile/daemon/session.h"
#include "toile/sim/devices.h"

namespace toile::cli {
namespace {

namespace fs = std::filesystem;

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

// toiled's configuration of the simulated rig `rig`, served from `worlds` under `rig_key`: its
// devices simulated, its scan and calibration plans, its targets.
Result<daemon::DaemonConfig> SimulatedConfig(const sim::SimRigOptions& rig,
                                             const fs::path& rig_key) {
  daemon::DaemonConfig config = PlansOf(rig);
  const std::string at = nlohmann::json(rig_key.string()).dump();
  TOILE_ASSIGN_OR_RETURN(ConfigNode devices,
                         ConfigNode::LoadString(fmt::format("camera: {{driver: sim, rig: {0}}}\n"
                                                            "projector: {{driver: sim, rig: {0}}}\n"
                                                            "arm: {{driver: sim, rig: {0}}}\n",
                                                            at),
                                                "<toile sim scan>"));
  config.devices = {devices.Child("camera"), devices.Child("projector"), devices.Child("arm")};
  TOILE_RETURN_IF_ERROR(config.Validate());
  return config;
}

// The plan `toile sim scan` runs: --plan, or one half of the standard plan.
Result<std::string> ScanPlanName(const std::string& plan, bool geometry_only,
                                 bool reflectance_only) {
  if (auto found = acquisition::FindPlan(plan); !found)
    return std::unexpected(found.error().WithContext("--plan"));
  if (geometry_only && reflectance_only)
    return MakeError(ErrorCode::kInvalidArgument,
                     "--geometry-only and --reflectance-only exclude each other");
  if (!geometry_only && !reflectance_only) return plan;
  if (plan != "standard")
    return MakeError(ErrorCode::kInvalidArgument,
                     "--geometry-only and --reflectance-only belong to the standard plan");
  return geometry_only ? "geometry" : "reflectance";
}

// toiled's session runner on the simulated rig of the rig file `config` (with the overrides).
int Scan(const std::string& config, const std::string& out, const std::string& plan_name,
         bool geometry_only, bool reflectance_only, bool resume, const ScanOverrides& overrides) {
  SignalWatch interrupt;  // before the world's threads start, so that none of them is interrupted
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
  auto plan = ScanPlanName(plan_name, geometry_only, reflectance_only);
  if (!plan) return Fail(plan.error().message());
  // The world is served to the simulated devices under the rig file's name (the defaults' under
  // a name of their own), as --seed and --camera-at changed it.
  const fs::path rig_key = fs::absolute(config.empty() ? "toile-default-sim-rig" : config);
  auto session_config = SimulatedConfig(*rig, rig_key);
  if (!session_config) return Fail(session_config.error().message());
  if (resume && !fs::exists(fs::path(out) / kJournalFileName)) {
    return Fail(
        fmt::format("{}: no session to resume (no {}); leave out --resume to start one there", out,
                    kJournalFileName));
  }
  if (!resume) {
    if (auto ok = PrepareOutputDir(out, "--out"); !ok) return Fail(ok.error().message());
  }

  ProgressBar setup("building the simulated world", 1);
  auto world = sim::SimWorld::Create(*rig);
  if (!world) return Fail(setup, world.error().message());
  setup.Finish(fmt::format("the painting of seed {} ({})", rig->painting.seed,
                           seed             ? "--seed"
                           : config.empty() ? "the default rig's"
                                            : "painting.seed of " + config));
  auto worlds = std::make_shared<sim::SimWorldPool>();
  worlds->Put(rig_key, *world);

  ProgressBar bar(resume ? "resuming scan" : fmt::format("{} scan", *plan), 1);
  daemon::SessionOptions options{out, resume, config, *plan};
  options.worlds = worlds;
  auto report = daemon::RunSession(*session_config, options, interrupt.stop_token(),
                                   [&](const acquisition::ScanProgress& p) {
                                     bar.SetTotal(p.total);
                                     bar.Update(p.done, p.step_id);
                                   });
  if (!report) return Fail(bar, report.error().message());
  if (report->exit != ExitStatus::kSuccess || !report->stopped) {
    bar.Stop(report->exit == ExitStatus::kAbort ? "aborted" : "failed");
    return Fail(report->reason);
  }
  bar.Finish(fmt::format("{} frames in {}", report->events, out));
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
      "Writes height.exr, normals.exr, canvas_mask.png, rho_d.exr, rho_s.exr, lobe.exr, "
      "scene_height.exr, preview.png, truth.json.");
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
                   acquisition::PlanChoices() +
                       " (the simulator places the calibration targets: its rig file's "
                       "targets.board_poses and targets.sphere_positions_mm)")
      ->capture_default_str();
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
      "Plans:\n" +
      acquisition::PlansHelp() +
      "Ctrl-C stops after the current frame and the session ends with exit status 'abort'.\n"
      "--resume continues a session that a crash interrupted (no stop document).\n");
  scan->callback([=, &exit_code] {
    ScanOverrides overrides{
        scan_seed_option->count() ? std::optional<uint64_t>(*scan_seed) : std::nullopt, *camera_at};
    exit_code = Scan(*config, *out, *plan, *geometry_only, *reflectance_only, *resume, overrides);
  });
}

}  // namespace toile::cli
