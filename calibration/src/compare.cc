#include "toile/calibration/compare.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace toile::calibration {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

Result<IntrinsicsDifference> CompareIntrinsics(const PinholeIntrinsics& measured,
                                               const PinholeIntrinsics& reference,
                                               const char* device) {
  if (measured.width != reference.width || measured.height != reference.height)
    return MakeError(ErrorCode::kInvalidArgument,
                     "the {}s differ in size ({}x{} against {}x{}): not the same device", device,
                     measured.width, measured.height, reference.width, reference.height);
  IntrinsicsDifference d;
  d.fx_percent = 100 * (measured.fx / reference.fx - 1);
  d.fy_percent = 100 * (measured.fy / reference.fy - 1);
  d.cx_px = measured.cx - reference.cx;
  d.cy_px = measured.cy - reference.cy;
  // Each grid pixel's ray by the measured model, back into a pixel by the reference one.
  constexpr int kSteps = 16;
  for (int j = 0; j <= kSteps; ++j)
    for (int i = 0; i <= kSteps; ++i) {
      const Eigen::Vector2d pixel((measured.width - 1) * double(i) / kSteps,
                                  (measured.height - 1) * double(j) / kSteps);
      const auto ray = measured.PixelToNormalized(pixel);
      if (!ray) continue;
      const Eigen::Vector2d back = reference.NormalizedToPixel(reference.Distort(*ray));
      d.max_ray_px = std::max(d.max_ray_px, (back - pixel).norm());
    }
  return d;
}

ArmDifference CompareArms(const ArmCalibration& measured, const ArmCalibration& reference,
                          const std::vector<std::pair<double, double>>& positions) {
  ArmDifference d;
  const Eigen::Vector3d pivot = reference.camera_from_arm.origin().xyz;
  double angles = 0, distances = 0;
  for (const auto& [azimuth, elevation] : positions) {
    const Eigen::Vector3d truth = reference.LampPosition(azimuth, elevation).xyz,
                          found = measured.LampPosition(azimuth, elevation).xyz;
    const Eigen::Vector3d a = truth - pivot, b = found - pivot;
    const double angle = std::atan2(a.cross(b).norm(), a.dot(b)) * kDeg;
    angles += angle * angle;
    d.direction_max_deg = std::max(d.direction_max_deg, angle);
    distances += (truth - found).squaredNorm();
  }
  const double n = double(std::max<size_t>(1, positions.size()));
  d.direction_rms_deg = std::sqrt(angles / n);
  d.position_rms_mm = std::sqrt(distances / n);
  return d;
}

RadiometryDifference CompareRadiometry(const RadiometricCalibration& measured,
                                       const RadiometricCalibration& reference) {
  RadiometryDifference d;
  for (int c = 0; c < 3; ++c)
    d.lamp_scale_percent[size_t(c)] =
        100 *
        (measured.LampScale(c, reference.lamp_intensity) / reference.lamp_scale[size_t(c)] - 1);
  d.gamma = measured.gamma - reference.gamma;
  d.dark_level_dn = measured.dark_level_dn - reference.dark_level_dn;
  return d;
}

}  // namespace

Result<CalibrationDifference> CompareCalibrations(
    const RigCalibration& measured, const RigCalibration& reference,
    const std::vector<std::pair<double, double>>& lamp_positions) {
  CalibrationDifference d;
  TOILE_ASSIGN_OR_RETURN(d.camera, CompareIntrinsics(measured.camera, reference.camera, "camera"));
  if (measured.has_projector() && reference.has_projector()) {
    TOILE_ASSIGN_OR_RETURN(
        d.projector, CompareIntrinsics(*measured.projector, *reference.projector, "projector"));
    d.projector_translation_mm =
        TranslationDistance(*measured.projector_from_camera, *reference.projector_from_camera);
    d.projector_rotation_deg =
        RotationAngle(*measured.projector_from_camera, *reference.projector_from_camera) * kDeg;
  }
  if (measured.arm && reference.arm)
    d.arm = CompareArms(*measured.arm, *reference.arm, lamp_positions);
  if (measured.radiometry && reference.radiometry)
    d.radiometry = CompareRadiometry(*measured.radiometry, *reference.radiometry);
  return d;
}

}  // namespace toile::calibration
