// toile sim compare-map: a 3D map of a simulated scan against the simulator's truth.
#include "commands.h"
#include "toile/processing/structured_light/triangulate.h"
#include "toile/sim/capture.h"

namespace toile::cli {
namespace {

int CompareMap(const std::string& session, const std::string& map_file) {
  auto truth = sim::ReadCameraTruth(std::filesystem::path(session) / "truth");
  if (!truth) return Fail(truth.error().message() + " (is it a simulated scan?)");
  auto map = processing::ReadMap(map_file);
  if (!map) return Fail(map.error().message());
  if (truth->xyz.width() != map->width() || truth->xyz.height() != map->height()) {
    return Fail(fmt::format("the map is {}x{} but the session's camera is {}x{}", map->width(),
                            map->height(), truth->xyz.width(), truth->xyz.height()));
  }
  const sim::MapScore s = sim::ScoreMap(map->xyz, map->valid, *truth);
  if (s.valid == 0) return Fail("no canvas pixel the projector reaches is valid in the map");
  fmt::print("canvas pixels the projector reaches: {} ({} more in its shadow)\n", s.canvas,
             s.unlit);
  fmt::print("valid: {:.2f} %\n", 100.0 * s.valid_fraction());
  fmt::print(
      "error along the pixel centre ray: RMS {:.1f} um, median {:.1f} um, 90th percentile {:.1f} "
      "um, "
      "99th {:.1f} um\n",
      s.rms_um, s.median_um, s.p90_um, s.p99_um);
  return 0;
}

}  // namespace

void AddCompareCommand(CLI::App& app, int& exit_code) {
  CLI::App* sim = app.get_subcommand("sim");
  auto* compare = sim->add_subcommand(
      "compare-map", "measure a simulated scan's 3D map against the simulator's truth");
  auto session = std::make_shared<std::string>();
  auto map = std::make_shared<std::string>();
  compare->add_option("SESSION", *session, "the simulated scan's session directory (with truth/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  compare->add_option("--map", *map, "the 3D map from toile decode")
      ->required()
      ->check(CLI::ExistingFile);
  compare->footer(
      "Example: toile sim compare-map sessions/one --map map.exr\n"
      "Counts canvas pixels the projector reaches (the others cannot be measured) and the error "
      "of\n"
      "each valid point against the true point on its pixel's centre ray.\n");
  compare->callback([=, &exit_code] { exit_code = CompareMap(*session, *map); });
}

}  // namespace toile::cli
