// The simulated rig: where the painting, camera, projector, light arm and calibration targets
// are, and how the lamp and the sensor behave. Read from etc/sim-rig.yaml (docs/simulation.md).
// Every pose is given in the rig frame (z up from the table, mm).
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "toile/acquisition/plans.h"
#include "toile/core/arm_model.h"
#include "toile/core/board.h"
#include "toile/core/camera_model.h"
#include "toile/core/config.h"
#include "toile/core/geometry.h"
#include "toile/drivers/arm_motion.h"
#include "toile/drivers/light_arm.h"
#include "toile/sim/painting.h"

namespace toile::sim {

// A device pose by look-at: the device's z axis points from `position_mm` to `look_at_mm`, its
// y axis points down the image, away from `up`.
struct LookAtPose {
  std::array<double, 3> position_mm{0, 0, 500};
  std::array<double, 3> look_at_mm{0, 0, 0};
  std::array<double, 3> up{0, 1, 0};
  double roll_deg = 0;  // about the viewing axis, after look-at

  template <typename V>
  void Fields(V& v) {
    v("position_mm", position_mm);
    v("look_at_mm", look_at_mm);
    v("up", up);
    v("roll_deg", roll_deg);
  }
  Status Validate() const;
  template <typename F>
  Rigid3<frame::Rig, F> RigFrom() const;
};

struct IntrinsicsOptions {
  int width = 1280;
  int height = 1024;
  double fx = 4450, fy = 4450;
  std::optional<double> cx, cy;                     // default: the image centre
  std::array<double, 5> distortion{0, 0, 0, 0, 0};  // k1, k2, p1, p2, k3

  template <typename V>
  void Fields(V& v) {
    v("width", width);
    v("height", height);
    v("fx", fx);
    v("fy", fy);
    v("cx", cx);
    v("cy", cy);
    v("distortion", distortion);
  }
  Status Validate() const;
  PinholeIntrinsics ToIntrinsics() const;
};

// The sensor: photons to electrons to digital numbers.
struct SensorOptions {
  int bit_depth = 12;                       // 8, 10, 12, 14 or 16
  double full_well_e = 20000;               // electrons at saturation
  double read_noise_e = 3;                  // RMS electrons
  double dark_level_dn = 64;                // black offset in DN
  double electrons_per_radiance_us = 0.08;  // sensitivity: e- per (W m^-2 sr^-1) per microsecond
  double gamma = 1.0;  // 1: raw linear; 2.2: a UVC-like camera's encoded output
  bool noise = true;
  bool color = true;  // RGB frames (a colour camera) or mono
  // A colour camera's one chip behind an RGGB filter: one colour sampled per pixel, as a
  // one-channel mosaic (which the camera's driver debayers), rather than three per pixel.
  bool mosaic = false;

  template <typename V>
  void Fields(V& v) {
    v("bit_depth", bit_depth);
    v("full_well_e", full_well_e);
    v("read_noise_e", read_noise_e);
    v("dark_level_dn", dark_level_dn);
    v("electrons_per_radiance_us", electrons_per_radiance_us);
    v("gamma", gamma);
    v("noise", noise);
    v("color", color);
    v("mosaic", mosaic);
  }
  Status Validate() const;
  double max_dn() const { return double((1 << bit_depth) - 1); }
  // The same sensor read out at another depth: the dark level keeps its place in the range.
  SensorOptions AtDepth(int bits) const;
  // Electrons per DN at 0 dB gain: full well maps to the top of the range above the dark level.
  double electrons_per_dn() const { return full_well_e / (max_dn() - dark_level_dn); }
};

struct SimCameraOptions {
  IntrinsicsOptions intrinsics;
  LookAtPose pose{{0, 0, 470}, {0, 0, 0}, {0, 1, 0}, 0};
  SensorOptions sensor;
  int samples_per_pixel = 4;     // stratified: 1, 4, 9, 16 ...
  double frame_interval_ms = 0;  // minimum time between frames (0: as fast as rendering)

  template <typename V>
  void Fields(V& v) {
    v("intrinsics", intrinsics);
    v("pose", pose);
    v("sensor", sensor);
    v("samples_per_pixel", samples_per_pixel);
    v("frame_interval_ms", frame_interval_ms);
  }
  Status Validate() const;
};

struct SimProjectorOptions {
  IntrinsicsOptions intrinsics{1280, 800, 2600, 2600, std::nullopt, std::nullopt, {0, 0, 0, 0, 0}};
  LookAtPose pose{{160, 0, 430}, {0, 0, 0}, {0, 1, 0}, 0};
  double intensity_w_sr = 5;   // radiant intensity of a full-white pixel, on axis
  double black_level = 0.002;  // light leaking through black pixels, as a fraction of white
  double gamma = 1.0;          // pattern value -> emitted light
  double blur_px = 0.3;        // defocus, Gaussian sigma in projector pixels (0: sharp)

