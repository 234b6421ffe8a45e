// The plans' options (toiled's scan: and plans: sections, a simulated rig's scan sections) and
// their captures, each run directly on devices and written as a recording. Steps already in the
// recording are skipped, so an interrupted scan continues where it stopped.
//
// The standard plan: a geometry scan (every structured-light pattern at every exposure of the
// bracket, lamp off) and a reflectance scan (every lamp position of the hemisphere plan at every
// exposure, projector dark).
#pragma once

#include <array>
#include <functional>
#include <nlohmann/json.hpp>
#include <stop_token>
#include <string>
#include <vector>

#include "toile/acquisition/steps.h"
#include "toile/core/artefacts.h"
#include "toile/core/board.h"
#include "toile/core/recording.h"

namespace toile::acquisition {

struct HemisphereRing {
  double elevation_deg = 45;
  int count = 8;
  double azimuth_offset_deg = 0;

  template <typename V>
  void Fields(V& v) {
    v("elevation_deg", elevation_deg);
    v("count", count);
    v("azimuth_offset_deg", azimuth_offset_deg);
  }
  Status Validate() const;
};

struct ScanOptions : CaptureSettingsOptions {
  bool geometry = true;
  bool reflectance = true;
  std::vector<double> geometry_exposures_us{6000, 36000};
  std::vector<double> reflectance_exposures_us{3000, 20000};
  // 64 lamp positions from 10 to 80 degrees of elevation.
  std::vector<HemisphereRing> rings{{10, 12, 0}, {22, 12, 15}, {35, 12, 0}, {48, 10, 18},
                                    {60, 8, 0},  {72, 6, 30},  {80, 4, 45}};
  double lamp_intensity = 1.0;
  int phase_steps = 8;  // the structured-light sequence (see processing/structured_light)
  int phase_period_px = 8;

  template <typename V>
  void Fields(V& v) {
    v("geometry", geometry);
    v("reflectance", reflectance);
    v("geometry_exposures_us", geometry_exposures_us);
    v("reflectance_exposures_us", reflectance_exposures_us);
    v("rings", rings);
    v("lamp_intensity", lamp_intensity);
    v("phase_steps", phase_steps);
    v("phase_period_px", phase_period_px);
    CaptureSettingsOptions::Fields(v);
  }
  Status Validate() const;
  std::vector<drivers::ArmPosition> LampPositions() const;
  int FrameCount(int patterns) const;
};

// Runs the scan into `writer`. `patterns` is the structured-light sequence and `pattern_descriptor`
// its description (stored with the geometry stream).
Status RunScan(const ScanOptions& options, ScanDevices devices,
               const drivers::PatternSequence& patterns, const nlohmann::json& pattern_descriptor,
               RecordingWriter& writer,
               const std::function<void(const ScanProgress&)>& progress = {},
               std::stop_token stop = {});

// The calibration capture: for each board pose, the board under every structured-light
// pattern (the white one among them) at each exposure, lamp off. Stream "calibration", steps
// "calibration/bKK/pNNN/eE", events with pose_index, pattern_index and exposure_index; the
// stream's configuration holds the patterns, the exposures, the board (`board`, as the
// calibration reads it) and the number of poses. `place_board(k)` puts the board in pose k and
// returns once it is still (the operator on a real rig, the simulated world here); a pose whose
// steps are all recorded is skipped, so an interrupted scan resumes.
struct CalibrationScanOptions : CaptureSettingsOptions {
  std::vector<double> exposures_us{20000};

