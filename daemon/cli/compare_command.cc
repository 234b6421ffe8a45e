// toile sim compare-map: a 3D map of a simulated scan (or a heightfield along the map's rays)
// against the simulator's truth.
#include <limits>

#include "commands.h"
#include "toile/core/image_io.h"
#include "toile/processing/colour_map.h"
#include "toile/processing/heightfield/fusion.h"
#include "toile/processing/structured_light/triangulate.h"
#include "toile/sim/capture.h"
#include "toile/sim/scores.h"

namespace toile::cli {
namespace {

struct CompareArgs {
  std::string session, map, heightfield, errors, normal_errors;
};

// `values` through the turbo colour map from 0 to `full_scale`, black where NaN (not scored).
Image<uint8_t> ScorePicture(const Image<float>& values, float full_scale, const std::string& title,
                            const std::string& top) {
  Image<float> level(values.width(), values.height(), 1, 0.f);
  Image<uint8_t> shown(values.width(), values.height(), 1, uint8_t(0));
  for (int y = 0; y < values.height(); ++y)
    for (int x = 0; x < values.width(); ++x) {
      if (!std::isfinite(values(x, y))) continue;
      level(x, y) = std::min(1.f, values(x, y) / full_scale);
      shown(x, y) = 255;
    }
  return processing::WithColourBar(processing::TurboColours(level, shown), title, "0", top);
}

// Each canvas pixel's error along its ray, turbo from 0 to 100 um; black where not measured.
Image<uint8_t> ErrorPicture(const processing::Map3D& map, const sim::TruePoints& truth) {
  Image<float> error_um(map.width(), map.height(), 1, std::numeric_limits<float>::quiet_NaN());
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) {
      if (!map.valid(x, y) || truth.surface(x, y) != uint8_t(sim::SurfaceCode::kCanvas)) continue;
      double e2 = 0;
      for (int c = 0; c < 3; ++c)
        e2 += std::pow(1000.0 * (map.xyz(x, y, c) - truth.xyz(x, y, c)), 2);
      error_um(x, y) = float(std::sqrt(e2));
    }
  return ScorePicture(error_um, 100, "error along each pixel's ray (um)", "100 or more");
}

int CompareMap(const CompareArgs& a) {
  auto truth = sim::ReadCameraTruth(std::filesystem::path(a.session) / "truth");
  if (!truth) return Fail(truth.error().message() + " (is it a simulated scan?)");
  auto map = processing::ReadMap(a.map);
  if (!map) return Fail(map.error().message());
  if (truth->xyz.width() != map->width() || truth->xyz.height() != map->height()) {
    return Fail(fmt::format("the map is {}x{} but the session's camera is {}x{}", map->width(),
                            map->height(), truth->xyz.width(), truth->xyz.height()));
  }
  if (!a.heightfield.empty()) {
    auto hf = processing::ReadHeightfieldIn(a.heightfield);
    if (!hf) return Fail(hf.error().message());
    *map = processing::MapOnHeightfield(*map, *hf);
  }
  const sim::MapScore s = sim::ScoreMap(map->xyz, map->valid, *truth);
  if (s.valid == 0) return Fail("no canvas pixel the projector reaches is valid in the map");
  const sim::NormalScore n = sim::ScoreMapNormals(map->xyz, map->valid, *truth);
  fmt::print("canvas pixels the projector reaches: {} ({} more in its shadow)\n", s.canvas,
             s.unlit);
  fmt::print("valid: {:.2f} %\n", 100.0 * s.valid_fraction());
  fmt::print(
      "error along the pixel centre ray: RMS {:.1f} um, median {:.1f} um, 90th percentile {:.1f} "
      "um, 99th {:.1f} um\n",
      s.rms_um, s.median_um, s.p90_um, s.p99_um);
  fmt::print(
      "error to the true surface, normal to it: RMS {:.1f} um, median {:.1f} um, 99th {:.1f} um\n",
      s.surface_rms_um, s.surface_median_um, s.surface_p99_um);
  fmt::print(
      "normals at the camera's pixels: RMS {:.2f} deg, median {:.2f}, 90th percentile {:.2f}, "
      "99th {:.2f}\n",
      n.rms_deg, n.median_deg, n.p90_deg, n.p99_deg);
  if (!a.errors.empty()) {
    if (auto ok = WriteImage(a.errors, ErrorPicture(*map, *truth).view()); !ok)
      return Fail(ok.error().message());
  }
  if (!a.normal_errors.empty()) {
    const Image<float> angles = sim::MapNormalErrors(map->xyz, map->valid, *truth);
    const Image<uint8_t> picture =
        ScorePicture(angles, 10, "normal error at each pixel (deg)", "10 or more");
    if (auto ok = WriteImage(a.normal_errors, picture.view()); !ok)
      return Fail(ok.error().message());
  }
  return 0;
}

}  // namespace

void AddCompareCommand(CLI::App& app, int& exit_code) {
  CLI::App* sim = app.get_subcommand("sim");
  auto* compare = sim->add_subcommand(
      "compare-map", "measure a simulated scan's 3D map against the simulator's truth");
  auto args = std::make_shared<CompareArgs>();
  compare
      ->add_option("SESSION", args->session, "the simulated scan's session directory (with truth/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  compare->add_option("--map", args->map, "the 3D map from toile decode")
      ->required()
      ->check(CLI::ExistingFile);
  compare
      ->add_option("--heightfield", args->heightfield,
                   "score this heightfield directory instead (toile heightfield or toile fuse), "
                   "along the map's rays")
      ->check(CLI::ExistingDirectory);
  compare->add_option("--errors", args->errors, "write each pixel's error as a PNG picture");
  compare->add_option("--normal-errors", args->normal_errors,
                      "write each pixel's normal error as a PNG picture");
  compare->footer(
      "Example: toile sim compare-map sessions/one --map map.exr --heightfield fused/ --errors "
      "errors.png\n"
      "Counts canvas pixels the projector reaches (the others cannot be measured) and the error "
      "of\n"
      "each valid point against the true point on its pixel's centre ray, and to the nearest "
      "point\n"
      "of the true surface (the form error of VDI/VDE 2634).\n");
  compare->callback([args, &exit_code] { exit_code = CompareMap(*args); });
}

}  // namespace toile::cli
