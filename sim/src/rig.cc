#include "toile/sim/rig.h"

#include <cmath>
#include <numbers>

#include "toile/core/validate.h"

namespace toile::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Vector3d Vec(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

void CheckFinite(Check& check, std::string_view key, const std::array<double, 3>& a) {
  for (double v : a) check.Finite(key, v);
}

}  // namespace

Status LookAtPose::Validate() const {
  Check check;
  CheckFinite(check, "position_mm", position_mm);
  CheckFinite(check, "look_at_mm", look_at_mm);
  const Eigen::Vector3d z = Vec(look_at_mm) - Vec(position_mm);
  check.That(z.norm() > 1e-6, "look_at_mm", "must differ from position_mm");
  check.That(z.norm() < 1e-6 || Vec(up).cross(z.normalized()).norm() > 1e-3, "up",
             "must not be parallel to the viewing direction");
  return check.Finite("roll_deg", roll_deg).Done();
}

template <typename F>
Rigid3<frame::Rig, F> LookAtPose::RigFrom() const {
  const Eigen::Vector3d z = (Vec(look_at_mm) - Vec(position_mm)).normalized();
  const Eigen::Vector3d x = (-Vec(up)).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  r = r * Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return Rigid3<frame::Rig, F>(r, Vec(position_mm));
}
template Rigid3<frame::Rig, frame::Camera> LookAtPose::RigFrom<frame::Camera>() const;
template Rigid3<frame::Rig, frame::Projector> LookAtPose::RigFrom<frame::Projector>() const;

Status IntrinsicsOptions::Validate() const {
  Check check;
  check.InRange("width", width, 16, 16384)
      .InRange("height", height, 16, 16384)
      .Positive("fx", fx)
      .Positive("fy", fy);
  if (cx) check.Finite("cx", *cx);
  if (cy) check.Finite("cy", *cy);
  for (double d : distortion) check.Finite("distortion", d);
  return check.Done();
}

PinholeIntrinsics IntrinsicsOptions::ToIntrinsics() const {
  PinholeIntrinsics k;
  k.width = width;
  k.height = height;
  k.fx = fx;
  k.fy = fy;
  k.cx = cx.value_or((width - 1) / 2.0);
  k.cy = cy.value_or((height - 1) / 2.0);
  k.distortion = BrownConrady::FromArray(distortion);
  return k;
}

SensorOptions SensorOptions::AtDepth(int bits) const {
  SensorOptions out = *this;
  out.bit_depth = bits;
  out.dark_level_dn = std::round(dark_level_dn * out.max_dn() / max_dn());
  return out;
}

Status SensorOptions::Validate() const {
  return Check()
      .That(bit_depth == 8 || bit_depth == 10 || bit_depth == 12 || bit_depth == 14 ||
                bit_depth == 16,
            "bit_depth", fmt::format("= {}: must be 8, 10, 12, 14 or 16", bit_depth))
      .Positive("full_well_e", full_well_e)
      .NonNegative("read_noise_e", read_noise_e)
      .NonNegative("dark_level_dn", dark_level_dn)
      .That(dark_level_dn < max_dn() / 2, "dark_level_dn", "must be below half the output range")
      .Positive("electrons_per_radiance_us", electrons_per_radiance_us)
      .InRange("gamma", gamma, 0.2, 5.0)
      .That(color || !mosaic, "mosaic", "needs color: a mono sensor has no colour filter")
      .Done();
}

Status SimCameraOptions::Validate() const {
  const int root = static_cast<int>(std::lround(std::sqrt(samples_per_pixel)));
  return Check()
      .Nested("intrinsics", intrinsics.Validate())
      .Nested("pose", pose.Validate())
      .Nested("sensor", sensor.Validate())
      .InRange("samples_per_pixel", samples_per_pixel, 1, 64)
      .That(root * root == samples_per_pixel, "samples_per_pixel",
            fmt::format("= {}: must be a square (1, 4, 9, 16...) for stratified sampling",
                        samples_per_pixel))
      .NonNegative("frame_interval_ms", frame_interval_ms)
      .Done();
}

Status SimProjectorOptions::Validate() const {
  return Check()
      .Nested("intrinsics", intrinsics.Validate())
      .Nested("pose", pose.Validate())
      .Positive("intensity_w_sr", intensity_w_sr)
      .InRange("black_level", black_level, 0.0, 0.5)
      .InRange("gamma", gamma, 0.2, 5.0)
      .InRange("blur_px", blur_px, 0.0, 10.0)
      .Done();
}

Status SimArmOptions::Validate() const {
  Check check;
  CheckFinite(check, "pivot_mm", pivot_mm);
  CheckFinite(check, "pivot_rotation", pivot_rotation);
  return check.Positive("radius_mm", radius_mm)
      .InRange("azimuth_scale", azimuth_scale, 0.5, 2.0)
      .InRange("elevation_scale", elevation_scale, 0.5, 2.0)
      .Finite("azimuth_offset_deg", azimuth_offset_deg)
      .Finite("elevation_offset_deg", elevation_offset_deg)
      .Finite("lamp_offset_mm", lamp_offset_mm)
      .Positive("lamp_intensity_w_sr", lamp_intensity_w_sr)
      .Positive("lamp_radius_mm", lamp_radius_mm)
      .Positive("speed_deg_s", speed_deg_s)
      .Positive("acceleration_deg_s2", acceleration_deg_s2)
      .NonNegative("settle_ms", settle_ms)
      .Nested("limits", limits.Validate())
      .Done();
}

