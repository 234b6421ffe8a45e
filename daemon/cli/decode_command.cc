// toile decode: a recorded geometry scan -> an organised 3D map (EXR, and PLY on request).
#include "commands.h"
#include "toile/core/progress.h"
#include "toile/daemon/stages.h"

namespace toile::cli {
namespace {

int Decode(const std::string& recording_dir, const std::string& calibration_file,
           const std::string& options_file, const std::string& out, const std::string& ply,
           const std::string& figures) {
  auto options = LoadOptions<processing::StructuredLightOptions>(options_file);
  if (!options) return Fail(options.error().message());
  auto calibration = ReadCalibration(calibration_file);
  if (!calibration) return Fail(calibration.error().message());
  if (auto ok = PrepareOutputFile(out, "--out"); !ok) return Fail(ok.error().message());
  ProgressBar bar("decoding", 1);
  auto decoded = daemon::RunDecodeStage(recording_dir, *calibration, *options, {out, ply, figures},
                                        {ProgressTo(bar), {}});
  if (!decoded) return Fail(bar, decoded.error().message());
  bar.Finish(fmt::format("{} exposures, {:.1f}% of pixels valid -> {}", decoded->exposures,
                         100 * decoded->valid_fraction, out));
  return 0;
}

}  // namespace

void AddDecodeCommand(CLI::App& app, int& exit_code) {
  auto* decode = app.add_subcommand("decode", "decode a recorded geometry scan into a 3D map");
  auto recording = std::make_shared<std::string>();
  auto calibration = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto options = std::make_shared<std::string>();
  auto ply = std::make_shared<std::string>();
  auto figures = std::make_shared<std::string>();
  decode->add_option("RECORDING", *recording, "session directory holding a geometry stream")
      ->required()
      ->check(CLI::ExistingDirectory);
  decode->add_option("--calibration", *calibration, "rig calibration (calibration.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  decode
      ->add_option("--options", *options,
                   "decoding and triangulation thresholds (YAML: decode:, triangulation:)")
      ->check(CLI::ExistingFile);
  decode->add_option("--out", *out, "3D map to write (OpenEXR: X, Y, Z, confidence, valid)")
      ->required();
  decode->add_option("--ply", *ply, "also write the valid points as a binary PLY");
  decode->add_option("--figures", *figures,
                     "write PNG pictures (depth, why pixels were refused, exposure used) here");
  decode->footer(
      "Example: toile decode sessions/one --calibration sessions/one/truth/calibration.yaml --out "
      "map.exr --ply map.ply --figures figures/\n");
  decode->callback([=, &exit_code] {
    exit_code = Decode(*recording, *calibration, *options, *out, *ply, *figures);
  });
}

}  // namespace toile::cli
