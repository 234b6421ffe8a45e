// Camera and projector calibration from board captures: the camera from the board's corners
// under white light; the projector as an inverse camera from the same corners in projector
// pixels (a robust local homography of the decoded structured light around each corner); then
// one joint Ceres refinement of both intrinsics, both distortions, projector_from_camera and
// the board poses.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "toile/calibration/board.h"
#include "toile/core/calibration.h"
#include "toile/core/recording.h"
#include "toile/core/validate.h"
#include "toile/processing/structured_light/decode.h"

namespace toile::calibration {

// Which distortion terms a fit may use (the others stay 0). Decentring
// (tangential) terms trade off against the principal point in a narrow field of view, and few
// lenses need them; turn them on for a lens that does.
struct DistortionModel {
  int radial_terms = 2;  // k1, k2, k3: how many are fitted (0 to 3)
  bool tangential = false;
  template <typename V>
  void Fields(V& v) {
    v("radial_terms", radial_terms);
    v("tangential", tangential);
  }
  Status Validate() const { return Check().InRange("radial_terms", radial_terms, 0, 3).Done(); }
};

// The lens models chosen by the data (docs/calibration.md): the board poses are split into
// `folds`; each fold is left out in turn, each device fitted alone on the others and the fold's
// poses reprojected. Each Brown-Conrady model (k1; k1 k2; k1 k2 k3; each with or without p1 p2)
// is scored by that held-out reprojection, each device on its own; the simplest within
// `min_gain` (a fraction) of the best is kept, and the terms it leaves out are fixed at 0 (the
// log says so). The same folds give the calibration's held-out figures (RigCalibration::
// held_out), and a warning where the poses leave a quantity more uncertain than a warn_ limit.
struct LensModelSelection {
  bool select = true;  // false: camera_distortion and projector_distortion as given
  int folds = 4;
  double min_gain = 0.03;
  double warn_principal_point_px = 0.3;
  double warn_focal_percent = 0.01;
  double warn_projector_from_camera_mm = 0.05;
  double warn_field_reach = 0.8;  // HeldOutCheck::camera_field_reach
  template <typename V>
  void Fields(V& v) {
    v("select", select);
    v("folds", folds);
    v("min_gain", min_gain);
    v("warn_principal_point_px", warn_principal_point_px);
    v("warn_focal_percent", warn_focal_percent);
    v("warn_projector_from_camera_mm", warn_projector_from_camera_mm);
    v("warn_field_reach", warn_field_reach);
  }
  Status Validate() const {
    return Check()
        .InRange("folds", folds, 2, 24)
        .InRange("min_gain", min_gain, 0.0, 1.0)
        .Positive("warn_principal_point_px", warn_principal_point_px)
        .Positive("warn_focal_percent", warn_focal_percent)
        .Positive("warn_projector_from_camera_mm", warn_projector_from_camera_mm)
        .InRange("warn_field_reach", warn_field_reach, 0.0, 1.0)
        .Done();
  }
};

struct CalibrationOptions {
  DetectionOptions detection;
  // The models when lens_models.select is false (with it, where the selection starts).
  DistortionModel camera_distortion;
  DistortionModel projector_distortion;
  LensModelSelection lens_models;
  int min_views = 4;  // fewer usable board poses: an error
  double min_tilt_spread_deg =
      10;  // the board's planes must differ by this much between some poses
  double max_view_rms_px =
      0.5;  // a view that fits worse (and worse than 3 x the median) is rejected
  int homography_window_px = 12;   // half-size of the window of decoded pixels around a corner
  int min_homography_points = 40;  // fewer valid decoded pixels there: the corner is dropped
  double max_homography_residual_px = 0.3;  // projector pixels: decoded points beyond are outliers
  int dense_points_per_view =
      8000;  // decoded board pixels in the joint refinement (0: the corners alone)
  // Harmonics of the projector's column ripple fitted on those pixels (0: none; docs).
  int column_ripple_harmonics = 3;

  template <typename V>
  void Fields(V& v) {
    v("detection", detection);
    v("camera_distortion", camera_distortion);
    v("projector_distortion", projector_distortion);
    v("lens_models", lens_models);
    v("min_views", min_views);
    v("min_tilt_spread_deg", min_tilt_spread_deg);
    v("max_view_rms_px", max_view_rms_px);
    v("homography_window_px", homography_window_px);
    v("min_homography_points", min_homography_points);
    v("max_homography_residual_px", max_homography_residual_px);
    v("dense_points_per_view", dense_points_per_view);
    v("column_ripple_harmonics", column_ripple_harmonics);
  }
  Status Validate() const;
};

// One board pose of a calibration capture.
struct BoardView {
  int pose = 0;
  AnyImage white;                                           // the board under the projector's white
  std::optional<processing::ProjectorCoordinates> decoded;  // the structured light, when captured
};

struct CalibrationCapture {
  BoardSpec board;
  int camera_width = 0, camera_height = 0;
  int projector_width = 0, projector_height = 0;  // from the pattern descriptor
  std::vector<BoardView> views;
};

// The calibration stream of a recording: the board it describes, per pose the white frame (of
// the longest exposure that does not saturate) and, with `decode`, the decoded structured light.
// Errors name the recording and what is missing.
// `progress(done, total)` is called per board pose.
Result<CalibrationCapture> ReadCalibrationCapture(
    const Recording& recording, bool decode, const processing::DecodeOptions& decode_options = {},
    const std::function<void(int, int)>& progress = {});

// The corners of one view in projector pixels: for each camera corner, the homography from
// camera to projector pixels fitted (robustly) to the valid decoded pixels of a window around
// it, evaluated at the corner. Corners without enough valid decoded pixels are dropped.
BoardObservation ProjectorCorners(const BoardObservation& camera,
                                  const processing::ProjectorCoordinates& decoded,
                                  const CalibrationOptions& options);

struct CalibrationResult {
  RigCalibration calibration;  // with its per-view residuals
  std::vector<std::optional<Rigid3<frame::Camera, frame::Board>>>
      camera_from_board;  // per view; nullopt: rejected
  std::vector<std::optional<BoardObservation>>
      camera_corners;  // per view; nullopt: board not found
};

// The camera alone, from the white frames.
Result<CalibrationResult> CalibrateCamera(const CalibrationCapture& capture,
                                          const CalibrationOptions& options);
// The camera and the projector, jointly; needs the decoded structured light of every view.
Result<CalibrationResult> CalibrateCameraAndProjector(const CalibrationCapture& capture,
                                                      const CalibrationOptions& options);

// Per board pose, `corners_poseKK.png`: the white frame with the corners found (green) and
// where the calibration puts them (red), or why the pose was rejected.
Status WriteCalibrationFigures(const std::filesystem::path& directory,
                               const CalibrationCapture& capture, const CalibrationResult& result);

}  // namespace toile::calibration
