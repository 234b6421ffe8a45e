// toile calibrate camera|projector|arm: a calibration scan -> the calibration file.
#include "commands.h"
#include "toile/calibration/arm.h"
#include "toile/calibration/calibrate.h"
#include "toile/calibration/radiometry.h"
#include "toile/core/progress.h"

namespace toile::cli {
namespace {

struct CalibrateArgs {
  std::string recording, out, options, figures;
  bool projector = false;
};

// Every option of the calibration, as `--options FILE` reads them.
struct CalibrateFileOptions {
  calibration::CalibrationOptions calibration;
  processing::DecodeOptions decode;
  template <typename V>
  void Fields(V& v) {
    v("calibration", calibration);
    v("decode", decode);
  }
  Status Validate() const {
    return Check()
        .Nested("calibration", calibration.Validate())
        .Nested("decode", decode.Validate())
        .Done();
  }
};

void PrintIntrinsics(const char* name, const PinholeIntrinsics& k) {
  const auto d = k.distortion.AsArray();
  fmt::print(
      "{}: {}x{}, fx {:.3f} fy {:.3f} cx {:.3f} cy {:.3f}, distortion {:.6f} {:.6f} {:.6f} {:.6f} "
      "{:.6f}\n",
      name, k.width, k.height, k.fx, k.fy, k.cx, k.cy, d[0], d[1], d[2], d[3], d[4]);
}

// The output's folder, made before the work: a refusal after minutes of work would be no help.
int RunCalibrate(const CalibrateArgs& args) {
  auto loaded = LoadOptions<CalibrateFileOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  const CalibrateFileOptions& options = *loaded;
  if (auto ok = PrepareOutputFile(args.out, "--out"); !ok) return Fail(ok.error().message());
  auto recording = ReadRecording(args.recording);
  if (!recording) return Fail(recording.error().message());
  const DescriptorDoc* stream = recording->FindStream("calibration");
  ProgressBar bar(args.projector ? "decoding board poses" : "reading board poses",
                  stream ? stream->configuration.value("poses", 0) : 0);
  auto capture = calibration::ReadCalibrationCapture(*recording, args.projector, options.decode,
                                                     [&](int done, int) { bar.Update(done); });
  if (!capture) return Fail(bar, capture.error().message());
  bar.Finish(fmt::format("{} board poses", capture->views.size()));
  ProgressBar solve(
      args.projector ? "calibrating the camera and the projector" : "calibrating the camera", 1);
  solve.SetDetail(args.projector ? "each device, then one joint refinement of both (Ceres)"
                                 : "the camera's intrinsics and the board poses");
  auto result = args.projector
                    ? calibration::CalibrateCameraAndProjector(*capture, options.calibration)
                    : calibration::CalibrateCamera(*capture, options.calibration);
  if (!result) return Fail(solve, fmt::format("{}: {}", args.recording, result.error().message()));
  solve.Finish();
  RigCalibration& c = result->calibration;
  c.source =
      fmt::format("toile calibrate {} {}", args.projector ? "projector" : "camera", args.recording);
  if (auto ok = WriteCalibration(args.out, c); !ok) return Fail(ok.error().message());
  if (!args.figures.empty()) {
    if (auto ok = calibration::WriteCalibrationFigures(args.figures, *capture, *result); !ok) {
      return Fail(ok.error().message());
    }
  }
  fmt::print("pose  corners  projector  camera RMS  projector RMS\n");
  for (const auto& v : c.views) {
    fmt::print("{:4}  {:7}  {:9}  {:10}  {:13}  {}\n", v.pose, v.corners, v.projector_corners,
               v.camera_rms_px >= 0 ? fmt::format("{:.4f}", v.camera_rms_px) : "-",
               v.projector_rms_px >= 0 ? fmt::format("{:.4f}", v.projector_rms_px) : "-",
               v.rejected);
  }
  PrintIntrinsics("camera", c.camera);
  fmt::print("camera reprojection RMS {:.4f} px\n", c.camera_rms_px);
  if (c.has_projector()) {
    PrintIntrinsics("projector", *c.projector);
    const Eigen::Vector3d r = c.projector_from_camera->rodrigues(),
                          t = c.projector_from_camera->translation();
    fmt::print(
        "projector_from_camera: rotation {:.6f} {:.6f} {:.6f} rad, translation {:.4f} {:.4f} "
        "{:.4f} mm\n",
        r.x(), r.y(), r.z(), t.x(), t.y(), t.z());
    fmt::print("projector reprojection RMS {:.4f} px\n", c.projector_rms_px);
  }
  if (c.held_out) {
    const HeldOutCheck& h = *c.held_out;
    fmt::print(
        "lens models: camera {}, projector {}\n"
        "board poses held out ({} folds): {:.1f} um RMS from the board, scale {:+.0f} ppm\n"
        "how well the poses determine the rig (jackknife, corners alone): camera focal length "
        "{:.3f} %, principal point {:.2f} px; projector {:.3f} %, {:.2f} px; "
        "projector_from_camera {:.3f} mm, {:.4f} deg\n"
        "the corners reach {:.0f} % (camera) and {:.0f} % (projector) of the way to the images' "
        "corners\n",
        h.camera_model, h.projector_model, h.folds, h.board_rms_um, h.scale_ppm,
        h.camera_focal_sigma_percent, h.camera_principal_point_sigma_px,
        h.projector_focal_sigma_percent, h.projector_principal_point_sigma_px,
        h.projector_from_camera_sigma_mm, h.projector_from_camera_sigma_deg,
        100 * h.camera_field_reach, 100 * h.projector_field_reach);
  }
  fmt::print("-> {}\n", args.out);
  return 0;
}

// The stages that add to an existing calibration file (arm, radiometry).
struct UpdateArgs {
  std::string recording, calibration, out, options, figures;
};

// What those stages read first: their options, the calibration so far and the recording; the
// output's folder made.
template <typename Options>
struct UpdateInputs {
  Options options;
  RigCalibration calibration;
  Recording recording;
};

template <typename Options>
Result<UpdateInputs<Options>> ReadUpdateInputs(const UpdateArgs& args) {
  UpdateInputs<Options> in;
  TOILE_ASSIGN_OR_RETURN(in.options, LoadOptions<Options>(args.options));
  TOILE_ASSIGN_OR_RETURN(in.calibration, ReadCalibration(args.calibration));
  TOILE_RETURN_IF_ERROR(PrepareOutputFile(args.out, "--out"));
  TOILE_ASSIGN_OR_RETURN(in.recording, ReadRecording(args.recording));
  TOILE_RETURN_IF_ERROR(CheckFramesMatchCamera(in.recording, in.calibration.camera.width,
                                               in.calibration.camera.height,
                                               fmt::format("'{}'", args.calibration)));
  return in;
}

int RunCalibrateArm(const UpdateArgs& args) {
  auto in = ReadUpdateInputs<calibration::ArmCalibrationOptions>(args);
  if (!in) return Fail(in.error().message());
  const auto& options = in->options;
  RigCalibration& calibrated = in->calibration;
  const Recording& recording = in->recording;
  const auto frames =
      std::ranges::count_if(recording.events, [](const EventDoc& e) { return e.stream == "arm"; });
  ProgressBar bar("finding the sphere and its highlights", int(frames));
  auto capture =
      calibration::ReadArmCapture(recording, options, [&](int done, int) { bar.Update(done); });
  if (!capture) return Fail(bar, capture.error().message());
  bar.Finish(fmt::format("{} sphere positions x {} lamp positions", capture->spheres.size(),
                         capture->plan.size()));
  auto result = calibration::CalibrateArm(*capture, calibrated.camera, options);
  if (!args.figures.empty()) {
    const calibration::ArmResult none;
    if (auto ok = calibration::WriteArmFigures(args.figures, *capture, calibrated.camera,
                                               result ? *result : none);
        !ok) {
      return Fail(ok.error().message());
    }
  }
  if (!result) return Fail(fmt::format("{}: {}", args.recording, result.error().message()));
  calibrated.arm = result->arm;
  calibrated.source += fmt::format("; toile calibrate arm {}", args.recording);
  if (auto ok = WriteCalibration(args.out, calibrated); !ok) return Fail(ok.error().message());
  const ArmCalibration& arm = result->arm;
  fmt::print(
      "sphere  limb points  highlights  centre (camera, mm)           highlight RMS  "
      "limb RMS\n");
  for (size_t k = 0; k < arm.spheres.size(); ++k) {
    const auto& s = arm.spheres[k];
    fmt::print("{:6}  {:11}  {:10}  {:8.3f} {:8.3f} {:8.3f}  {:13.4f}  {:8.4f}\n",
               capture->spheres[k].index, capture->spheres[k].limb.size(), s.highlights,
               s.center_mm.x(), s.center_mm.y(), s.center_mm.z(), s.rms_px, s.silhouette_rms_px);
    for (const auto& why : capture->spheres[k].missing) fmt::print("        missing: {}\n", why);
  }
  const Eigen::Vector3d r = arm.camera_from_arm.rodrigues(), t = arm.camera_from_arm.translation();
  fmt::print(
      "camera_from_arm: rotation {:.6f} {:.6f} {:.6f} rad, translation {:.3f} {:.3f} {:.3f} "
      "mm\n",
      r.x(), r.y(), r.z(), t.x(), t.y(), t.z());
  fmt::print(
      "radius {:.3f} mm, elevation offset {:.4f} deg, azimuth scale {:.6f}, elevation scale "
      "{:.6f}\n",
      arm.axes.radius_mm, arm.axes.elevation_offset_deg, arm.axes.azimuth_scale,
      arm.axes.elevation_scale);
  fmt::print("highlight RMS {:.4f} px, {} rejected\n-> {}\n", arm.rms_px, arm.highlights_rejected,
             args.out);
  return 0;
}

int RunCalibrateRadiometry(const UpdateArgs& args) {
  auto in = ReadUpdateInputs<calibration::RadiometryOptions>(args);
  if (!in) return Fail(in.error().message());
  const auto& options = in->options;
  RigCalibration& calibrated = in->calibration;
  const Recording& recording = in->recording;
  const auto frames = std::ranges::count_if(recording.events, [](const EventDoc& e) {
    return e.stream == "radiometry" && e.data.value("kind", "") != "pattern";
  });
  ProgressBar bar("reading the white target", int(frames) + 1);
  auto result = calibration::CalibrateRadiometry(recording, calibrated, options,
                                                 [&](int done, int) { bar.Update(done); });
  if (!result) return Fail(bar, fmt::format("{}: {}", args.recording, result.error().message()));
  bar.Finish(fmt::format("{} samples", result->radiometry.samples));
  if (!args.figures.empty()) {
    if (auto ok = calibration::WriteRadiometryFigures(args.figures, *result); !ok)
      return Fail(ok.error().message());
  }
  calibrated.radiometry = result->radiometry;
  calibrated.source += fmt::format("; toile calibrate radiometry {}", args.recording);
  if (auto ok = WriteCalibration(args.out, calibrated); !ok) return Fail(ok.error().message());
  const RadiometricCalibration& r = result->radiometry;
  fmt::print(
      "dark level {:.1f} DN of {:.0f}; response gamma {:.4f} ({:.2f} % RMS over the "
      "series)\n",
      r.dark_level_dn, r.full_scale_dn, r.gamma, r.response_rms_percent);
  fmt::print("lamp scale at setting {:.3f}: R {:.5g}  G {:.5g}  B {:.5g} DN/us per sr^-1 m^-2\n",
             r.lamp_intensity, r.lamp_scale[0], r.lamp_scale[1], r.lamp_scale[2]);
  fmt::print("lamp output against its setting: exponent {:.4f}{}\n", r.setting_exponent,
             r.setting_exponent_fitted ? "" : " (not fitted: one setting only; taken as 1)");
  fmt::print("emission exponent {:.3f}{}; the model fits the target to {:.2f} % RMS ({} samples)\n",
             r.emission_exponent,
             r.emission_exponent_fitted ? ""
                                        : " (not fitted: the plan "
                                          "does not see the lamp off its axis)",
             r.rms_percent, r.samples);
  const auto worst = std::ranges::max_element(result->lamp_rms_percent);
  if (worst != result->lamp_rms_percent.end()) {
    fmt::print("worst lamp position: {} at {:.2f} % RMS\n",
               std::distance(result->lamp_rms_percent.begin(), worst), *worst);
  }
  fmt::print("-> {}\n", args.out);
  return 0;
}

}  // namespace

void AddCalibrateCommand(CLI::App& app, int& exit_code) {
  auto* calibrate = app.add_subcommand("calibrate", "calibrate the rig from a calibration scan");
  calibrate->require_subcommand(1);
  for (const bool projector : {false, true}) {
    auto* command = calibrate->add_subcommand(
        projector ? "projector" : "camera",
        projector ? "the camera and the projector jointly: the board under the codes in every pose"
                  : "the camera's intrinsics from the board under white light");
    auto args = std::make_shared<CalibrateArgs>();
    args->projector = projector;
    command
        ->add_option("RECORDING", args->recording,
                     "a calibration scan (a recording with a 'calibration' stream)")
        ->required()
        ->check(CLI::ExistingDirectory);
    command->add_option("--out", args->out, "the calibration file to write (YAML)")->required();
    command->add_option("--options", args->options, "every option (YAML: calibration:, decode:)")
        ->check(CLI::ExistingFile);
    command->add_option("--figures", args->figures,
                        "write the corners found and fitted, per board pose, as PNG here");
    command->footer(
        fmt::format("Example: toile sim scan --plan calibration --out sessions/calibration\n"
                    "         toile calibrate {} sessions/calibration --out calibration.yaml "
                    "--figures figures/\n",
                    projector ? "projector" : "camera"));
    command->callback([args, &exit_code] { exit_code = RunCalibrate(*args); });
  }
  struct Update {
    const char* name;
    const char* about;
    const char* stream;
    const char* figures;
    int (*run)(const UpdateArgs&);
  };
  for (const Update& u :
       {Update{"arm", "the light arm's model from chrome-sphere highlights at every lamp position",
               "arm", "each sphere position's limb, fitted outline and highlights",
               &RunCalibrateArm},
        Update{"radiometry",
               "the camera's response and the lamp's output and falloff from the white target",
               "radiometry", "the target's samples and the model's fit",
               &RunCalibrateRadiometry}}) {
    auto* command = calibrate->add_subcommand(u.name, u.about);
    auto args = std::make_shared<UpdateArgs>();
    command
        ->add_option("RECORDING", args->recording,
                     fmt::format("a recording with a '{}' stream", u.stream))
        ->required()
        ->check(CLI::ExistingDirectory);
    command
        ->add_option("--calibration", args->calibration,
                     "the rig's calibration so far (its content is kept in --out)")
        ->required()
        ->check(CLI::ExistingFile);
    command->add_option("--out", args->out, "the calibration file to write (may be --calibration)")
        ->required();
    command->add_option("--options", args->options, "this stage's options (YAML)")
        ->check(CLI::ExistingFile);
    command->add_option("--figures", args->figures, fmt::format("write {} as PNG here", u.figures));
    command->footer(
        fmt::format("Example: toile sim scan --plan {0} --out sessions/{0}\n"
                    "         toile calibrate {0} sessions/{0} --calibration calibration.yaml "
                    "--out calibration.yaml --figures figures/\n",
                    u.name));
    command->callback([args, run = u.run, &exit_code] { exit_code = run(*args); });
  }
}

}  // namespace toile::cli
