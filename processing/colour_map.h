// Shared by the processing stages' figures (internal to the module).
#pragma once

#include "toile/core/image.h"

namespace toile::processing {

// RGB pictures of `level` (one channel, 0 to 1, clamped) through the turbo colour map, black
// where `valid` is 0.
Image<uint8_t> TurboColours(const Image<float>& level, const Image<uint8_t>& valid);

}  // namespace toile::processing
