// Operations on heightfields h(u, v) sampled on a regular grid (texel (i, j) at (i, j) * pitch,
// heights in mm), shared by the simulator and the processing chain.
#pragma once

#include "toile/core/image.h"

namespace toile {

// Unit normals (3 channels: nx, ny, nz, nz > 0) from all the triangles that each point forms
// with consecutive pairs of its 8 neighbours, area-weighted. Neighbours outside the grid or
// with a non-finite height are left out; a point with no triangle gets (0, 0, 1).
Image<float> NormalsFromHeights(ConstImageView<float> heights, double pitch_mm);

}  // namespace toile
