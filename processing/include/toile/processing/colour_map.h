// Colour maps and the sRGB transfer, shared by the processing stages' figures and the renderer.
#pragma once

#include "toile/core/image.h"

namespace toile::processing {

// RGB pictures of `level` (one channel, 0 to 1, clamped) through the turbo colour map, black
// where `valid` is 0.
Image<uint8_t> TurboColours(const Image<float>& level, const Image<uint8_t>& valid);

// The sRGB transfer function: linear [0, 1] -> encoded [0, 1] (clamped), and back.
double SrgbEncode(double linear);
double SrgbDecode(double encoded);

// Texel rows run up the canvas (v grows with j): pictures are turned the right way up.
Image<uint8_t> UpsideUp(const Image<uint8_t>& image);

}  // namespace toile::processing
