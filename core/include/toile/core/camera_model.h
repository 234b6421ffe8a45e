// The pinhole camera with Brown-Conrady distortion (k1, k2, p1, p2, k3), exactly OpenCV's
// model and conventions: pixel centres at integer coordinates, x right, y down, z forward.
// The projector is the same model used as an inverse camera.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>

#include "toile/core/error.h"
#include "toile/core/geometry.h"

namespace toile {

// OpenCV's order: k1, k2, p1, p2, k3.
struct BrownConrady {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;

  std::array<double, 5> AsArray() const { return {k1, k2, p1, p2, k3}; }
  static BrownConrady FromArray(const std::array<double, 5>& c) {
    return {c[0], c[1], c[2], c[3], c[4]};
  }
  bool IsZero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
};

// The distortion of a normalised point, templated so that Ceres can differentiate it.
// `d` is {k1, k2, p1, p2, k3}.
template <typename T, typename D>
void DistortNormalized(const D* d, const T& x, const T& y, T* xd, T* yd) {
  const T r2 = x * x + y * y;
  const T radial = T(1) + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  const T xy2 = T(2) * x * y;
  *xd = x * radial + d[2] * xy2 + d[3] * (r2 + T(2) * x * x);
  *yd = y * radial + d[2] * (r2 + T(2) * y * y) + d[3] * xy2;
}

struct PinholeIntrinsics {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  BrownConrady distortion;

  // Positive focal lengths and image size; errors name the field.
  Status Validate() const;

  Eigen::Matrix3d K() const;

  // Normalised (undistorted) image coordinates -> distorted normalised coordinates.
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  // The inverse of Distort, solved by Newton's method to full double precision. Returns
  // nullopt where the distortion is not invertible (far outside the image).
  std::optional<Eigen::Vector2d> Undistort(const Eigen::Vector2d& distorted) const;

  // A point in the device frame -> pixel; nullopt behind the camera (z <= 0).
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point) const;
  // Pixel -> undistorted normalised coordinates (x/z, y/z), as cv::undistortPoints without P.
  std::optional<Eigen::Vector2d> PixelToNormalized(const Eigen::Vector2d& pixel) const;
  // Distorted normalised coordinates -> pixel (applies K only).
  Eigen::Vector2d NormalizedToPixel(const Eigen::Vector2d& distorted) const;

  // Whether a pixel position lies in [-0.5, size - 0.5) on both axes.
  bool Contains(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < width - 0.5 &&
           pixel.y() < height - 0.5;
  }
};

// Intrinsics bound to the frame of their device: a PinholeCamera<frame::Camera> projects only
// points in the camera frame.
template <typename F>
class PinholeCamera {
 public:
  PinholeCamera() = default;
  explicit PinholeCamera(const PinholeIntrinsics& intrinsics) : intrinsics_(intrinsics) {}

  const PinholeIntrinsics& intrinsics() const { return intrinsics_; }
  PinholeIntrinsics& intrinsics() { return intrinsics_; }
  int width() const { return intrinsics_.width; }
  int height() const { return intrinsics_.height; }

  std::optional<Eigen::Vector2d> Project(const Point3<F>& point) const {
    return intrinsics_.Project(point.xyz);
  }

  // The ray from the optical centre through a pixel; nullopt where distortion has no inverse.
  std::optional<Ray3<F>> RayThroughPixel(const Eigen::Vector2d& pixel) const {
    auto n = intrinsics_.PixelToNormalized(pixel);
    if (!n) return std::nullopt;
    return Ray3<F>{Point3<F>(0, 0, 0),
                   Vector3<F>(Eigen::Vector3d(n->x(), n->y(), 1.0).normalized())};
  }

 private:
  PinholeIntrinsics intrinsics_;
};

}  // namespace toile