  template <typename V>
  void Fields(V& v) {
    v("intrinsics", intrinsics);
    v("pose", pose);
    v("intensity_w_sr", intensity_w_sr);
    v("black_level", black_level);
    v("gamma", gamma);
    v("blur_px", blur_px);
  }
  Status Validate() const;
};

// The light arm: a lamp on a radius about a pivot; commanded azimuth/elevation move it over the
// hemisphere. The model the calibration recovers: rig_from_arm, radius, offsets, scale, lamp
// offset.
struct SimArmOptions {
  std::array<double, 3> pivot_mm{0, 0, 0};        // rig_from_arm translation
  std::array<double, 3> pivot_rotation{0, 0, 0};  // rig_from_arm rotation vector (rad)
  double radius_mm = 400;
  double azimuth_offset_deg = 0;  // true = scale * commanded + offset
  double elevation_offset_deg = 0;
  double azimuth_scale = 1;
  double elevation_scale = 1;
  double lamp_offset_mm = 0;        // lamp beyond the radius, along the arm
  double lamp_intensity_w_sr = 10;  // at intensity 1
  double lamp_radius_mm = 4;        // emitter size (seen in the chrome sphere)
  double speed_deg_s = 90;
  double acceleration_deg_s2 = 360;
  double settle_ms = 150;
  drivers::ArmLimits limits{-180, 180, 5, 90};

  template <typename V>
  void Fields(V& v) {
    v("pivot_mm", pivot_mm);
    v("pivot_rotation", pivot_rotation);
    v("radius_mm", radius_mm);
    v("azimuth_offset_deg", azimuth_offset_deg);
    v("elevation_offset_deg", elevation_offset_deg);
    v("azimuth_scale", azimuth_scale);
    v("elevation_scale", elevation_scale);
    v("lamp_offset_mm", lamp_offset_mm);
    v("lamp_intensity_w_sr", lamp_intensity_w_sr);
    v("lamp_radius_mm", lamp_radius_mm);
    v("speed_deg_s", speed_deg_s);
    v("acceleration_deg_s2", acceleration_deg_s2);
    v("settle_ms", settle_ms);
    v("limits", limits);
  }
  drivers::ArmMotionProfile Motion() const { return {speed_deg_s, acceleration_deg_s2, settle_ms}; }
  Status Validate() const;
  Rigid3<frame::Rig, frame::Arm> RigFromArm() const;
  ArmAxes Axes() const;
  // The lamp's position for a commanded arm position.
  Point3<frame::Rig> LampPosition(const drivers::ArmPosition& commanded) const;
};

// Where the painting hangs in the rig.
struct SimPaintingPlacement {
  std::array<double, 2> offset_mm{0, 0};  // canvas centre in the rig's xy plane
  double tilt_deg = 0;                    // rotation about the rig's x axis
  double tilt_axis_deg = 0;               // direction of that axis in the xy plane
  double rotation_deg = 0;                // about the rig's z axis

  template <typename V>
  void Fields(V& v) {
    v("offset_mm", offset_mm);
    v("tilt_deg", tilt_deg);
    v("tilt_axis_deg", tilt_axis_deg);
    v("rotation_deg", rotation_deg);
  }
  Status Validate() const;
};

// The board as printed (its keys: type, squares, sizes, dictionary) and its inks.
struct BoardOptions : BoardSpec {
  double black_albedo = 0.04;
  double white_albedo = 0.85;

  template <typename V>
  void Fields(V& v) {
    BoardSpec::Fields(v);
    v("black_albedo", black_albedo);
    v("white_albedo", white_albedo);
  }
  Status Validate() const;
  // What is printed, as a calibration stream describes its board (docs/calibration.md).
  nlohmann::json Describe() const { return ToJson(static_cast<const BoardSpec&>(*this)); }
};

// A rigid pose given as a rotation vector (rad) and a translation (mm): rig_from_target.
struct RigidPoseOptions {
  std::array<double, 3> rotation{0, 0, 0};
  std::array<double, 3> translation_mm{0, 0, 0};

  template <typename V>
  void Fields(V& v) {
    v("rotation", rotation);
    v("translation_mm", translation_mm);
  }
  Status Validate() const { return Ok(); }
  template <typename F>
  Rigid3<frame::Rig, F> RigFrom() const {
    return Rigid3<frame::Rig, F>::FromRodrigues(
        {rotation[0], rotation[1], rotation[2]},
        {translation_mm[0], translation_mm[1], translation_mm[2]});
  }
};

// Where the ball bar lies: its middle and the direction from its first sphere to its second.
struct BallBarPoseOptions {
  std::array<double, 3> centre_mm{0, 0, 25};
  std::array<double, 3> direction{1, 0, 0};

