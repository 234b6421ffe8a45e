// Camera localisation by structured light (the paper's registration of the reflectance photos):
// with the camera at a new viewpoint, the codes are projected and decoded; each decoded
// projector coordinate is matched to the point of the geometry scan's 3D map that the projector
// lit there; the 2D-3D correspondences give the pose by RANSAC PnP, refined with Ceres.
#pragma once

#include "toile/core/calibration.h"
#include "toile/core/validate.h"
#include "toile/processing/structured_light/decode.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::calibration {

struct LocaliseOptions {
  int ransac_points = 5000;  // correspondences drawn for RANSAC (all of them for the refinement)
  int ransac_iterations = 500;
  double ransac_threshold_px = 2.0;  // reprojection error of an inlier
  double huber_px = 0.5;             // the refinement's robust loss
  double max_step_mm =
      1.0;  // map points further apart at one projector position: an occlusion edge, no match
  int min_inliers = 200;  // fewer: the pose is not trusted (an error)

  template <typename V>
  void Fields(V& v) {
    v("ransac_points", ransac_points);
    v("ransac_iterations", ransac_iterations);
    v("ransac_threshold_px", ransac_threshold_px);
    v("huber_px", huber_px);
    v("max_step_mm", max_step_mm);
    v("min_inliers", min_inliers);
  }
  Status Validate() const;
};

struct Localisation {
  Rigid3<frame::View, frame::Camera>
      view_from_camera;        // the new viewpoint, from the geometry scan's camera
  size_t correspondences = 0;  // decoded view pixels matched to a map point
  size_t inliers = 0;          // of them, within ransac_threshold_px after the refinement
  double rms_px = 0;           // reprojection RMS of the inliers
};

// `map` is the geometry scan's 3D map (camera frame), `view` the codes decoded at the new
// viewpoint, `calibration` the rig's (with its projector; the same camera at both viewpoints).
Result<Localisation> Localise(const processing::Map3D& map,
                              const processing::ProjectorCoordinates& view,
                              const RigCalibration& calibration, const LocaliseOptions& options);

}  // namespace toile::calibration
