// A calibrated camera and projector looking at a plane, and the exact frames of a pattern
// sequence as the camera would capture them (each camera pixel shows the projector pattern at
// the sub-pixel position its ray meets the plane), for tests and benchmarks of the whole
// structured-light chain.
#pragma once

#include <cmath>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/processing/structured_light/patterns.h"

namespace toile::processing::testing {

struct PlaneScene {
  RigCalibration calibration;
  double plane_z_mm = 450;
  Image<float> projector_column, projector_row;  // per camera pixel; NaN where the projector misses

  static PlaneScene Make(int camera_width, int camera_height, int projector_width,
                         int projector_height) {
    PlaneScene s;
    s.calibration.camera = {camera_width,
                            camera_height,
                            1.9 * camera_width,
                            1.9 * camera_width,
                            (camera_width - 1) / 2.0,
                            (camera_height - 1) / 2.0,
                            {-0.04, 0.01, 0, 0, 0}};
    s.calibration.projector = PinholeIntrinsics{projector_width,
                                                projector_height,
                                                1.6 * projector_width,
                                                1.6 * projector_width,
                                                (projector_width - 1) / 2.0,
                                                (projector_height - 1) / 2.0,
                                                {0.01, 0, 0, 0, 0}};
    // The projector 150 mm to the camera's right, turned 18 degrees towards it.
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(-18 * std::numbers::pi / 180, Eigen::Vector3d::UnitY())
            .toRotationMatrix();
    const Rigid3<frame::Camera, frame::Projector> camera_from_projector(r,
                                                                        Eigen::Vector3d(150, 0, 0));
    s.calibration.projector_from_camera = camera_from_projector.Inverse();
    s.projector_column = Image<float>(camera_width, camera_height, 1);
    s.projector_row = Image<float>(camera_width, camera_height, 1);
    for (int y = 0; y < camera_height; ++y)
      for (int x = 0; x < camera_width; ++x) {
        auto n = s.calibration.camera.PixelToNormalized({double(x), double(y)});
        const Point3<frame::Camera> p(n->x() * s.plane_z_mm, n->y() * s.plane_z_mm, s.plane_z_mm);
        auto px = s.calibration.projector->Project((*s.calibration.projector_from_camera * p).xyz);
        const bool inside = px && s.calibration.projector->Contains(*px);
        s.projector_column(x, y) =
            inside ? float(px->x()) : std::numeric_limits<float>::quiet_NaN();
        s.projector_row(x, y) = inside ? float(px->y()) : std::numeric_limits<float>::quiet_NaN();
      }
    return s;
  }

  // The capture of every pattern of `d`, 8-bit, between `black` and `white` DN.
  std::vector<AnyImage> Frames(const PatternDescriptor& d, double black, double white) const {
    std::vector<AnyImage> frames;
    const int w = projector_column.width(), h = projector_column.height();
    for (int i = 0; i < d.size(); ++i) {
      Image<uint8_t> frame(w, h, 1);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const double col = projector_column(x, y), row = projector_row(x, y);
          const double level = std::isfinite(col) ? PatternLevelAt(d, i, col, row) : 0.0;
          frame(x, y) = uint8_t(std::lround(black + (white - black) * level));
        }
      frames.emplace_back(std::move(frame));
    }
    return frames;
  }
};

}  // namespace toile::processing::testing
