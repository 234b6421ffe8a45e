// toile sim compare-map: a 3D map of a simulated scan against the simulator's truth.
#include <algorithm>
#include <cmath>
#include <vector>

#include "commands.h"
#include "toile/core/image_io.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::cli {
namespace {

int CompareMap(const std::string& session, const std::string& map_file) {
  const std::filesystem::path truth_file = std::filesystem::path(session) / "truth" / "camera_truth.exr";
  auto truth_points = ReadExr(truth_file, {"X", "Y", "Z", "surface"});
  if (!truth_points) return Fail(truth_points.error().message() + " (is it a simulated scan?)");
  auto lit = ReadExr(truth_file, {"projector_lit"});
  if (!lit) return Fail(lit.error().message());
  auto map = processing::ReadMap(map_file);
  if (!map) return Fail(map.error().message());
  const Image<float>& t = truth_points->pixels;
  if (t.width() != map->width() || t.height() != map->height()) {
    return Fail(fmt::format("the map is {}x{} but the session's camera is {}x{}", map->width(), map->height(),
                            t.width(), t.height()));
  }
  size_t canvas = 0, unlit = 0;
  std::vector<double> errors_um;
  for (int y = 0; y < t.height(); ++y)
    for (int x = 0; x < t.width(); ++x) {
      if (t(x, y, 3) != 1.f) continue;  // canvas only
      if (lit->pixels(x, y) < 0.5f) {
        ++unlit;
        continue;
      }
      ++canvas;
      if (!map->valid(x, y)) continue;
      const double dx = map->xyz(x, y, 0) - t(x, y, 0), dy = map->xyz(x, y, 1) - t(x, y, 1),
                   dz = map->xyz(x, y, 2) - t(x, y, 2);
      errors_um.push_back(1000 * std::sqrt(dx * dx + dy * dy + dz * dz));
    }
  if (canvas == 0 || errors_um.empty()) return Fail("no canvas pixel the projector reaches is valid in the map");
  std::sort(errors_um.begin(), errors_um.end());
  double squares = 0;
  for (double e : errors_um) squares += e * e;
  auto at = [&](double q) { return errors_um[std::min(errors_um.size() - 1, size_t(q * errors_um.size()))]; };
  fmt::print("canvas pixels the projector reaches: {} ({} more in its shadow)\n", canvas, unlit);
  fmt::print("valid: {:.2f} %\n", 100.0 * errors_um.size() / canvas);
  fmt::print("error along the pixel centre ray: RMS {:.1f} um, median {:.1f} um, 90th percentile {:.1f} um, "
             "99th {:.1f} um\n",
             std::sqrt(squares / errors_um.size()), at(0.5), at(0.9), at(0.99));
  return 0;
}

}  // namespace

void AddCompareCommand(CLI::App& app, int& exit_code) {
  CLI::App* sim = app.get_subcommand("sim");
  auto* compare = sim->add_subcommand("compare-map", "measure a simulated scan's 3D map against the simulator's truth");
  auto session = std::make_shared<std::string>();
  auto map = std::make_shared<std::string>();
  compare->add_option("SESSION", *session, "the simulated scan's session directory (with truth/)")->required()
      ->check(CLI::ExistingDirectory);
  compare->add_option("--map", *map, "the 3D map from toile decode")->required()->check(CLI::ExistingFile);
  compare->footer("Example: toile sim compare-map sessions/one --map map.exr\n"
                  "Counts canvas pixels the projector reaches (the others cannot be measured) and the error of\n"
                  "each valid point against the true point on its pixel's centre ray.\n");
  compare->callback([=, &exit_code] { exit_code = CompareMap(*session, *map); });
}

}  // namespace toile::cli