  template <typename V>
  void Fields(V& v) {
    v("exposures_us", exposures_us);
    CaptureSettingsOptions::Fields(v);
  }
  Status Validate() const;
};

Status RunCalibrationScan(const CalibrationScanOptions& options, ScanDevices devices,
                          const drivers::PatternSequence& patterns,
                          const nlohmann::json& pattern_descriptor, const nlohmann::json& board,
                          int poses, const std::function<Status(int)>& place_board,
                          RecordingWriter& writer,
                          const std::function<void(const ScanProgress&)>& progress = {},
                          std::stop_token stop = {});

// The light arm's calibration capture, for each chrome-sphere position: silhouette frames (the
// sphere under the projector's white with the lamp off, then under the lamp at each of
// silhouette_lamp_positions with the projector dark: lit from every side, the background next to
// the limb is bright in one of them at least), then the lamp at every position of the plan, each
// highlight at a short exposure and a low lamp power so that it does not saturate. Stream "arm",
// steps "arm/sKK/silhouetteJ" and "arm/sKK/lNNN",
// events with sphere_index, kind (silhouette or highlight), light_index and the commanded and
// reported arm position; the stream's configuration holds the sphere's radius, the number of
// sphere positions and the plan. `place_sphere(k)` puts the sphere in position k.
struct ArmScanOptions : CaptureSettingsOptions {
  double silhouette_exposure_us = 20000;       // under the projector's white
  double silhouette_lamp_exposure_us = 24000;  // under the lamp at silhouette_lamp_intensity
  std::vector<drivers::ArmPosition> silhouette_lamp_positions{
      {0, 35}, {90, 35}, {180, 35}, {-90, 35}};
  double silhouette_lamp_intensity = 0.25;
  double highlight_exposure_us = 10;       // the camera's shortest
  double highlight_lamp_intensity = 0.08;  // the highlight saturates neither pixel nor camera

  template <typename V>
  void Fields(V& v) {
    v("silhouette_exposure_us", silhouette_exposure_us);
    v("silhouette_lamp_exposure_us", silhouette_lamp_exposure_us);
    v("silhouette_lamp_positions", silhouette_lamp_positions);
    v("highlight_exposure_us", highlight_exposure_us);
    v("silhouette_lamp_intensity", silhouette_lamp_intensity);
    v("highlight_lamp_intensity", highlight_lamp_intensity);
    CaptureSettingsOptions::Fields(v);
  }
  Status Validate() const;
  int FrameCount(int sphere_positions, int lamp_positions) const {
    return sphere_positions * (lamp_positions + 1 + int(silhouette_lamp_positions.size()));
  }
};

Status RunArmScan(const ArmScanOptions& options, ScanDevices devices,
                  const std::vector<drivers::ArmPosition>& positions, double sphere_radius_mm,
                  int sphere_positions, const std::function<Status(int)>& place_sphere,
                  RecordingWriter& writer,
                  const std::function<void(const ScanProgress&)>& progress = {},
                  std::stop_token stop = {});

// The radiometric calibration's capture, on the white target with the painting taken down: a
// dark frame (lamp off, projector dark, shortest exposure), an ambient frame (the same at the lamp
// frames' exposure: the room's stray light), the structured-light codes (the target's plane), an
// exposure series under the lamp at the zenith (the camera's response), the lamp at each of
// `settings` there (its output against its setting), then the lamp at every position of the plan
// at one exposure (its intensity and falloff). Stream "radiometry", steps "radiometry/dark",
// "radiometry/ambient", "radiometry/pNNN/e0", "radiometry/sJ", "radiometry/iJ" and
// "radiometry/lNNN"; events with kind (dark, ambient, pattern, series, setting, lamp), the arm's
// position and the lamp's setting; the stream's
// configuration holds the patterns, the target's albedo and the plan.
struct RadiometryScanOptions : CaptureSettingsOptions {
  double pattern_exposure_us = 20000;
  std::vector<double> series_exposures_us{1000, 2000, 4000, 8000, 16000, 32000};
  double lamp_exposure_us = 12000;
  double lamp_intensity = 0.25;
  // Lamp settings under the zenith lamp (each at lamp_exposure_us * lamp_intensity / setting):
  // the lamp's output against its setting.
  std::vector<double> settings{0.25, 0.5, 1.0};

