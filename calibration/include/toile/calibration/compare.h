// How far one rig calibration lies from another: a calibration against the simulator's truth, or
// today's calibration against last month's (drift). Each part is compared where both have it.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "toile/core/calibration.h"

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

// `lamp_positions` (commanded azimuth, elevation in degrees) are where the arms are compared.
// Intrinsics of other image sizes are refused.
Result<CalibrationDifference> CompareCalibrations(
    const RigCalibration& measured, const RigCalibration& reference,
    const std::vector<std::pair<double, double>>& lamp_positions);

}  // namespace toile::calibration
