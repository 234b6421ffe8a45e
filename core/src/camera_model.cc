#include "toile/core/camera_model.h"

#include <cmath>

#include "toile/core/validate.h"

namespace toile {

Status PinholeIntrinsics::Validate() const {
  return Check()
      .Positive("width", width)
      .Positive("height", height)
      .Positive("fx", fx)
      .Positive("fy", fy)
      .Finite("cx", cx)
      .Finite("cy", cy)
      .Finite("distortion.k1", distortion.k1)
      .Finite("distortion.k2", distortion.k2)
      .Finite("distortion.p1", distortion.p1)
      .Finite("distortion.p2", distortion.p2)
      .Finite("distortion.k3", distortion.k3)
      .Done();
}

Eigen::Matrix3d PinholeIntrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d PinholeIntrinsics::Distort(const Eigen::Vector2d& normalized) const {
  const auto d = distortion.AsArray();
  Eigen::Vector2d out;
  DistortNormalized(d.data(), normalized.x(), normalized.y(), &out.x(), &out.y());
  return out;
}

std::optional<Eigen::Vector2d> PinholeIntrinsics::Undistort(
    const Eigen::Vector2d& distorted) const {
  if (distortion.IsZero()) return distorted;
  const double k1 = distortion.k1, k2 = distortion.k2, k3 = distortion.k3;
  const double p1 = distortion.p1, p2 = distortion.p2;
  Eigen::Vector2d x = distorted;
  for (int iteration = 0; iteration < 100; ++iteration) {
    const double r2 = x.squaredNorm();
    const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2);  // d radial / d r2
    const double xx = x.x(), yy = x.y();
    Eigen::Vector2d f(xx * radial + 2 * p1 * xx * yy + p2 * (r2 + 2 * xx * xx) - distorted.x(),
                      yy * radial + p1 * (r2 + 2 * yy * yy) + 2 * p2 * xx * yy - distorted.y());
    Eigen::Matrix2d j;
    j(0, 0) = radial + 2 * xx * xx * dradial + 2 * p1 * yy + 6 * p2 * xx;
    j(0, 1) = 2 * xx * yy * dradial + 2 * p1 * xx + 2 * p2 * yy;
    j(1, 0) = j(0, 1);
    j(1, 1) = radial + 2 * yy * yy * dradial + 6 * p1 * yy + 2 * p2 * xx;
    const double det = j.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) return std::nullopt;
    const Eigen::Vector2d step = j.inverse() * f;
    x -= step;
    if (!x.allFinite()) return std::nullopt;
    if (step.norm() <= 1e-15 * (1 + x.norm())) break;
  }
  // A converged root must reproduce the input; a diverged one is refused.
  if ((Distort(x) - distorted).norm() > 1e-12 * (1 + distorted.norm())) return std::nullopt;
  return x;
}

std::optional<Eigen::Vector2d> PinholeIntrinsics::Project(const Eigen::Vector3d& point) const {
  if (!(point.z() > 0)) return std::nullopt;
  return NormalizedToPixel(Distort(Eigen::Vector2d(point.x() / point.z(), point.y() / point.z())));
}

Eigen::Vector2d PinholeIntrinsics::NormalizedToPixel(const Eigen::Vector2d& distorted) const {
  return {fx * distorted.x() + cx, fy * distorted.y() + cy};
}

std::optional<Eigen::Vector2d> PinholeIntrinsics::PixelToNormalized(
    const Eigen::Vector2d& pixel) const {
  return Undistort(Eigen::Vector2d((pixel.x() - cx) / fx, (pixel.y() - cy) / fy));
}

}  // namespace toile
