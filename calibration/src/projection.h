// The residuals' shared arithmetic, templated for Ceres' automatic derivatives.
#pragma once

#include <ceres/rotation.h>

#include <Eigen/Core>

#include "toile/core/camera_model.h"

namespace toile::calibration {

// q = R p + t for a pose {angle-axis (3), translation (3)}.
template <typename T, typename P>
void TransformPoint(const T* pose, const P* p, T* q) {
  const T in[3] = {T(p[0]), T(p[1]), T(p[2])};
  ceres::AngleAxisRotatePoint(pose, in, q);
  for (int i = 0; i < 3; ++i) q[i] += pose[3 + i];
}

// The pixel of the device-frame point q through intrinsics k = {fx fy cx cy k1 k2 p1 p2 k3},
// less the observed pixel.
template <typename T, typename K>
void PixelResidual(const K* k, const T* q, const Eigen::Vector2d& observed, T* r) {
  T xd, yd;
  DistortNormalized(k + 4, T(q[0] / q[2]), T(q[1] / q[2]), &xd, &yd);
  r[0] = k[0] * xd + k[2] - observed.x();
  r[1] = k[1] * yd + k[3] - observed.y();
}

}  // namespace toile::calibration
