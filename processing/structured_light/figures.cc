#include "toile/core/files.h"
#include "toile/processing/structured_light/figures.h"

#include <algorithm>
#include <vector>

#include "toile/processing/colour_map.h"
#include "toile/core/image_io.h"

namespace toile::processing {

Status WriteDecodeFigures(const std::filesystem::path& directory, const ProjectorCoordinates& merged, const Map3D& map) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  const int w = map.width(), h = map.height();
  // Depth: valid Z between robust bounds.
  std::vector<float> depths;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (map.valid(x, y)) depths.push_back(map.xyz(x, y, 2));
  Image<float> level(w, h, 1, 0.f);
  if (!depths.empty()) {
    std::sort(depths.begin(), depths.end());
    const float lo = depths[depths.size() / 100], hi = std::max(depths[depths.size() * 99 / 100], lo + 1e-3f);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (map.valid(x, y)) level(x, y) = (hi - map.xyz(x, y, 2)) / (hi - lo);
  }
  const Image<uint8_t> depth = TurboColours(level, map.valid);
  TOILE_RETURN_IF_ERROR(WriteImage(directory / "depth.png", depth.view(), Durability::kNone));
  // Why pixels were refused: the first reason in this order.
  struct Reason {
    uint8_t flag;
    uint8_t rgb[3];
  };
  static constexpr Reason kReasons[] = {{kDecodeSaturated, {230, 40, 40}},     {kDecodeLowContrast, {40, 70, 220}},
                                        {kDecodeAmbiguousBit, {230, 210, 40}}, {kDecodeLowModulation, {210, 60, 210}},
                                        {kDecodePhaseMismatch, {60, 210, 210}}, {kDecodeBitMismatch, {240, 140, 30}},
                                        {kDecodeOutOfRange, {60, 200, 60}}};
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
  TOILE_RETURN_IF_ERROR(WriteImage(directory / "flags.png", flags.view(), Durability::kNone));
  return WriteImage(directory / "exposure.png", exposure.view(), Durability::kNone);
}

}  // namespace toile::processing