Rigid3<frame::Rig, frame::Arm> SimArmOptions::RigFromArm() const {
  return Rigid3<frame::Rig, frame::Arm>::FromRodrigues(Vec(pivot_rotation), Vec(pivot_mm));
}

ArmAxes SimArmOptions::Axes() const {
  return {radius_mm,     lamp_offset_mm, azimuth_offset_deg, elevation_offset_deg,
          azimuth_scale, elevation_scale};
}

Point3<frame::Rig> SimArmOptions::LampPosition(const drivers::ArmPosition& commanded) const {
  return RigFromArm() * Axes().LampInArm(commanded.azimuth_deg, commanded.elevation_deg);
}

Status SimPaintingPlacement::Validate() const {
  return Check()
      .Finite("offset_mm", offset_mm[0])
      .Finite("offset_mm", offset_mm[1])
      .InRange("tilt_deg", tilt_deg, -60.0, 60.0)
      .Finite("tilt_axis_deg", tilt_axis_deg)
      .Finite("rotation_deg", rotation_deg)
      .Done();
}

Status BoardOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(BoardSpec::Validate());
  return Check()
      .InRange("black_albedo", black_albedo, 0.0, 1.0)
      .InRange("white_albedo", white_albedo, 0.0, 1.0)
      .That(black_albedo < white_albedo, "white_albedo", "must be brighter than black_albedo")
      .Done();
}

Status BallBarPoseOptions::Validate() const {
  return Check()
      .That(Eigen::Vector3d(direction[0], direction[1], direction[2]).norm() > 1e-9, "direction",
            "must not be zero")
      .Done();
}

Status TargetsOptions::Validate() const {
  Check check;
  for (const auto& pose : ball_bar_poses) check.Nested("ball_bar_poses", pose.Validate());
  return check.Nested("board", board.Validate())
      .Nested("artefacts", artefacts.Validate())
      .InOpenRange("artefact_albedo", artefact_albedo, 0.0, 1.0 + 1e-9)
      .Positive("sphere_radius_mm", sphere_radius_mm)
      .Positive("white_target_size_mm", white_target_size_mm)
      .InRange("white_target_albedo", white_target_albedo, 0.0, 1.0)
      .Done();
}

Status SimRigOptions::Validate() const {
  return Check()
      .NonNegative("ambient_irradiance", ambient_irradiance)
      .Nested("painting", painting.Validate())
      .Nested("placement", placement.Validate())
      .Nested("camera", camera.Validate())
      .Nested("projector", projector.Validate())
      .Nested("arm", arm.Validate())
      .Nested("targets", targets.Validate())
      .Nested("scan", scan.Validate())
      .Nested("calibration_scan", calibration_scan.Validate())
      .Nested("arm_scan", arm_scan.Validate())
      .Nested("radiometry_scan", radiometry_scan.Validate())
      .Done();
}

std::vector<Eigen::Vector3d> SimRigOptions::SpherePositions() const {
  std::vector<Eigen::Vector3d> out;
  for (const auto& p : targets.sphere_positions_mm) out.emplace_back(p[0], p[1], p[2]);
  if (!out.empty()) return out;
  const Eigen::Vector3d c(targets.sphere_center_mm[0], targets.sphere_center_mm[1],
                          targets.sphere_center_mm[2]);
  const double r = targets.sphere_radius_mm;
  return {c, c + Eigen::Vector3d(2 * r, -1.2 * r, 0), c - Eigen::Vector3d(2 * r, -1.2 * r, 0)};
}

std::vector<Eigen::Vector3d> SimRigOptions::ProbeSpheres() const {
  std::vector<Eigen::Vector3d> out;
  for (const auto& p : targets.probe_sphere_positions_mm) out.emplace_back(p[0], p[1], p[2]);
  if (!out.empty()) return out;
  const Eigen::Vector3d centre(placement.offset_mm[0], placement.offset_mm[1], 0);
  for (const auto& [x, y, z] : {std::array{0.0, 0.0, 25.0},
                                {-35.0, -25.0, 15.0},
                                {35.0, -25.0, 35.0},
                                {35.0, 25.0, 15.0},
                                {-35.0, 25.0, 35.0}})
    out.emplace_back(centre + Eigen::Vector3d(x, y, z));
  return out;
}

