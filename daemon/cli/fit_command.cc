// toile fit: reflectance scans + the heightfield + the calibration -> the per-texel Lafortune
// reflectance (processing/reflectance).
#include <filesystem>
#include <memory>

#include "commands.h"
#include "toile/core/progress.h"
#include "toile/core/validate.h"
#include "toile/processing/reflectance/reflectance.h"

namespace toile::cli {
namespace {

struct FitArgs {
  std::string recording, heightfield, calibration, out, options, figures;
  std::vector<std::string> views;  // RECORDING=POSE
  std::optional<int> holdout;
  bool no_shadow_rejection = false;
};

int RunFit(const FitArgs& args) {
  auto loaded = LoadOptions<processing::ReflectanceOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  processing::ReflectanceOptions& options = *loaded;
  if (args.holdout) options.holdout = *args.holdout;
  if (args.no_shadow_rejection) options.shadow_rejection = false;
  if (auto valid = options.Validate(); !valid) return Fail(valid.error().message());

  const std::filesystem::path dir(args.heightfield);
  auto hf = processing::ReadHeightfield(dir / "heightfield.exr");
  if (!hf) return Fail(hf.error().message());
  std::optional<processing::Heightfield> surroundings;
  if (std::filesystem::exists(dir / "surroundings.exr")) {
    auto s = processing::ReadHeightfield(dir / "surroundings.exr");
    if (!s) return Fail(s.error().message());
    surroundings = std::move(*s);
  } else {
    fmt::print(stderr,
               "toile: warning: no surroundings.exr in '{}': the frame casts no shadow (run "
               "toile heightfield again to write it)\n",
               dir.string());
  }
  auto calibration = ReadCalibration(args.calibration);
  if (!calibration) return Fail(calibration.error().message());

  // The geometry scan's own viewpoint, then the others with their poses.
  std::vector<std::unique_ptr<Recording>> recordings;
  std::vector<processing::ReflectanceView> views;
  auto add = [&](const std::string& path, const Rigid3<frame::View, frame::Camera>& pose) -> bool {
    auto rec = ReadRecording(path);
    if (!rec) {
      Fail(rec.error().message());
      return false;
    }
    recordings.push_back(std::make_unique<Recording>(std::move(*rec)));
    views.push_back({recordings.back().get(), pose});
    return true;
  };
  if (!add(args.recording, {})) return 1;
  for (const std::string& view : args.views) {
    const auto eq = view.find('=');
    if (eq == std::string::npos)
      return Fail(fmt::format("--view '{}': write it RECORDING=POSE.yaml", view));
    auto pose = ReadViewPose(view.substr(eq + 1));
    if (!pose) return Fail(pose.error().message());
    if (!add(view.substr(0, eq), *pose)) return 1;
  }

  ProgressBar bar("fitting the reflectance", 1);
  auto result = processing::FitReflectance(views, *hf, surroundings ? &*surroundings : nullptr,
                                           *calibration, options, [&](int done, int total) {
                                             bar.SetTotal(total);
                                             bar.Update(done);
                                           });
  if (!result) return Fail(result.error().message());
  bar.Finish();
  if (auto ok = processing::WriteReflectance(args.out, *result, options); !ok)
    return Fail(ok.error().message());
  if (!args.figures.empty()) {
    if (auto ok = processing::WriteReflectanceFigures(args.figures, *result); !ok)
      return Fail(ok.error().message());
  }
  const auto& r = result->report;
  fmt::print("{} of {} texels fitted ({} with too few samples) from {} lights of {} viewpoint(s)\n",
             r.fitted, r.texels, r.too_few, r.lights, r.views);
  fmt::print("samples:");
  for (size_t s = 0; s < size_t(processing::SampleStatus::kCount); ++s)
    fmt::print(" {} {}", processing::ToString(processing::SampleStatus(s)), r.samples[s]);
  fmt::print("\nfit RMS (median over texels) {:.5f} 1/sr", r.rms_median);
  if (r.held_out_lights > 0) {
    fmt::print("; {} lights held out: PSNR {:.2f} dB ({:.2f} dB behind the strokes)",
               r.held_out_lights, r.holdout_psnr_db, r.holdout_psnr_shadowed_texels_db);
  }
  fmt::print("\n{:.2f} s sampling, {:.2f} s fitting -> {}\n", r.sample_seconds, r.fit_seconds,
             args.out);
  return 0;
}

}  // namespace

void AddFitCommand(CLI::App& app, int& exit_code) {
  auto* command = app.add_subcommand(
      "fit", "reflectance scans + heightfield + calibration -> per-texel Lafortune reflectance");
  auto args = std::make_shared<FitArgs>();
  command
      ->add_option("RECORDING", args->recording,
                   "a reflectance scan from the geometry scan's viewpoint")
      ->required()
      ->check(CLI::ExistingDirectory);
  command
      ->add_option("--heightfield", args->heightfield,
                   "the output directory of toile heightfield (heightfield.exr, surroundings.exr)")
      ->required()
      ->check(CLI::ExistingDirectory);
  command
      ->add_option("--calibration", args->calibration,
                   "calibration.yaml with the arm and the radiometry")
      ->required()
      ->check(CLI::ExistingFile);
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

}  // namespace toile::cli
