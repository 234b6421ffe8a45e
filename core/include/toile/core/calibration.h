// The rig calibration file (docs/calibration.md): one YAML file readable by cv::FileStorage,
// versioned, with every parameter and the residuals it was fitted with.
#pragma once

#include <array>
#include <cmath>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "toile/core/arm_model.h"
#include "toile/core/camera_model.h"
#include "toile/core/error.h"
#include "toile/core/geometry.h"

namespace cv {
class FileStorage;
}

namespace toile {

inline constexpr int kCalibrationFormatVersion = 1;

// How one board pose of the calibration fitted.
struct CalibrationView {
  int pose = 0;
  int corners = 0;            // corners found in the camera image
  int projector_corners = 0;  // of them, located in projector pixels
  double camera_rms_px = -1;  // -1: not fitted
  double projector_rms_px = -1;
  std::string rejected;  // why the view was left out; empty when used
};

// What the calibration's own board poses show when each fold of them is left out of the fit in
// turn (`toile calibrate`'s cross-validation): the lens models it chose; how the poses it did not
// see are measured by the camera and the projector together (their corners triangulated and
// moved rigidly onto the board's: RMS; the board's size against its print: ppm); how well the
// poses determine the rig (the jackknife's standard deviations over the folds of the joint
// refinement, each fold left out in turn); and how far the corners reach across the images.
struct HeldOutCheck {
  std::string camera_model, projector_model;  // e.g. "k1 k2 p1 p2"
  int folds = 0, poses = 0, points = 0;
  double board_rms_um = 0;
  double scale_ppm = 0;  // the median over the poses
  double camera_focal_sigma_percent = 0, camera_principal_point_sigma_px = 0;
  double projector_focal_sigma_percent = 0, projector_principal_point_sigma_px = 0;
  double projector_from_camera_sigma_mm = 0, projector_from_camera_sigma_deg = 0;
  // How far the corners reach towards the image's corners: the largest distance of one from
  // the image's centre over the centre's distance to the image's corner (1: a corner).
  double camera_field_reach = 0, projector_field_reach = 0;
};

// How one chrome-sphere position of the arm calibration fitted.
struct ArmSphereFit {
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();  // in the camera frame
  int highlights = 0;                                   // lamp positions whose highlight it showed
  double rms_px = -1;                                   // of those highlights
  double silhouette_rms_px = -1;
};

// The light arm in the camera frame: the lamp for any commanded position is
// camera_from_arm * axes.LampInArm(azimuth, elevation). The azimuth offset and the lamp offset
// are not separable from camera_from_arm's turn about the arm's axis and from the radius: they
// are 0 and those carry them.
struct ArmCalibration {
  Rigid3<frame::Camera, frame::Arm> camera_from_arm;
  ArmAxes axes;
  double sphere_radius_mm = 0;
  double rms_px = -1;  // of every highlight used
  int lamp_positions = 0;
  int highlights_rejected = 0;  // as outliers of the fit
  std::vector<ArmSphereFit> spheres;

  Point3<frame::Camera> LampPosition(double commanded_azimuth_deg,
                                     double commanded_elevation_deg) const {
    return camera_from_arm * axes.LampInArm(commanded_azimuth_deg, commanded_elevation_deg);
  }
};

// The camera's response and the lamp's output, so that reflectance comes out in absolute units.
// A pixel's linear signal is (full - dark) * ((dn - dark) / (full - dark))^gamma DN; per
// microsecond of exposure it is lamp_scale[colour] * f_r * cos(theta) / d^2 * cos^m(alpha) for a
// surface of BRDF f_r (1/sr) lit at incidence theta from d metres, alpha the angle off the lamp's
// axis (towards the arm's pivot), at the lamp setting `lamp_intensity`; at another setting,
// times (setting / lamp_intensity)^setting_exponent.
struct RadiometricCalibration {
  double dark_level_dn = 0;
  double full_scale_dn = 0;
  double gamma = 1;
  double response_rms_percent = -1;    // of the exposure series against the response
  std::array<double, 3> lamp_scale{};  // R, G, B (a mono camera: three times the same)
  double emission_exponent = 0;        // m; 0 when the plan could not tell it (fitted = false)
  bool emission_exponent_fitted = false;
  double lamp_intensity = 0;
  double setting_exponent = 1;  // 1: the lamp's output proportional to its setting
  bool setting_exponent_fitted = false;
  double target_albedo = 0;
  double rms_percent = -1;  // of the lamp model over the target and the plan
  int samples = 0;

