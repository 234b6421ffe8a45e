// The simulator's truth in the processing chain's own types, so that a stage can be run on the
// truth to measure what the rest of the chain allows: the fit on the true geometry and the true
// calibration bounds what a better heightfield or calibration could gain.
#pragma once

#include "toile/processing/heightfield/heightfield.h"
#include "toile/sim/capture.h"

namespace toile::daemon {

// The canvas's true heightfield (texel (i, j) = the painting's canvas texel, its pitch) in the
// frame the processing chain uses, and the whole scene grid (frame and wall) as its surroundings
// for the reflectance's shadow rays.
struct TrueGeometry {
  processing::Heightfield heightfield, surroundings;
};
TrueGeometry TrueGeometryOf(const sim::CaptureRenderer& renderer);

}  // namespace toile::daemon
