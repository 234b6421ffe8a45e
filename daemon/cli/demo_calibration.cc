#include <chrono>

#include "commands.h"
#include "demo.h"
#include "toile/calibration/arm.h"
#include "toile/calibration/calibrate.h"
#include "toile/calibration/compare.h"
#include "toile/calibration/radiometry.h"
#include "toile/core/progress.h"
#include "toile/daemon/operator.h"

namespace toile::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// One calibration plan as a session of its own; the frames it recorded.
Result<size_t> RunCalibrationPlan(const daemon::DaemonConfig& config,
                                  const daemon::SessionOptions& like, const std::string& plan,
                                  const fs::path& directory, const std::string& what) {
  daemon::SessionOptions options = like;
  options.directory = directory;
  options.resume = false;
  options.plan = plan;
  std::error_code ec;
  fs::remove_all(directory, ec);
  TOILE_ASSIGN_OR_RETURN(daemon::SessionReport report,
                         RunSessionShowingProgress(config, options, what));
  return report.events;
}

// toile calibrate projector, arm and radiometry in turn, on the three recordings.
Result<RigCalibration> Calibrate(const daemon::DaemonConfig& config, const fs::path& directory) {
  const processing::DecodeOptions& decode = config.processing.structured_light.decode;
  RigCalibration c;
  {
    TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(directory / "calibration"));
    ProgressBar bar("decoding the board poses", config.plans.calibration.poses);
    TOILE_ASSIGN_OR_RETURN(calibration::CalibrationCapture capture,
                           calibration::ReadCalibrationCapture(
                               recording, true, decode, [&](int done, int) { bar.Update(done); }));
    bar.SetDetail("the camera and the projector, jointly (Ceres)");
    TOILE_ASSIGN_OR_RETURN(calibration::CalibrationResult result,
                           calibration::CalibrateCameraAndProjector(capture, {}));
    c = std::move(result.calibration);
    bar.Finish(fmt::format("reprojection {:.3f} px (camera), {:.3f} px (projector)",
                           c.camera_rms_px, c.projector_rms_px));
  }
  {
    TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(directory / "arm"));
    ProgressBar bar("finding the sphere and its highlights", 1);
    const calibration::ArmCalibrationOptions options;
    TOILE_ASSIGN_OR_RETURN(calibration::ArmCapture capture,
                           calibration::ReadArmCapture(recording, options, [&](int done, int all) {
                             bar.SetTotal(all);
                             bar.Update(done);
                           }));
    TOILE_ASSIGN_OR_RETURN(calibration::ArmResult result,
                           calibration::CalibrateArm(capture, c.camera, options));
    c.arm = result.arm;
    bar.Finish(fmt::format("highlights fitted to {:.3f} px", c.arm->rms_px));
  }
  {
    TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(directory / "radiometry"));
    ProgressBar bar("reading the white target", 1);
    calibration::RadiometryOptions options;
    options.decode = decode;
    TOILE_ASSIGN_OR_RETURN(
        calibration::RadiometryResult result,
        calibration::CalibrateRadiometry(recording, c, options, [&](int done, int all) {
          bar.SetTotal(all);
          bar.Update(done);
        }));
    c.radiometry = result.radiometry;
    bar.Finish(fmt::format("the lamp model fits to {:.2f} %", c.radiometry->rms_percent));
  }
  c.source = fmt::format("toile demo: calibrated from its own calibration plans in {}",
                         directory.string());
  return c;
}

nlohmann::json IntrinsicsJson(const calibration::IntrinsicsDifference& d, double rms_px) {
  return {{"reprojection_rms_px", rms_px},    {"fx_error_percent", d.fx_percent},
          {"fy_error_percent", d.fy_percent}, {"cx_error_px", d.cx_px},
          {"cy_error_px", d.cy_px},           {"max_ray_error_px", d.max_ray_px}};
}

