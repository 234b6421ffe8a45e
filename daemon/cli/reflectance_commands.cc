// toile fit: reflectance scans + the heightfield + the calibration -> the per-texel Lafortune
// reflectance; toile fuse: the same inputs -> the heightfield fused with the photometric
// normals; toile import-rti: an RTI capture (.lp + images) fitted; toile export-rti: a
// reflectance scan written as an RTI capture (processing/reflectance).
#include <filesystem>
#include <memory>

#include "commands.h"
#include "toile/core/progress.h"
#include "toile/core/validate.h"
#include "toile/daemon/stages.h"
#include "toile/processing/reflectance/rti.h"

namespace toile::cli {
namespace {

struct FitArgs {
  std::string recording, heightfield, calibration, out, options, figures;
  std::vector<std::string> views;  // RECORDING=POSE
  std::optional<int> holdout;
  bool no_shadow_rejection = false;
};

// The recording, the heightfield directory and each --view RECORDING=POSE.yaml.
Result<daemon::FitInputs> ParseFitInputs(const FitArgs& args) {
  daemon::FitInputs inputs{args.recording, {}, args.heightfield};
  for (const std::string& view : args.views) {
    const auto eq = view.find('=');
    if (eq == std::string::npos)
      return MakeError(ErrorCode::kInvalidArgument, "--view '{}': write it RECORDING=POSE.yaml",
                       view);
    TOILE_ASSIGN_OR_RETURN(auto pose, ReadViewPose(view.substr(eq + 1)));
    inputs.views.emplace_back(view.substr(0, eq), pose);
  }
  return inputs;
}

daemon::StageControl ProgressOf(ProgressBar& bar) { return {ProgressTo(bar), {}}; }

int RunFit(const FitArgs& args) {
  auto loaded = LoadOptions<processing::ReflectanceOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  processing::ReflectanceOptions& options = *loaded;
  if (args.holdout) options.holdout = *args.holdout;
  if (args.no_shadow_rejection) options.shadow_rejection = false;
  if (auto valid = options.Validate(); !valid) return Fail(valid.error().message());

  auto calibration = ReadCalibration(args.calibration);
  if (!calibration) return Fail(calibration.error().message());
  auto inputs = ParseFitInputs(args);
  if (!inputs) return Fail(inputs.error().message());
  if (auto ok = PrepareOutputDir(args.out, "--out"); !ok) return Fail(ok.error().message());
  ProgressBar bar("fitting the reflectance", 1);
  auto report =
      daemon::RunFitStage(*inputs, *calibration, options, args.out, args.figures, ProgressOf(bar));
  if (!report) return Fail(bar, report.error().message());
  bar.Finish();
  const auto& r = *report;
  fmt::print(
      "{} of {} texels fitted ({} with too few samples; {} only with mixed or partly shadowed "
      "ones) from {} lights of {} viewpoint(s)\n",
      r.fitted, r.texels, r.too_few, r.fitted_second_class, r.lights, r.views);
  fmt::print("samples:");
  for (size_t s = 0; s < size_t(processing::SampleStatus::kCount); ++s)
    fmt::print(" {} {}", EnumToString(processing::SampleStatus(s)), r.samples[s]);
  fmt::print("\nfit RMS (median over texels) {:.5f} 1/sr", r.rms_median);
  if (r.held_out_lights > 0) {
    fmt::print("; {} lights held out: PSNR {:.2f} dB ({:.2f} dB behind the strokes)",
               r.held_out_lights, r.holdout_psnr_db, r.holdout_psnr_shadowed_texels_db);
    fmt::print("\nheld out, by lamp elevation:");
    for (const processing::HeldOutLight& l : r.holdout_lights)
      fmt::print(" {:.0f}° {:.1f} dB", l.elevation_deg, l.psnr_db);
  }
  fmt::print("\n{:.2f} s sampling, {:.2f} s fitting -> {}\n", r.sample_seconds, r.fit_seconds,
             args.out);
  return 0;
}

struct FuseArgs : FitArgs {
  std::string fusion;
};

int RunFuse(const FuseArgs& args) {
  auto loaded = LoadOptions<processing::ReflectanceOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  if (args.holdout) loaded->holdout = *args.holdout;
  auto fusion = LoadOptions<processing::FusionOptions>(args.fusion);
  if (!fusion) return Fail(fusion.error().message());
  auto calibration = ReadCalibration(args.calibration);
  if (!calibration) return Fail(calibration.error().message());
  auto inputs = ParseFitInputs(args);
  if (!inputs) return Fail(inputs.error().message());
  if (auto ok = PrepareOutputDir(args.out, "--out"); !ok) return Fail(ok.error().message());
  ProgressBar bar("photometric normals (a first fit), then the fusion", 1);
  auto summary = daemon::RunFuseStage(*inputs, *calibration, *loaded, *fusion, args.out,
                                      args.figures, ProgressOf(bar));
  if (!summary) return Fail(bar, summary.error().message());
  bar.Finish();
  const auto& r = summary->fusion;
  fmt::print(
      "{} of {} texels with a photometric normal used ({} beside a cliff of {:.0f} um or more "
      "and {} disagreeing with the heights left out), corrected by {:.2f} deg RMS\n",
      r.normals, r.texels, r.near_steps, r.step_um, r.disagreeing, r.correction_rms_deg);
  fmt::print("heights moved {:.1f} um RMS, normals {:.2f} deg; {} iterations -> {}\n",
             r.height_change_rms_um, r.normal_change_rms_deg, r.iterations, args.out);
  return 0;
}

struct ImportRtiArgs {
  std::string lp, out, options, figures;
  std::optional<int> holdout;
};

int RunImportRti(const ImportRtiArgs& args) {
  auto loaded = LoadOptions<processing::RtiOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  processing::RtiOptions& options = *loaded;
  if (args.holdout) options.holdout = *args.holdout;
  if (auto valid = options.Validate(); !valid) return Fail(valid.error().message());
  auto lights = processing::ReadLightFile(args.lp);
  if (!lights) return Fail(lights.error().message());
  if (auto ok = PrepareOutputDir(args.out, "--out"); !ok) return Fail(ok.error().message());
  ProgressBar bar("fitting the RTI capture", int(lights->images.size()));
  const int images = int(lights->images.size());
  auto fit = processing::FitRti(*lights, options, [&](int done, int total) {
    bar.SetTotal(total);
    bar.Update(done, done < images ? "reading the images" : "fitting each pixel");
  });
  if (!fit) return Fail(bar, fit.error().message());
  bar.SetDetail("writing");
  if (auto ok = processing::WriteRti(args.out, *fit, options); !ok)
    return Fail(bar, ok.error().message());
  if (!args.figures.empty()) {
    if (auto ok = processing::WriteReflectanceFigures(args.figures, fit->maps,
                                                      processing::MapRows::kDown);
        !ok)
      return Fail(bar, ok.error().message());
  }
  bar.Finish();
  fmt::print("{} lights ({} held out), {} images\n", fit->lights, fit->held_out,
             fit->srgb ? "8-bit sRGB" : "linear");
  if (fit->held_out > 0) {
    fmt::print("held-out PSNR: Lafortune {:.2f} dB, PTM {:.2f} dB\n", fit->lafortune_psnr_db,
               fit->ptm_psnr_db);
  }
  fmt::print("-> {}\n", args.out);
  return 0;
}

struct ExportRtiArgs {
  std::string recording, heightfield, calibration, out;
};

int RunExportRti(const ExportRtiArgs& args) {
  auto rec = ReadRecording(args.recording);
  if (!rec) return Fail(rec.error().message());
  auto hf = processing::ReadHeightfieldIn(args.heightfield);
  if (!hf) return Fail(hf.error().message());
  auto calibration = ReadCalibration(args.calibration);
  if (!calibration) return Fail(calibration.error().message());
  if (auto fits = CheckFramesMatchCamera(*rec, calibration->camera.width,
                                         calibration->camera.height, args.calibration);
      !fits)
    return Fail(fits.error().message());
  if (auto ok = PrepareOutputDir(args.out, "--out"); !ok) return Fail(ok.error().message());
  ProgressBar bar("writing the RTI images", 1);
  auto lights = processing::ExportRti(*rec, *hf, *calibration, args.out, ProgressTo(bar));
  if (!lights) return Fail(bar, lights.error().message());
  bar.Finish();
  fmt::print("{} images and {}\n", lights->images.size(), lights->path.string());
  return 0;
}

// RECORDING, --heightfield DIR and --calibration FILE, as fit and export-rti take them.
template <typename Args>
void AddScanInputs(CLI::App* command, Args& args, const std::string& recording_help) {
  command->add_option("RECORDING", args.recording, recording_help)
      ->required()
      ->check(CLI::ExistingDirectory);
  command
      ->add_option("--heightfield", args.heightfield,
                   "the output directory of toile heightfield (heightfield.exr, surroundings.exr)")
      ->required()
      ->check(CLI::ExistingDirectory);
  command
      ->add_option("--calibration", args.calibration,
                   "calibration.yaml with the arm and the radiometry")
      ->required()
      ->check(CLI::ExistingFile);
}

}  // namespace

void AddFitCommand(CLI::App& app, int& exit_code) {
  auto* command = app.add_subcommand(
      "fit", "reflectance scans + heightfield + calibration -> per-texel Lafortune reflectance");
  auto args = std::make_shared<FitArgs>();
  AddScanInputs(command, *args, "a reflectance scan from the geometry scan's viewpoint");
  command
      ->add_option("--out", args->out,
                   "directory to write rho_d.exr, rho_s.exr, lobe.exr, fit.exr, reflectance.json")
      ->required();
  command->add_option(
      "--view", args->views,
      "another viewpoint: RECORDING=POSE.yaml (the pose from toile localise); repeatable");
  command->add_option("--holdout", args->holdout,
                      "leave every N-th lamp position out of the fit and score the fit on it");
  command->add_flag("--no-shadow-rejection", args->no_shadow_rejection,
                    "fit the samples the relief shadows too (to measure what rejection buys)");
  command->add_option("--options", args->options, "every option (YAML, docs/reflectance.md)")
      ->check(CLI::ExistingFile);
  command->add_option("--figures", args->figures, "write PNG pictures of the maps here");
  command->footer(
      "Example: toile fit session/ --heightfield copy/ --calibration calibration.yaml --out "
      "reflectance/ --holdout 8 --figures figures/\n");
  command->callback([args, &exit_code] { exit_code = RunFit(*args); });
}

void AddFuseCommand(CLI::App& app, int& exit_code) {
  auto* command = app.add_subcommand(
      "fuse",
      "reflectance scans + heightfield + calibration -> the heightfield fused with the "
      "photometric normals");
  auto args = std::make_shared<FuseArgs>();
  AddScanInputs(command, *args, "a reflectance scan from the geometry scan's viewpoint");
  command
      ->add_option("--out", args->out,
                   "directory to write heightfield.exr, surroundings.exr, "
                   "photometric_normals.exr, fusion.json")
      ->required();
  command->add_option(
      "--view", args->views,
      "another viewpoint: RECORDING=POSE.yaml (the pose from toile localise); repeatable");
  command->add_option("--holdout", args->holdout,
                      "leave every N-th lamp position out of the normals, as toile fit will");
  command->add_option("--options", args->options, "the reflectance's options (YAML, as toile fit)")
      ->check(CLI::ExistingFile);
  command->add_option("--fusion", args->fusion, "the fusion's options (YAML, docs/heightfield.md)")
      ->check(CLI::ExistingFile);
  command->add_option("--figures", args->figures, "write PNG pictures of the three normal fields");
  command->footer(
      "Example: toile fuse session/ --heightfield heightfield/ --calibration calibration.yaml "
      "--out fused/ --holdout 8 && toile fit session/ --heightfield fused/ ...\n");
  command->callback([args, &exit_code] { exit_code = RunFuse(*args); });
}

void AddRtiCommands(CLI::App& app, int& exit_code) {
  {
    auto* command = app.add_subcommand(
        "import-rti", "an RTI capture (.lp + images) -> normals, Lafortune maps and a PTM");
    auto args = std::make_shared<ImportRtiArgs>();
    command->add_option("LP", args->lp, "the light file: its image count, then <image> <x> <y> <z>")
        ->required()
        ->check(CLI::ExistingFile);
    command
        ->add_option("--out", args->out,
                     "directory to write normals, rho_d, rho_s, lobe, ptm, rti.json")
        ->required();
    command->add_option("--holdout", args->holdout,
                        "leave every N-th light out of both fits and score them on it (8)");
    command->add_option("--options", args->options, "every option (YAML, docs/reflectance.md)")
        ->check(CLI::ExistingFile);
    command->add_option("--figures", args->figures, "write PNG pictures of the maps here");
    command->footer("Example: toile import-rti capture/lights.lp --out fit/ --holdout 8\n");
    command->callback([args, &exit_code] { exit_code = RunImportRti(*args); });
  }
  {
    auto* command = app.add_subcommand(
        "export-rti",
        "a reflectance scan -> an RTI capture (.lp + PNG) for RelightLab, RTIBuilder");
    auto args = std::make_shared<ExportRtiArgs>();
    AddScanInputs(command, *args, "a reflectance scan");
    command->add_option("--out", args->out, "directory to write light_NNN.png and lights.lp")
        ->required();
    command->footer(
        "Example: toile export-rti session/ --heightfield copy/ --calibration calibration.yaml "
        "--out "
        "rti/\n");
    command->callback([args, &exit_code] { exit_code = RunExportRti(*args); });
  }
}

}  // namespace toile::cli
