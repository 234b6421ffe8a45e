// toile verify: the acceptance test after VDI/VDE 2634 Part 2 on a verification scan.
#include "commands.h"
#include "toile/calibration/verify.h"
#include "toile/core/progress.h"

namespace toile::cli {
namespace {

struct VerifyArgs {
  std::string recording, calibration, out, options;
  bool quick = false;
};

int RunVerify(const VerifyArgs& args) {
  auto loaded = LoadOptions<calibration::VerifyOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  calibration::VerifyOptions options = *loaded;
  options.quick = options.quick || args.quick;
  auto rig = ReadCalibration(args.calibration);
  if (!rig) return Fail(rig.error().message());
  auto recording = ReadRecording(args.recording);
  if (!recording) return Fail(recording.error().message());
  if (auto fits = CheckFramesMatchCamera(*recording, rig->camera.width, rig->camera.height,
                                         args.calibration);
      !fits)
    return Fail(fits.error().message());
  // The report is one of the session's products unless --out says otherwise.
  const std::filesystem::path out =
      args.out.empty() ? std::filesystem::path(args.recording) / "products" / "verify"
                       : std::filesystem::path(args.out);
  if (auto ok = PrepareOutputDir(out, "--out"); !ok) return Fail(ok.error().message());
  ProgressBar bar("measuring the artefacts", 1);
  auto report = calibration::Verify(*recording, *rig, options, ProgressTo(bar));
  if (!report) return Fail(bar, fmt::format("{}: {}", args.recording, report.error().message()));
  bar.Finish();
  fmt::print("{}", report->Table());
  if (auto ok = calibration::WriteVerifyReport(*report, out); !ok)
    return Fail(ok.error().message());
  fmt::print("-> {}/report.json, report.txt and a residual figure per position\n", out.string());
  return report->pass() ? 0 : 2;
}

}  // namespace

void AddVerifyCommand(CLI::App& app, int& exit_code) {
  auto* command = app.add_subcommand(
      "verify",
      "the rig's acceptance test after VDI/VDE 2634-2: PF, PS, SD and F from a verify scan");
  auto args = std::make_shared<VerifyArgs>();
  command->add_option("RECORDING", args->recording, "a verification scan (the verify plan)")
      ->required()
      ->check(CLI::ExistingDirectory);
  command
      ->add_option("--calibration", args->calibration, "the rig's calibration, with its projector")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("--out", args->out,
                      "write report.json, report.txt and the figures here (default: "
                      "RECORDING/products/verify)");
  command
      ->add_option("--options", args->options,
                   "every option (YAML: max_step_mm, edge_px, max_incidence_deg, outlier_sigmas, "
                   "drop_fraction, min_points, min_sphere_px, max_flat_angle_deg, quick, "
                   "structured_light; docs/calibration.md)")
      ->check(CLI::ExistingFile);
  command->add_flag("--quick", args->quick,
                    "the ball bar's first position only (SD): the check before a session");
  command->footer(
      "Exit status: 0 when the rig passes, 2 when a figure is beyond its maximum permissible "
      "error or a position could not be measured, 1 on an error.\n"
      "Example: toile sim scan --plan verify --out sessions/verify && toile verify "
      "sessions/verify --calibration calibration.yaml   # sessions/verify/products/verify/\n");
  command->callback([args, &exit_code] { exit_code = RunVerify(*args); });
}

}  // namespace toile::cli