  template <typename V>
  void Fields(V& v) {
    v("centre_mm", centre_mm);
    v("direction", direction);
  }
  Status Validate() const;
};

struct TargetsOptions {
  BoardOptions board;
  std::vector<RigidPoseOptions> board_poses;  // the poses of the calibration plan
  std::array<double, 3> sphere_center_mm{0, 0, 15};
  // Where the arm calibration puts the sphere; empty: sphere_center_mm and two positions beside
  // it (2 radii along x and 1.2 along -y, and the opposite).
  std::vector<std::array<double, 3>> sphere_positions_mm;
  double sphere_radius_mm = 12.5;
  std::array<double, 3> white_target_center_mm{0, 0, 2};
  double white_target_size_mm = 80;
  double white_target_albedo = 0.99;
  // The verification's artefacts (matte, of `artefact_albedo`) as made, and where the verify
  // plan puts them; empty lists: the default positions (SimRigOptions::ProbeSpheres ...).
  VerifyArtefacts artefacts;
  double artefact_albedo = 0.7;
  std::vector<std::array<double, 3>> probe_sphere_positions_mm;
  std::vector<BallBarPoseOptions> ball_bar_poses;
  std::vector<RigidPoseOptions> flat_poses;  // rig_from_flat: the flat's face is its z = 0

  template <typename V>
  void Fields(V& v) {
    v("board", board);
    v("board_poses", board_poses);
    v("sphere_center_mm", sphere_center_mm);
    v("sphere_positions_mm", sphere_positions_mm);
    v("sphere_radius_mm", sphere_radius_mm);
    v("white_target_center_mm", white_target_center_mm);
    v("white_target_size_mm", white_target_size_mm);
    v("white_target_albedo", white_target_albedo);
    v("artefacts", artefacts);
    v("artefact_albedo", artefact_albedo);
    v("probe_sphere_positions_mm", probe_sphere_positions_mm);
    v("ball_bar_poses", ball_bar_poses);
    v("flat_poses", flat_poses);
  }
  Status Validate() const;
};

struct SimRigOptions {
  uint64_t noise_seed = 1;
  double ambient_irradiance = 0.05;  // stray light on every surface, W/m^2
  PaintingOptions painting;
  SimPaintingPlacement placement;
  SimCameraOptions camera;
  SimProjectorOptions projector;
  SimArmOptions arm;
  TargetsOptions targets;
  acquisition::ScanOptions scan;                       // the standard captures of `toile sim scan`
  acquisition::ArmScanOptions arm_scan;                // `toile sim scan --plan arm`
  acquisition::RadiometryScanOptions radiometry_scan;  // `toile sim scan --plan radiometry`
  acquisition::CalibrationScanOptions calibration_scan;  // `toile sim scan --plan calibration`

  template <typename V>
  void Fields(V& v) {
    v("noise_seed", noise_seed);
    v("ambient_irradiance", ambient_irradiance);
    v("painting", painting);
    v("placement", placement);
    v("camera", camera);
    v("projector", projector);
    v("arm", arm);
    v("targets", targets);
    v("scan", scan);
    v("calibration_scan", calibration_scan);
    v("arm_scan", arm_scan);
    v("radiometry_scan", radiometry_scan);
  }
  Status Validate() const;
  Rigid3<frame::Rig, frame::Canvas> RigFromCanvas(const Painting& painting) const;
  // rig_from_board of each pose of the calibration plan: targets.board_poses, or where that is
  // empty a default plan of 12 poses 45-65 mm above the canvas, over its centre and towards the
  // corners of the camera's field (partly out of it: distortion lives there), tilted up to 40
  // degrees about both axes and turned in the plane, the board's face towards the camera.
  std::vector<Rigid3<frame::Rig, frame::Board>> BoardPoses() const;
  // The sphere's centres for the arm calibration (targets.sphere_positions_mm or the default).
  std::vector<Eigen::Vector3d> SpherePositions() const;
  // The verify plan's positions (targets.probe_sphere_positions_mm, ball_bar_poses and
  // flat_poses, or the defaults): VDI/VDE 2634-2 spreads them over the measuring volume, a box
  // of 100 x 80 x 40 mm above the canvas's centre. The probing sphere at its centre and towards
  // four corners at other heights; the ball bar along the box's four space diagonals, along x
  // and y and along the diagonal of its middle plane; the flat level low and high and tilted
  // 20 degrees four ways.
  std::vector<Eigen::Vector3d> ProbeSpheres() const;
  std::vector<std::array<Eigen::Vector3d, 2>> BallBars() const;  // the two sphere centres
  std::vector<Rigid3<frame::Rig, frame::Flat>> Flats() const;
  // The verify plan that visits those positions with this rig's artefacts, captured as the
  // calibration scan is (its settings and exposures).
  acquisition::VerifyPlanOptions VerifyPlan() const;
};

Result<SimRigOptions> LoadSimRig(const std::filesystem::path& path);

}  // namespace toile::sim