// `canvas`: the true points of the canvas the projector lights (camera frame).
Result<nlohmann::json> AgainstTruth(const RigCalibration& c, const RigCalibration& truth,
                                    const std::vector<drivers::ArmPosition>& lamps,
                                    const Image<float>& canvas) {
  std::vector<std::pair<double, double>> positions;
  for (const auto& p : lamps) positions.emplace_back(p.azimuth_deg, p.elevation_deg);
  TOILE_ASSIGN_OR_RETURN(calibration::CalibrationDifference d,
                         calibration::CompareCalibrations(c, truth, positions));
  nlohmann::json out{{"camera", IntrinsicsJson(d.camera, c.camera_rms_px)}};
  if (d.projector) {
    out["projector"] = IntrinsicsJson(*d.projector, c.projector_rms_px);
    out["projector_from_camera"] = {{"translation_error_mm", *d.projector_translation_mm},
                                    {"rotation_error_deg", *d.projector_rotation_deg}};
    TOILE_ASSIGN_OR_RETURN(calibration::DepthDifference depth,
                           calibration::CompareDepths(c, truth, canvas));
    out["canvas_depth"] = {{"median_error_um", depth.median_um},
                           {"signed_median_error_um", depth.signed_median_um},
                           {"rigid_rms_um", depth.rigid_rms_um},
                           {"scale_error_ppm", depth.scale_ppm}};
  }
  if (d.arm)
    out["arm"] = {{"highlight_rms_px", c.arm->rms_px},
                  {"lamp_direction_rms_deg", d.arm->direction_rms_deg},
                  {"lamp_direction_max_deg", d.arm->direction_max_deg},
                  {"lamp_position_rms_mm", d.arm->position_rms_mm}};
  if (d.radiometry)
    out["radiometry"] = {{"lamp_scale_error_percent", d.radiometry->lamp_scale_percent},
                         {"gamma_error", d.radiometry->gamma},
                         {"dark_level_error_dn", d.radiometry->dark_level_dn},
                         {"model_rms_percent", c.radiometry->rms_percent}};
  return out;
}

}  // namespace

Result<daemon::SessionReport> RunSessionShowingProgress(const daemon::DaemonConfig& config,
                                                        const daemon::SessionOptions& options,
                                                        const std::string& what) {
  const auto start = Clock::now();
  ProgressBar bar(what, 1);
  TOILE_ASSIGN_OR_RETURN(
      daemon::SessionReport report,
      daemon::RunSession(config, options, {}, [&](const acquisition::ScanProgress& p) {
        bar.SetTotal(p.total);
        bar.Update(p.done, p.step_id);
      }));
  if (report.exit != ExitStatus::kSuccess) {
    return MakeError(ErrorCode::kInternal, "{}: the {} plan failed: {}", options.directory.string(),
                     options.plan, report.reason);
  }
  bar.Finish(fmt::format("{} frames in {:.0f} s", report.events, Since(start)));
  return report;
}

// The simulated rig's plans as toiled's: its own scan, its calibration plans, its targets.
daemon::DaemonConfig PlansOf(const sim::SimRigOptions& rig) {
  daemon::DaemonConfig config;
  config.scan = rig.scan;
  static_cast<acquisition::CalibrationScanOptions&>(config.plans.calibration) =
      rig.calibration_scan;
  config.plans.calibration.poses = static_cast<int>(rig.BoardPoses().size());
  config.plans.calibration.board = rig.targets.board;
  static_cast<acquisition::ArmScanOptions&>(config.plans.arm) = rig.arm_scan;
  config.plans.arm.sphere_positions = static_cast<int>(rig.SpherePositions().size());
  config.plans.arm.sphere_radius_mm = rig.targets.sphere_radius_mm;
  static_cast<acquisition::RadiometryScanOptions&>(config.plans.radiometry) = rig.radiometry_scan;
  config.plans.radiometry.white_target_albedo = rig.targets.white_target_albedo;
  config.plans.verify = rig.VerifyPlan();
  return config;
}

Result<DemoCalibration> CalibrateDemoRig(const daemon::DaemonConfig& config,
                                         const daemon::SessionOptions& like,
                                         const fs::path& directory,
                                         const std::shared_ptr<sim::SimWorld>& world) {
  const auto t0 = Clock::now();
  // The fake camera is not the simulator's own driver: the session is told who moves the
  // targets in the world it renders.
  daemon::SimulatedOperator person(world);
  daemon::SessionOptions with = like;
  with.person = &person;
  size_t frames = 0;
  for (const auto& [plan, what] :
       {std::pair{"calibration", "calibration: the board in each pose, under the codes"},
        std::pair{"arm", "calibration: the chrome sphere under every lamp position"},
        std::pair{"radiometry", "calibration: the white target"}}) {
    TOILE_ASSIGN_OR_RETURN(size_t recorded,
                           RunCalibrationPlan(config, with, plan, directory / plan, what));
    frames += recorded;
  }
  TOILE_RETURN_IF_ERROR(world->SetTargets(sim::TargetState{}));  // the painting hung again
  const double scan_seconds = Since(t0);
  const auto t1 = Clock::now();
  DemoCalibration out;
  TOILE_ASSIGN_OR_RETURN(out.calibration, Calibrate(config, directory));
  out.file = directory / "calibration.yaml";
  TOILE_RETURN_IF_ERROR(WriteCalibration(out.file, out.calibration));
  TOILE_ASSIGN_OR_RETURN(
      out.summary,
      AgainstTruth(out.calibration, world->renderer().TrueCalibration(),
                   config.scan.LampPositions(), world->renderer().RenderTruePoints().LitCanvas()));
  out.summary["frames"] = frames;
  out.summary["seconds"] = {{"scan", scan_seconds}, {"solve", Since(t1)}};
  out.summary["file"] = out.file.string();
  return out;
}

}  // namespace toile::cli
