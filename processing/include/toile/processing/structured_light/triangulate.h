// Triangulation of decoded projector coordinates with the rig calibration (distortion on both
// sides): the camera ray through each pixel meets the projector's column surface (the plane
// through the projector centre and its rays at the decoded column, locally at the decoded row);
// the decoded row is the consistency check: the distance between the camera ray and the projector
// ray of (column, row) must be small, else the pixel is rejected as an outlier.
// The result is an organised 3D map on the camera grid.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <span>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/image.h"
#include "toile/processing/structured_light/decode.h"

namespace toile::processing {

struct TriangulationOptions {
  double max_ray_distance_mm = 0.3;  // camera ray to projector ray, for the row check
  double min_depth_mm = 1;
  double max_depth_mm = 1e5;

  template <typename V>
  void Fields(V& v) {
    v("max_ray_distance_mm", max_ray_distance_mm);
    v("min_depth_mm", min_depth_mm);
    v("max_depth_mm", max_depth_mm);
  }
  Status Validate() const;
};

// The organised 3D map: per camera pixel, X, Y, Z in the camera frame (mm), NaN where invalid.
struct Map3D {
  Image<float> xyz;         // 3 channels
  Image<float> confidence;  // the phase modulation (DN) of the exposure it came from; 0 invalid
  Image<uint8_t> valid;     // 255 valid, 0 not

  int width() const { return valid.width(); }
  int height() const { return valid.height(); }
  size_t ValidCount() const;
};

// What triangulation needs of a calibration, computed once: the camera ray of every pixel and
// the projector's undistorted coordinates on its pixel-corner lattice (bilinear in between), so
// that a map costs no iterative undistortion per pixel.
class Triangulator {
 public:
  static Result<Triangulator> Create(const RigCalibration& calibration,
                                     const TriangulationOptions& options);
  // Needs both the column and the row coded.
  Result<Map3D> Run(const ProjectorCoordinates& coordinates) const;
  // Into `map`, reusing its images when they have the size already.
  Status RunInto(const ProjectorCoordinates& coordinates, Map3D& map) const;
  // A bracket straight into a map: per pixel the exposure MergeExposures would keep, without
  // writing the merged coordinates out first.
  Status RunInto(std::span<const ProjectorCoordinates> bracket, Map3D& map) const;

 private:
  Triangulator() = default;
  Eigen::Vector2d ProjectorNormalized(double col, double row) const;

  TriangulationOptions options_;
  int camera_width_ = 0, camera_height_ = 0, projector_width_ = 0, projector_height_ = 0;
  Image<float> camera_rays_;  // unit direction per camera pixel, 3 channels
  std::vector<double>
      projector_lattice_;  // (W + 2) x (H + 2) x 2 undistorted normalised coordinates
  std::vector<double> column_ripple_px_;  // RigCalibration::projector_column_ripple_px
  Eigen::Matrix3d camera_from_projector_rotation_;
  Eigen::Vector3d projector_centre_;  // in the camera frame
};

// Needs both the column and the row coded. (Builds a Triangulator; reuse one for many maps.)
Result<Map3D> Triangulate(const ProjectorCoordinates& coordinates,
                          const RigCalibration& calibration, const TriangulationOptions& options);

// float32 OpenEXR with channels X, Y, Z, confidence, valid (docs/3d-map.md).
Status WriteMap(const std::filesystem::path& path, const Map3D& map);
Result<Map3D> ReadMap(const std::filesystem::path& path);
// Binary little-endian PLY of the valid points: x, y, z (float, mm) and confidence.
Status WritePly(const std::filesystem::path& path, const Map3D& map);

}  // namespace toile::processing
