// The light arm's geometry: how commanded angles place the lamp. One definition serves the
// simulator (its truth) and the calibration (the model it fits, in Ceres' jets too).
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "toile/core/geometry.h"

namespace toile {

// The arm's joints: true angle = scale * commanded + offset; the lamp at radius + lamp offset
// from the pivot along the arm, in the arm frame (azimuth from +x towards +y, elevation above the
// xy plane, as DirectionFromAzimuthElevation).
struct ArmAxes {
  double radius_mm = 400;
  double lamp_offset_mm = 0;
  double azimuth_offset_deg = 0;
  double elevation_offset_deg = 0;
  double azimuth_scale = 1;
  double elevation_scale = 1;

  Point3<frame::Arm> LampInArm(double commanded_azimuth_deg, double commanded_elevation_deg) const;
};

// The lamp in the arm frame for a reach (radius + lamp offset) and the joints' offsets and
// scales, in any scalar type.
template <typename T>
Eigen::Matrix<T, 3, 1> LampInArm(const T& reach_mm, const T& azimuth_offset_deg,
                                 const T& elevation_offset_deg, const T& azimuth_scale,
                                 const T& elevation_scale, double commanded_azimuth_deg,
                                 double commanded_elevation_deg) {
  using std::cos;
  using std::sin;
  const double to_rad = M_PI / 180.0;
  const T az = (azimuth_scale * commanded_azimuth_deg + azimuth_offset_deg) * to_rad;
  const T el = (elevation_scale * commanded_elevation_deg + elevation_offset_deg) * to_rad;
  return Eigen::Matrix<T, 3, 1>(reach_mm * cos(el) * cos(az), reach_mm * cos(el) * sin(az),
                                reach_mm * sin(el));
}

inline Point3<frame::Arm> ArmAxes::LampInArm(double commanded_azimuth_deg,
                                             double commanded_elevation_deg) const {
  return Point3<frame::Arm>(toile::LampInArm<double>(
      radius_mm + lamp_offset_mm, azimuth_offset_deg, elevation_offset_deg, azimuth_scale,
      elevation_scale, commanded_azimuth_deg, commanded_elevation_deg));
}

}  // namespace toile