  // Raw value -> linear DN (dark removed).
  double Linear(double dn) const;
  // lamp_scale for a colour at a lamp setting.
  double LampScale(int colour, double setting) const {
    return lamp_scale[size_t(colour)] * std::pow(setting / lamp_intensity, setting_exponent);
  }
};

// RadiometricCalibration::Linear tabulated, for the loops that linearise every sample of every
// photograph: 4096 knots over [dark, full scale], linear between them. From the 64th knot on it
// is within 3.1e-5 gamma |gamma - 1| of the value (1e-7 at a measured 1.003, 2e-4 at 3); below
// it, within 4e-6 of the range for gamma > 1 and exact for gamma < 1 (where n^gamma's slope is
// unbounded at 0); exact above full scale, and everywhere when gamma is 1.
class LinearResponse {
 public:
  static constexpr int kKnots = 4096, kExactKnots = 64;
  explicit LinearResponse(const RadiometricCalibration& radiometry);
  double operator()(double dn) const {
    const double knot = (dn - radiometry_.dark_level_dn) * knots_per_dn_;
    if (exact_ || !(knot >= first_knot_) || !(knot < kKnots)) return radiometry_.Linear(dn);
    const int i = int(knot);
    return table_[size_t(i)] + (knot - i) * (table_[size_t(i) + 1] - table_[size_t(i)]);
  }

 private:
  RadiometricCalibration radiometry_;
  bool exact_ = true;
  double knots_per_dn_ = 0;
  double first_knot_ = 0;      // below it, Linear itself
  std::vector<double> table_;  // Linear at knot i, i = 0 .. kKnots
};

struct RigCalibration {
  int format_version = kCalibrationFormatVersion;
  std::string source;  // what produced it: "toile calibrate", "simulator truth", ...
  PinholeIntrinsics camera;
  double camera_rms_px = -1;  // reprojection RMS of the fit; -1 when not fitted (e.g. truth)
  std::optional<PinholeIntrinsics> projector;
  std::optional<Rigid3<frame::Projector, frame::Camera>> projector_from_camera;
  double projector_rms_px = -1;
  // The projector's pixel ripple: a pixelated phase pattern, shifted a whole pixel a step, is
  // decoded with a periodic error in the column's fraction f: error(f) = sum over h of
  // a_h sin(2 pi h f) + b_h cos(2 pi h f), stored [a1, b1, a2, b2, ...] in projector pixels
  // (empty: none). Triangulation takes it off the decoded columns.
  std::vector<double> projector_column_ripple_px;
  std::vector<CalibrationView> views;  // the board poses it was fitted on (empty for truth)
  std::optional<HeldOutCheck> held_out;
  std::optional<ArmCalibration> arm;
  std::optional<RadiometricCalibration> radiometry;

  // Every part present is sound, and the projector comes with its pose; errors name the key.
  Status Validate() const;
  bool has_projector() const { return projector.has_value() && projector_from_camera.has_value(); }
};

// A column ripple's error (RigCalibration::projector_column_ripple_px) at a decoded column.
double ColumnRipple(const std::vector<double>& ripple_px, double column);

Status WriteCalibration(const std::filesystem::path& path, const RigCalibration& calibration);
// A transform as the calibration file writes it (`name: {rotation_vector, translation_mm}`), for
// the other files of its family (the pose file).
void WriteTransform(cv::FileStorage& fs, const std::string& name,
                    const Eigen::Vector3d& rotation_vector, const Eigen::Vector3d& translation_mm);
// Errors name the file and the key that is missing or wrong.
Result<RigCalibration> ReadCalibration(const std::filesystem::path& path);
// A pose file of `toile localise` (format toile-pose): where the camera stood at a new viewpoint.
Result<Rigid3<frame::View, frame::Camera>> ReadViewPose(const std::filesystem::path& path);

}  // namespace toile
