// A 2048 x 1536 camera with strong radial and some decentring distortion: the camera model's
// tests and its benchmark against OpenCV use the same lens.
#pragma once

#include "toile/core/camera_model.h"

namespace toile::testing {

inline PinholeIntrinsics StrongDistortion() {
  PinholeIntrinsics k;
  k.width = 2048;
  k.height = 1536;
  k.fx = 2210.5;
  k.fy = 2205.25;
  k.cx = 1019.3;
  k.cy = 771.8;
  k.distortion = {-0.32, 0.14, 0.0017, -0.0011, -0.035};
  return k;
}

}  // namespace toile::testing
