#include "toile/processing/structured_light/figures.h"

#include <fmt/format.h>

#include <algorithm>
#include <iterator>
#include <vector>

#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/processing/colour_map.h"

namespace toile::processing {

Status WriteDecodeFigures(const std::filesystem::path& directory,
                          const ProjectorCoordinates& merged, const Map3D& map) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  const int w = map.width(), h = map.height();
  // Depth: valid Z between robust bounds.
  std::vector<float> depths;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (map.valid(x, y)) depths.push_back(map.xyz(x, y, 2));
  Image<float> level(w, h, 1, 0.f);
  float lo = 0, hi = 0;
  if (!depths.empty()) {
    std::sort(depths.begin(), depths.end());
    lo = depths[depths.size() / 100];
    hi = std::max(depths[depths.size() * 99 / 100], lo + 1e-3f);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (map.valid(x, y)) level(x, y) = (hi - map.xyz(x, y, 2)) / (hi - lo);
  }
  const Image<uint8_t> depth =
      WithColourBar(TurboColours(level, map.valid), "distance from the camera (z, mm); black: none",
                    fmt::format("{:.2f} far", hi), fmt::format("near {:.2f}", lo));
  TOILE_RETURN_IF_ERROR(WriteImage(directory / "depth.png", depth.view(), Durability::kNone));
  // Why pixels were refused: the first reason in this order.
  struct Reason {
    uint8_t flag;
    uint8_t rgb[3];
  };
  static constexpr Reason kReasons[] = {
      {kDecodeSaturated, {230, 40, 40}},      {kDecodeLowContrast, {40, 70, 220}},
      {kDecodeAmbiguousBit, {230, 210, 40}},  {kDecodeLowModulation, {210, 60, 210}},
      {kDecodePhaseMismatch, {60, 210, 210}}, {kDecodeBitMismatch, {240, 140, 30}},
      {kDecodeOutOfRange, {60, 200, 60}}};
  static constexpr const char* kReasonNames[] = {
      "saturated",      "low contrast", "ambiguous bit", "low modulation",
      "phase mismatch", "bit mismatch", "out of range"};
  Image<uint8_t> flags(w, h, 3);
  Image<uint8_t> exposure(w, h, 1, uint8_t(0));
  int exposures = 1;
  if (!merged.exposure.empty()) {
    for (uint8_t e : merged.exposure.values()) exposures = std::max(exposures, e + 1);
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const uint8_t f = merged.flags(x, y);
      const uint8_t* rgb = nullptr;
      static constexpr uint8_t kValid[3] = {128, 128, 128}, kTriangulation[3] = {255, 255, 255};
      if (f == kDecodeValid) rgb = map.valid(x, y) ? kValid : kTriangulation;
      for (const auto& r : kReasons)
        if (!rgb && (f & r.flag)) rgb = r.rgb;
      for (int c = 0; c < 3; ++c) flags(x, y, c) = rgb ? rgb[c] : 0;
      if (!merged.exposure.empty() && map.valid(x, y)) {
        exposure(x, y) = uint8_t(255 * (merged.exposure(x, y) + 1) / exposures);
      }
    }
  std::vector<LegendEntry> legend{{"measured", {128, 128, 128}},
                                  {"refused by triangulation", {255, 255, 255}}};
  for (size_t r = 0; r < std::size(kReasons); ++r)
    legend.push_back(
        {kReasonNames[r], {kReasons[r].rgb[0], kReasons[r].rgb[1], kReasons[r].rgb[2]}});
  legend.push_back({"no code", {0, 0, 0}});
  TOILE_RETURN_IF_ERROR(
      WriteImage(directory / "flags.png",
                 WithLegend(flags, "why pixels were refused (the first reason)", legend).view(),
                 Durability::kNone));
  std::vector<LegendEntry> which;
  for (int e = 0; e < exposures; ++e) {
    const uint8_t grey = uint8_t(255 * (e + 1) / exposures);
    which.push_back({fmt::format("exposure {} of the bracket", e + 1), {grey, grey, grey}});
  }
  which.push_back({"not measured", {0, 0, 0}});
  return WriteImage(
      directory / "exposure.png",
      WithLegend(exposure, "the exposure each measured pixel was decoded from", which).view(),
      Durability::kNone);
}

}  // namespace toile::processing
