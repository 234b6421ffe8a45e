// The rig calibration file (docs/calibration.md): one YAML file readable by cv::FileStorage,
// versioned, with every parameter and the residuals it was fitted with.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "toile/core/camera_model.h"
#include "toile/core/error.h"
#include "toile/core/geometry.h"

namespace toile {

inline constexpr int kCalibrationFormatVersion = 1;

// How one board pose of the calibration fitted.
struct CalibrationView {
  int pose = 0;
  int corners = 0;            // corners found in the camera image
  int projector_corners = 0;  // of them, located in projector pixels
  double camera_rms_px = -1;  // -1: not fitted
  double projector_rms_px = -1;
  std::vector<CalibrationView> views;  // the board poses it was fitted on (empty for truth)
  std::string rejected;                // why the view was left out; empty when used
};

struct RigCalibration {
  int format_version = kCalibrationFormatVersion;
  std::string source;  // what produced it: "toile calibrate", "simulator truth", ...
  PinholeIntrinsics camera;
  double camera_rms_px = -1;  // reprojection RMS of the fit; -1 when not fitted (e.g. truth)
  std::optional<PinholeIntrinsics> projector;
  std::optional<Rigid3<frame::Projector, frame::Camera>> projector_from_camera;
  double projector_rms_px = -1;
  std::vector<CalibrationView> views;  // the board poses it was fitted on (empty for truth)

  // Every part present is sound, and the projector comes with its pose; errors name the key.
  Status Validate() const;
  bool has_projector() const { return projector.has_value() && projector_from_camera.has_value(); }
};

Status WriteCalibration(const std::filesystem::path& path, const RigCalibration& calibration);
// Errors name the file and the key that is missing or wrong.
Result<RigCalibration> ReadCalibration(const std::filesystem::path& path);

}  // namespace toile
