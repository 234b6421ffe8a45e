// toile calibrate camera|projector: a calibration scan -> the calibration file.
#include "commands.h"
#include "toile/calibration/calibrate.h"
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

int RunCalibrate(const CalibrateArgs& args) {
  CalibrateFileOptions options;
  if (!args.options.empty()) {
    auto loaded = LoadConfigFile<CalibrateFileOptions>(args.options);
    if (!loaded) return Fail(loaded.error().message());
    options = *loaded;
  }
  if (auto valid = options.Validate(); !valid) return Fail(valid.error().message());
  // The output's folder first: a refusal after minutes of work would be no help.
  if (const auto parent = std::filesystem::path(args.out).parent_path(); !parent.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(parent, ec);
    if (ec)
      return Fail(fmt::format("cannot create '{}' for --out: {}", parent.string(), ec.message()));
  }
  auto recording = ReadRecording(args.recording);
  if (!recording) return Fail(recording.error().message());
  const DescriptorDoc* stream = recording->FindStream("calibration");
  ProgressBar bar(args.projector ? "decoding board poses" : "reading board poses",
                  stream ? stream->configuration.value("poses", 0) : 0);
  auto capture = calibration::ReadCalibrationCapture(*recording, args.projector, options.decode,
                                                     [&](int done, int) { bar.Update(done); });
  if (!capture) return Fail(capture.error().message());
  bar.Finish(fmt::format("{} board poses", capture->views.size()));
  auto result = args.projector
                    ? calibration::CalibrateCameraAndProjector(*capture, options.calibration)
                    : calibration::CalibrateCamera(*capture, options.calibration);
  if (!result) return Fail(fmt::format("{}: {}", args.recording, result.error().message()));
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
}

}  // namespace toile::cli
