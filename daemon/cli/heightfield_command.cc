// toile heightfield: a 3D map -> the canvas's heightfield, its normals and its relief boxes.
#include "commands.h"
#include "toile/daemon/stages.h"

namespace toile::cli {
namespace {

struct HeightfieldArgs {
  std::string map, out, figures, options;
  std::optional<double> delta0;
  std::optional<int> cell;
  std::vector<double> canvas_size;
};

int RunHeightfield(const HeightfieldArgs& args) {
  auto loaded = LoadOptions<daemon::HeightfieldOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  daemon::HeightfieldOptions& options = *loaded;
  if (args.delta0) options.relief.delta0 = *args.delta0;
  if (args.cell) options.relief.cell_texels = *args.cell;
  if (args.canvas_size.size() == 2)
    options.canvas.expected_size_mm = {args.canvas_size[0], args.canvas_size[1]};
  if (auto valid = options.Validate(); !valid) return Fail(valid.error().message());
  if (auto ok = PrepareOutputDir(args.out, "--out"); !ok) return Fail(ok.error().message());
  auto summary = daemon::RunHeightfieldStage(args.map, options, args.out, args.figures);
  if (!summary) return Fail(summary.error().message());
  fmt::print(
      "heightfield {} x {} texels at {:.4f} mm ({:.1f} x {:.1f} mm of canvas), maximum height "
      "{:.3f} mm, bump plane {:.3f} mm\n",
      summary->width, summary->height, summary->pitch_mm, summary->size_mm[0], summary->size_mm[1],
      summary->max_height_mm, summary->bump_plane_mm);
  fmt::print("boxes: {} at {} texels a cell;", summary->boxes, options.relief.cell_texels);
  for (const auto& [n, boxes] : summary->boxes_by_cell) fmt::print(" n={}: {}", n, boxes);
  fmt::print("\n-> {}\n", args.out);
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
  command
      ->add_option("--canvas-size", args->canvas_size,
                   "the canvas's width and height inside the frame (mm): a canvas found larger "
                   "or smaller is reported (canvas.expected_size_mm)")
      ->expected(2)
      ->delimiter(',')
      ->check(CLI::Range(0.1, 100000.0));  // mm: a canvas of 0.1 mm to 100 m
  command->add_option("--options", args->options, "every option (YAML: canvas:, relief:)")
      ->check(CLI::ExistingFile);
  command->add_option("--figures", args->figures, "write PNG pictures of every stage here");
  command->footer(
      "Example: toile heightfield map.exr --out copy/ --canvas-size 400,300 --figures figures/\n");
  command->callback([args, &exit_code] { exit_code = RunHeightfield(*args); });
}

}  // namespace toile::cli