std::vector<std::array<Eigen::Vector3d, 2>> SimRigOptions::BallBars() const {
  std::vector<BallBarPoseOptions> poses = targets.ball_bar_poses;
  if (poses.empty()) {
    const std::array<double, 3> centre{placement.offset_mm[0], placement.offset_mm[1], 25};
    for (const auto& direction : {std::array{1.0, 0.8, 0.4},
                                  {-1.0, 0.8, 0.4},
                                  {1.0, -0.8, 0.4},
                                  {-1.0, -0.8, 0.4},
                                  {1.0, 0.0, 0.0},
                                  {0.0, 1.0, 0.0},
                                  {1.0, 0.8, 0.0}})
      poses.push_back({centre, direction});
  }
  std::vector<std::array<Eigen::Vector3d, 2>> out;
  const double half = targets.artefacts.ball_bar_length_mm / 2;
  for (const auto& p : poses) {
    const Eigen::Vector3d c(p.centre_mm[0], p.centre_mm[1], p.centre_mm[2]);
    const Eigen::Vector3d d =
        Eigen::Vector3d(p.direction[0], p.direction[1], p.direction[2]).normalized();
    out.push_back({c - half * d, c + half * d});
  }
  return out;
}

std::vector<Rigid3<frame::Rig, frame::Flat>> SimRigOptions::Flats() const {
  std::vector<Rigid3<frame::Rig, frame::Flat>> out;
  for (const auto& p : targets.flat_poses) out.push_back(p.RigFrom<frame::Flat>());
  if (!out.empty()) return out;
  // tilt about x, tilt about y (degrees); height of the centre (mm)
  constexpr double kPlan[6][3] = {{0, 0, 10},   {0, 0, 40},  {20, 0, 25},
                                  {-20, 0, 25}, {0, 20, 25}, {0, -20, 25}};
  for (const auto& q : kPlan) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(q[0] * kDeg, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(q[1] * kDeg, Eigen::Vector3d::UnitY()))
                                  .toRotationMatrix();
    out.emplace_back(r, Eigen::Vector3d(placement.offset_mm[0], placement.offset_mm[1], q[2]));
  }
  return out;
}

acquisition::VerifyPlanOptions SimRigOptions::VerifyPlan() const {
  acquisition::VerifyPlanOptions plan;
  static_cast<acquisition::CaptureSettingsOptions&>(plan) = calibration_scan;
  plan.exposures_us = calibration_scan.exposures_us;
  plan.artefacts = targets.artefacts;
  plan.sphere_positions = static_cast<int>(ProbeSpheres().size());
  plan.ball_bar_positions = static_cast<int>(BallBars().size());
  plan.flat_positions = static_cast<int>(Flats().size());
  return plan;
}

std::vector<Rigid3<frame::Rig, frame::Board>> SimRigOptions::BoardPoses() const {
  std::vector<Rigid3<frame::Rig, frame::Board>> poses;
  for (const auto& p : targets.board_poses) poses.push_back(p.RigFrom<frame::Board>());
  if (!poses.empty()) return poses;
  // tilt about x, tilt about y, turn in the plane (degrees); centre x, y, z (mm, from the canvas's
  // centre)
  constexpr double kPlan[12][6] = {
      {0, 0, 0, 0, 0, 55},         {40, 0, 0, 0, 0, 60},        {-40, 0, 0, 0, 0, 60},
      {0, 40, 0, 0, 0, 60},        {0, -40, 0, 0, 0, 60},       {25, 25, 10, 22, 18, 60},
      {-25, 25, -10, -22, 18, 60}, {25, -25, -10, 22, -18, 60}, {-25, -25, 10, -22, -18, 60},
      {35, 0, 5, 25, 0, 65},       {0, 35, -5, -25, 0, 65},     {10, -10, 5, 0, -20, 45}};
  const double w = targets.board.squares_x * targets.board.square_mm,
               h = targets.board.squares_y * targets.board.square_mm;
  // The board's frame: x along its width, y along its height, z into it; its printed face
  // looks up at the camera when z points down.
  const Eigen::Matrix3d face_up =
      Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  for (const auto& q : kPlan) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(q[0] * kDeg, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(q[1] * kDeg, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(q[2] * kDeg, Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix() *
                              face_up;
    // Offsets for a 90 x 70 mm board, scaled to this one.
    const Eigen::Vector3d centre(placement.offset_mm[0] + q[3] * w / 90,
                                 placement.offset_mm[1] + q[4] * h / 70, q[5]);
    poses.emplace_back(r, centre - r * Eigen::Vector3d(w / 2, h / 2, 0));
  }
  return poses;
}

Rigid3<frame::Rig, frame::Canvas> SimRigOptions::RigFromCanvas(const Painting& p) const {
  const Eigen::Vector3d centre((p.canvas_width - 1) * 0.5 * p.pitch_mm,
                               (p.canvas_height - 1) * 0.5 * p.pitch_mm, 0);
  const Eigen::Vector3d axis(std::cos(placement.tilt_axis_deg * kDeg),
                             std::sin(placement.tilt_axis_deg * kDeg), 0);
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(placement.rotation_deg * kDeg, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(placement.tilt_deg * kDeg, axis))
          .toRotationMatrix();
  const Eigen::Vector3d offset(placement.offset_mm[0], placement.offset_mm[1], 0);
  return Rigid3<frame::Rig, frame::Canvas>(r, offset - r * centre);
}

Result<SimRigOptions> LoadSimRig(const std::filesystem::path& path) {
  return LoadConfigFile<SimRigOptions>(path);
}

}  // namespace toile::sim
