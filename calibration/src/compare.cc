#include "toile/calibration/compare.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "statistics.h"
#include "toile/processing/structured_light/triangulate.h"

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

Result<DepthDifference> CompareDepths(const RigCalibration& measured,
                                      const RigCalibration& reference,
                                      const Image<float>& reference_xyz) {
  if (!measured.has_projector() || !reference.has_projector())
    return MakeError(ErrorCode::kInvalidArgument,
                     "comparing depths needs both calibrations' projectors");
  const int w = measured.camera.width, h = measured.camera.height;
  if (reference_xyz.width() != w || reference_xyz.height() != h || reference_xyz.channels() != 3)
    return MakeError(ErrorCode::kInvalidArgument,
                     "the points to compare depths on are {}x{}x{}, the camera {}x{}x3",
                     reference_xyz.width(), reference_xyz.height(), reference_xyz.channels(), w, h);
  auto point = [&](int x, int y) {
    return Eigen::Vector3d(reference_xyz(x, y, 0), reference_xyz(x, y, 1), reference_xyz(x, y, 2));
  };
  // The reference's projector coordinates of every point, as a perfect decoding would give them
  // (NaN elsewhere: not triangulated).
  auto coordinates = processing::ProjectorCoordinates::Empty(w, h);
  const auto projector_from_camera = *reference.projector_from_camera;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d p = point(x, y);
      if (!p.allFinite()) continue;
      const auto q =
          reference.projector->Project((projector_from_camera * Point3<frame::Camera>(p)).xyz);
      if (!q || q->x() < 0 || q->y() < 0 || q->x() > reference.projector->width - 1 ||
          q->y() > reference.projector->height - 1)
        continue;
      coordinates.column(x, y) = float(q->x());
      coordinates.row(x, y) = float(q->y());
    }
  RigCalibration geometry;  // the camera, the projector and their pose: not the arm's
  geometry.camera = measured.camera;
  geometry.projector = measured.projector;
  geometry.projector_from_camera = measured.projector_from_camera;
  processing::TriangulationOptions options;
  options.max_ray_distance_mm = 1e3;  // the rows' check would reject what is measured here
  TOILE_ASSIGN_OR_RETURN(const auto triangulator,
                         processing::Triangulator::Create(geometry, options));
  TOILE_ASSIGN_OR_RETURN(const processing::Map3D map, triangulator.Run(coordinates));
  std::vector<double> distances, along;
  std::vector<Eigen::Vector3d> truths, founds;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (!map.valid(x, y)) continue;
      const Eigen::Vector3d truth = point(x, y);
      const Eigen::Vector3d found(map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2));
      distances.push_back(1000 * (found - truth).norm());
      along.push_back(1000 * (found - truth).dot(truth.normalized()));
      truths.push_back(truth);
      founds.push_back(found);
    }
  if (distances.size() < 3)
    return MakeError(ErrorCode::kInvalidArgument,
                     "{} points to compare depths on are seen by the reference's projector (at "
                     "least 3 needed)",
                     distances.size());
  DepthDifference d;
  const Eigen::Map<const Eigen::Matrix3Xd> from(founds[0].data(), 3, Eigen::Index(founds.size())),
      to(truths[0].data(), 3, Eigen::Index(truths.size()));
  const Eigen::Matrix4d rigid = Eigen::umeyama(from, to, false);
  const Eigen::Matrix3Xd moved = (rigid.topLeftCorner<3, 3>() * from).colwise() +
                                 Eigen::Vector3d(rigid.topRightCorner<3, 1>());
  d.rigid_rms_um = 1000 * std::sqrt((moved - to).colwise().squaredNorm().mean());
  const Eigen::Matrix4d similarity = Eigen::umeyama(from, to, true);
  // umeyama takes the measured points onto the reference's: its scale is the inverse of theirs.
  d.scale_ppm = 1e6 * (1 / std::cbrt(similarity.topLeftCorner<3, 3>().determinant()) - 1);
  d.points = distances.size();
  d.signed_median_um = Median(along);
  std::sort(distances.begin(), distances.end());
  d.median_um = distances[distances.size() / 2];
  d.p90_um = distances[distances.size() * 9 / 10];
  d.max_um = distances.back();
  return d;
}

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
