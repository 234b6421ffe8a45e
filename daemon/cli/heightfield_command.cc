// toile heightfield: a 3D map -> the canvas's heightfield, its normals and its relief boxes.
#include "commands.h"
#include "toile/core/config.h"
#include "toile/core/image_io.h"
#include "toile/core/validate.h"
#include "toile/processing/heightfield/relief.h"

namespace toile::cli {
namespace {

struct HeightfieldArgs {
  std::string map, out, figures, options;
  std::optional<double> delta0;
  std::optional<int> cell;
};

// Every option of the stage, as `--options FILE` reads them.
struct HeightfieldOptions {
  processing::CanvasOptions canvas;
  processing::ReliefOptions relief;
  template <typename V>
  void Fields(V& v) {
    v("canvas", canvas);
    v("relief", relief);
  }
  Status Validate() const {
    return Check().Nested("canvas", canvas.Validate()).Nested("relief", relief.Validate()).Done();
  }
};

int RunHeightfield(const HeightfieldArgs& args) {
  auto loaded = LoadOptions<HeightfieldOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  HeightfieldOptions& options = *loaded;
  if (args.delta0) options.relief.delta0 = *args.delta0;
  if (args.cell) options.relief.cell_texels = *args.cell;
  if (auto valid = options.Validate(); !valid) return Fail(valid.error().message());
  auto map = processing::ReadMap(args.map);
  if (!map) return Fail(map.error().message());
  auto extraction = processing::ExtractHeightfield(*map, options.canvas);
  if (!extraction) return Fail(fmt::format("{}: {}", args.map, extraction.error().message()));
  auto relief = processing::ClassifyRelief(extraction->heightfield, options.relief);
  if (!relief) return Fail(relief.error().message());
  const std::filesystem::path out(args.out);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) return Fail(fmt::format("cannot create '{}': {}", out.string(), ec.message()));
  if (auto ok = processing::WriteHeightfield(out / "heightfield.exr", extraction->heightfield);
      !ok) {
    return Fail(ok.error().message());
  }
  if (extraction->surroundings.width() > 0) {
    if (auto ok = processing::WriteHeightfield(out / "surroundings.exr", extraction->surroundings);
        !ok) {
      return Fail(ok.error().message());
    }
  }
  if (auto ok = processing::WriteRelief(out / "relief.json", *relief); !ok)
    return Fail(ok.error().message());
  if (auto ok = WriteImage(out / "canvas_mask.png", extraction->mask.view()); !ok)
    return Fail(ok.error().message());
  if (!args.figures.empty()) {
    if (auto ok = processing::WriteHeightfieldFigures(args.figures, *extraction, *relief); !ok) {
      return Fail(ok.error().message());
    }
  }
  const auto& hf = extraction->heightfield;
  fmt::print(
      "heightfield {} x {} texels at {:.4f} mm, maximum height {:.3f} mm, bump plane {:.3f} mm\n",
      hf.width(), hf.height_texels(), hf.pitch_mm, hf.max_height_mm, relief->bump_plane_mm);
  fmt::print("boxes: {} at {} texels a cell;", relief->boxes.size(), options.relief.cell_texels);
  for (int n : {5, 10, 20, 50, 100}) fmt::print(" n={}: {}", n, processing::CountBoxes(*relief, n));
  fmt::print("\n-> {}\n", out.string());
  return 0;
}

}  // namespace

void AddHeightfieldCommand(CLI::App& app, int& exit_code) {
  auto* command = app.add_subcommand(
      "heightfield", "a 3D map -> the canvas heightfield, normals and relief boxes");
  auto args = std::make_shared<HeightfieldArgs>();
  command->add_option("MAP", args->map, "3D map from toile decode (EXR)")
      ->required()
      ->check(CLI::ExistingFile);
  command
      ->add_option(
          "--out", args->out,
          "directory to write heightfield.exr, surroundings.exr, relief.json, canvas_mask.png")
      ->required();
  command->add_option("--delta0", args->delta0,
                      "bump plane as a fraction of the maximum height (0.3)");
  command->add_option("--cell", args->cell, "box cell size in texels (20)");
  command->add_option("--options", args->options, "every option (YAML: canvas:, relief:)")
      ->check(CLI::ExistingFile);
  command->add_option("--figures", args->figures, "write PNG pictures of every stage here");
  command->footer(
      "Example: toile heightfield map.exr --out copy/ --delta0 0.3 --cell 20 --figures figures/\n");
  command->callback([args, &exit_code] { exit_code = RunHeightfield(*args); });
}

}  // namespace toile::cli