  template <typename V>
  void Fields(V& v) {
    v("pattern_exposure_us", pattern_exposure_us);
    v("series_exposures_us", series_exposures_us);
    v("lamp_exposure_us", lamp_exposure_us);
    v("lamp_intensity", lamp_intensity);
    v("settings", settings);
    CaptureSettingsOptions::Fields(v);
  }
  Status Validate() const;
  int FrameCount(int patterns, int lamp_positions) const {
    return 2 + patterns + int(series_exposures_us.size() + settings.size()) + lamp_positions;
  }
};

Status RunRadiometryScan(const RadiometryScanOptions& options, ScanDevices devices,
                         const drivers::PatternSequence& patterns,
                         const nlohmann::json& pattern_descriptor,
                         const std::vector<drivers::ArmPosition>& positions, double target_albedo,
                         const std::function<Status()>& place_target, RecordingWriter& writer,
                         const std::function<void(const ScanProgress&)>& progress = {},
                         std::stop_token stop = {});

// The calibration plans as toiled runs them (plans: of its configuration; docs/daemon.md): the
// capture options above, with the targets and how many times the operator places them. The lamp
// positions of the arm and radiometry plans are the scan's hemisphere plan (scan.rings).
struct CalibrationPlanOptions : CalibrationScanOptions {
  int poses = 12;   // board poses the operator is asked for
  BoardSpec board;  // the printed board

  template <typename V>
  void Fields(V& v) {
    v("poses", poses);
    v("board", board);
    CalibrationScanOptions::Fields(v);
  }
  Status Validate() const;
};

struct ArmPlanOptions : ArmScanOptions {
  int sphere_positions = 3;  // where the operator puts the chrome sphere, one after the other
  double sphere_radius_mm = 12.5;
  // Every lamp_stride-th position of the scan's plan is calibrated: the arm's model carries the
  // others.
  int lamp_stride = 1;

  template <typename V>
  void Fields(V& v) {
    v("sphere_positions", sphere_positions);
    v("sphere_radius_mm", sphere_radius_mm);
    v("lamp_stride", lamp_stride);
    ArmScanOptions::Fields(v);
  }
  Status Validate() const;
};

struct RadiometryPlanOptions : RadiometryScanOptions {
  double white_target_albedo = 0.99;  // the white target's certified reflectance
  int lamp_stride = 1;                // every lamp_stride-th position of the scan's plan

  template <typename V>
  void Fields(V& v) {
    v("white_target_albedo", white_target_albedo);
    v("lamp_stride", lamp_stride);
    RadiometryScanOptions::Fields(v);
  }
  Status Validate() const;
};

// The verification: each artefact in each of its positions under every structured-light pattern
// at each exposure, lamp off. Stream "verify", steps "verify/<artefact>KK/pNNN/eE" (artefact
// sphere, ballbar or flat), events with artefact, position_index, pattern_index and
// exposure_index; the stream's configuration holds the patterns, the exposures, the artefacts,
// the tolerances and the positions of each. `quick`: the ball bar in its first position only,
// the check before a session.
struct VerifyPlanOptions : CaptureSettingsOptions {
  std::vector<double> exposures_us{20000};
  int sphere_positions = 5;    // VDI/VDE 2634-2: the probing sphere in several positions
  int ball_bar_positions = 7;  // at least 7: the space diagonals and the faces'
  int flat_positions = 6;      // at least 6
  bool quick = false;
  VerifyArtefacts artefacts;
  VerifyTolerances tolerances;

  template <typename V>
  void Fields(V& v) {
    v("exposures_us", exposures_us);
    v("sphere_positions", sphere_positions);
    v("ball_bar_positions", ball_bar_positions);
    v("flat_positions", flat_positions);
    v("quick", quick);
    v("artefacts", artefacts);
    v("tolerances", tolerances);
    CaptureSettingsOptions::Fields(v);
  }
  Status Validate() const;
  // How many positions of each artefact the plan visits (quick: one of the ball bar).
  int Positions(std::string_view artefact) const;
  int FrameCount(int patterns) const;
};

struct PlanOptions {
  CalibrationPlanOptions calibration;
  ArmPlanOptions arm;
  RadiometryPlanOptions radiometry;
  VerifyPlanOptions verify;

  template <typename V>
  void Fields(V& v) {
    v("calibration", calibration);
    v("arm", arm);
    v("radiometry", radiometry);
    v("verify", verify);
  }
  Status Validate() const;
};

// Every `stride`-th of `positions`.
std::vector<drivers::ArmPosition> EveryNth(const std::vector<drivers::ArmPosition>& positions,
                                           int stride);

}  // namespace toile::acquisition
