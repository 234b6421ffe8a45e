// How far one rig calibration lies from another: a calibration against the simulator's truth, or
// today's calibration against last month's (drift). Each part is compared where both have it.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/image.h"

namespace toile::calibration {

struct IntrinsicsDifference {
  double fx_percent = 0, fy_percent = 0;  // (measured / reference - 1) * 100
  double cx_px = 0, cy_px = 0;            // measured - reference
  // The largest distance between where the two models put a pixel's ray, in pixels, over a grid
  // of the image (distortion included): what the intrinsics' errors do to a measurement.
  double max_ray_px = 0;
};

struct ArmDifference {
  // The lamp's direction seen from the reference arm's pivot, over the lamp positions compared.
  double direction_rms_deg = 0, direction_max_deg = 0;
  double position_rms_mm = 0;  // the lamp's position, over the same positions
};

struct RadiometryDifference {
  std::array<double, 3> lamp_scale_percent{};  // per colour, at the reference's lamp setting
  double gamma = 0;                            // measured - reference
  double dark_level_dn = 0;                    // measured - reference
};

struct CalibrationDifference {
  IntrinsicsDifference camera;
  std::optional<IntrinsicsDifference> projector;
  // projector_from_camera: the distance between the translations and the angle between the
  // rotations.
  std::optional<double> projector_translation_mm, projector_rotation_deg;
  std::optional<ArmDifference> arm;
  std::optional<RadiometryDifference> radiometry;
};

// What a calibration's errors do to a geometry scan: the depth error along each camera pixel's ray
// where `reference` is right (the decoding perfect, so the calibration alone is measured).
struct DepthDifference {
  size_t points = 0;
  double median_um = 0, p90_um = 0, max_um = 0;  // of the distance to the reference's point
  double signed_median_um = 0;                   // along the ray: + farther than the reference
  // The shape's error: the RMS distance once the measured points are moved rigidly onto the
  // reference's (a rotated or shifted camera frame moves every point, and measures nothing
  // wrong), and the scale of the best similarity, (s - 1) in ppm.
  double rigid_rms_um = 0, scale_ppm = 0;
};

// `reference_xyz` (3 channels, NaN where no surface) holds per camera pixel the point its centre
// ray meets, in the reference's camera frame (the simulator's camera truth). Each point's
// projector coordinates by the reference are triangulated with the measured calibration (its
// column ripple left out: that belongs to the decoding). Needs both projectors.
Result<DepthDifference> CompareDepths(const RigCalibration& measured,
                                      const RigCalibration& reference,
                                      const Image<float>& reference_xyz);

// `lamp_positions` (commanded azimuth, elevation in degrees) are where the arms are compared.
// Intrinsics of other image sizes are refused.
Result<CalibrationDifference> CompareCalibrations(
    const RigCalibration& measured, const RigCalibration& reference,
    const std::vector<std::pair<double, double>>& lamp_positions);

}  // namespace toile::calibration
