// Colour maps, shared by the processing stages' figures and the renderer, and the sRGB transfer
// they encode with (core/colorimetry.h's).
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "toile/core/colorimetry.h"
#include "toile/core/image.h"

namespace toile::processing {

// RGB pictures of `level` (one channel, 0 to 1, clamped) through the turbo colour map, black
// where `valid` is 0.
Image<uint8_t> TurboColours(const Image<float>& level, const Image<uint8_t>& valid);

using toile::SrgbDecode;
using toile::SrgbEncode;

// Texel rows run up the canvas (v grows with j): pictures are turned the right way up.
Image<uint8_t> UpsideUp(const Image<uint8_t>& image);

// A figure's key, drawn in a strip under the picture (RGB or grey, returned RGB): the title and
// either the turbo bar from level 0 to 1 with what its two ends mean, or swatches with names.
Image<uint8_t> WithColourBar(const Image<uint8_t>& picture, std::string_view title,
                             std::string_view low, std::string_view high);
struct LegendEntry {
  std::string name;
  std::array<uint8_t, 3> rgb;
};
Image<uint8_t> WithLegend(const Image<uint8_t>& picture, std::string_view title,
                          const std::vector<LegendEntry>& entries);

}  // namespace toile::processing
