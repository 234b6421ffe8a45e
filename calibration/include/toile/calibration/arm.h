// The light arm's calibration from chrome-sphere highlights: per sphere position, the sphere is
// found in its silhouette (sub-pixel limb points, fitted in 3D as the cone of rays tangent to a
// sphere of known radius) and, for every lamp position, the lamp's highlight at sub-pixel (an
// intensity centroid). Lamps are triangulated from the mirror rays of the sphere positions, the
// arm model is initialised on them (a similarity: pivot, turn, reach), then one Ceres refinement
// of the arm (camera_from_arm, reach, elevation offset, both scales) and the sphere centres on
// every highlight and limb point.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/image.h"
#include "toile/core/recording.h"
#include "toile/core/validate.h"

namespace toile::calibration {

struct ArmCalibrationOptions {
  int limb_rays = 360;             // radial profiles searched for the sphere's limb
  double min_limb_contrast = 0.3;  // background over the sphere, as a fraction of the median
  double min_limb_fraction = 0.4;  // of the profiles: fewer limb points, the sphere is not found
  double max_limb_residual_px = 0.75;  // limb points beyond are left out (shadows, dark paint)
  int highlight_window_px = 3;         // half-size of the centroid's window
  double min_highlight_snr = 12;       // peak over the disc's noise: below, no highlight
  double saturation_fraction = 0.98;   // of full scale: a highlight there is refused
  int min_sphere_positions = 2;        // the lamp's distance needs two sphere positions at least
  double min_sphere_spread_radii = 2;  // the positions must spread over this many radii
  int min_lamp_positions = 12;
  double min_elevation_span_deg = 20;      // the plan must spread this much in elevation...
  double min_azimuth_span_deg = 90;        // ...and in azimuth
  double max_highlight_residual_px = 1.0;  // highlights beyond (and beyond 4 x the median) left out
  double max_rms_px = 0.6;                 // a sphere position whose highlights fit worse: an error

  template <typename V>
  void Fields(V& v) {
    v("limb_rays", limb_rays);
    v("min_limb_contrast", min_limb_contrast);
    v("min_limb_fraction", min_limb_fraction);
    v("max_limb_residual_px", max_limb_residual_px);
    v("highlight_window_px", highlight_window_px);
    v("min_highlight_snr", min_highlight_snr);
    v("saturation_fraction", saturation_fraction);
    v("min_sphere_positions", min_sphere_positions);
    v("min_sphere_spread_radii", min_sphere_spread_radii);
    v("min_lamp_positions", min_lamp_positions);
    v("min_elevation_span_deg", min_elevation_span_deg);
    v("min_azimuth_span_deg", min_azimuth_span_deg);
    v("max_highlight_residual_px", max_highlight_residual_px);
    v("max_rms_px", max_rms_px);
  }
  Status Validate() const;
};

struct ArmCommand {
  double azimuth_deg = 0, elevation_deg = 0;
};

// One highlight found on the sphere.
struct SphereHighlight {
  int lamp = 0;           // index into the plan
  Eigen::Vector2d pixel;  // intensity centroid
};

// One sphere position of the capture, as found in the image.
struct SphereObservation {
  int index = 0;
  Image<float> silhouette;               // the per-pixel max of the silhouette frames
  Eigen::Vector2d disc_center_px{0, 0};  // the limb's image (centre and radius, coarse)
  double disc_radius_px = 0;
  std::vector<Eigen::Vector2d> limb;  // sub-pixel limb points
  std::vector<SphereHighlight> highlights;
  std::vector<std::string> missing;  // per lamp position without a highlight: why
};

struct ArmCapture {
  double sphere_radius_mm = 0;
  int camera_width = 0, camera_height = 0;
  std::vector<ArmCommand> plan;  // the commanded lamp positions
  std::vector<SphereObservation> spheres;
};

// The arm stream of a recording, with every sphere found and every highlight located.
// Errors name the recording, the sphere position and what to capture again. `progress(done,
// total)` is called per frame.
Result<ArmCapture> ReadArmCapture(const Recording& recording, const ArmCalibrationOptions& options,
                                  const std::function<void(int, int)>& progress = {});

struct ArmResult {
  ArmCalibration arm;
  // Per sphere position, per highlight used: its residual (px); rejected ones are negative.
  std::vector<std::vector<double>> highlight_residuals_px;
};

// The arm model in `camera`'s frame. Errors say what to capture again.
Result<ArmResult> CalibrateArm(const ArmCapture& capture, const PinholeIntrinsics& camera,
                               const ArmCalibrationOptions& options);

// Per sphere position, `arm_sphereKK.png`: the silhouette with the limb points found (green),
// the fitted sphere's outline (red) and the highlights (yellow; rejected ones magenta).
Status WriteArmFigures(const std::filesystem::path& directory, const ArmCapture& capture,
                       const PinholeIntrinsics& camera, const ArmResult& result);

}  // namespace toile::calibration
