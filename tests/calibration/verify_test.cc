// The acceptance test after VDI/VDE 2634-2: the fits on exact synthetic maps (each figure 0, each
// bad position a clear error that names it), and the whole test on the simulated rig with the
// calibration measured from its own captures (calibration_test.cc calls CheckTheVerification).
#include "toile/calibration/verify.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <fstream>
#include <random>

#include "../core/test_dir.h"
#include "../sim/sim_test_util.h"
#include "calibration_rig.h"
#include "toile/acquisition/plan.h"
#include "toile/daemon/operator.h"

namespace toile::calibration {
namespace {

// A rig of the calibration tests' size: camera 640 x 512 at fx 2225, the projector 165 mm to its
// side looking at the middle of the measuring volume, 450 mm away, with a narrower field (+-34 mm
// across the rows there, against the camera's +-52).
RigCalibration SyntheticRig() {
  RigCalibration c;
  c.camera = {640, 512, 2225, 2225, 319.5, 255.5, {}};
  c.projector = PinholeIntrinsics{640, 400, 2600, 2600, 319.5, 199.5, {}};
  const Eigen::Vector3d centre(160, 0, 40), target(0, 0, 450);
  const Eigen::Matrix3d r =
      Eigen::Quaterniond::FromTwoVectors((target - centre).normalized(), Eigen::Vector3d::UnitZ())
          .toRotationMatrix();
  c.projector_from_camera = Rigid3<frame::Projector, frame::Camera>(r, -r * centre);
  return c;
}

struct Scene {
  std::vector<std::pair<Eigen::Vector3d, double>> spheres;  // centre, radius (camera frame, mm)
  std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> flat;  // a point, the normal
  double flat_half_mm = 40;
  double wall_depth_mm = 495;
  double noise_mm = 0;
};

// The map a perfect scanner would measure of `scene` (with noise along the ray).
processing::Map3D MapOf(const Scene& scene, const RigCalibration& rig) {
  const auto& k = rig.camera;
  processing::Map3D map;
  map.xyz = Image<float>(k.width, k.height, 3, std::nanf(""));
  map.confidence = Image<float>(k.width, k.height, 1, 0.f);
  map.valid = Image<uint8_t>(k.width, k.height, 1, uint8_t(0));
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0, 1);
  for (int y = 0; y < k.height; ++y)
    for (int x = 0; x < k.width; ++x) {
      const Eigen::Vector3d d =
          Eigen::Vector3d((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1).normalized();
      double t = scene.wall_depth_mm / d.z();
      for (const auto& [c, r] : scene.spheres) {
        const double b = d.dot(c), disc = b * b - c.squaredNorm() + r * r;
        if (disc >= 0) t = std::min(t, b - std::sqrt(disc));
      }
      if (scene.flat) {
        const auto& [p, n] = *scene.flat;
        const double s = p.dot(n) / d.dot(n);
        const Eigen::Vector3d q = s * d - p, u = n.unitOrthogonal(), v = n.cross(u);
        if (s > 0 && std::abs(q.dot(u)) < scene.flat_half_mm &&
            std::abs(q.dot(v)) < scene.flat_half_mm)
          t = std::min(t, s);
      }
      t += scene.noise_mm * noise(random);
      for (int i = 0; i < 3; ++i) map.xyz(x, y, i) = float(t * d[i]);
      map.confidence(x, y) = 100;
      map.valid(x, y) = 255;
    }
  return map;
}

VerifyArtefacts Artefacts() {
  VerifyArtefacts a;
  a.sphere_diameter_mm = a.ball_bar_sphere_diameter_mm = 20;
  a.ball_bar_length_mm = 80;
  return a;
}

TEST(Verify, ExactArtefactsMeasureNoError) {
  const RigCalibration rig = SyntheticRig();
  const VerifyTolerances tolerances;
  const VerifyOptions options;
  Scene sphere;
  sphere.spheres = {{{10, -5, 440}, 10}};
  const auto s = MeasurePosition(MapOf(sphere, rig), ArtefactKind::kSphere, 0, Artefacts(),
                                 tolerances, rig, options);
  ASSERT_EQ(s.error, "");
  std::printf("exact sphere: PF %.3f PS %+.3f µm on %d points\n", s.pf_um, s.ps_um,
              s.spheres[0].points);
  EXPECT_LT(s.pf_um, 0.5);
  EXPECT_LT(std::abs(s.ps_um), 0.5);
  EXPECT_LT((s.spheres[0].centre - Eigen::Vector3d(10, -5, 440)).norm(), 1e-3);
  Scene bar;
  const Eigen::Vector3d middle(0, 0, 445), half = 40 * Eigen::Vector3d(0.8, 0.5, 0.33).normalized();
  bar.spheres = {{middle - half, 10}, {middle + half, 10}};
  bar.noise_mm = 0.01;
  const auto b = MeasurePosition(MapOf(bar, rig), ArtefactKind::kBallBar, 2, Artefacts(),
                                 tolerances, rig, options);
  ASSERT_EQ(b.error, "");
  std::printf("ball bar, 10 µm noise: SD %+.3f µm\n", b.sd_um);
  EXPECT_LT(std::abs(b.sd_um), 2);
  Scene flat;
  flat.flat = {{Eigen::Vector3d(0, 0, 450), Eigen::Vector3d(0.3, 0, -1).normalized()}};
  flat.noise_mm = 0.002;
  const auto f = MeasurePosition(MapOf(flat, rig), ArtefactKind::kFlat, 0, Artefacts(), tolerances,
                                 rig, options);
  ASSERT_EQ(f.error, "");
  std::printf("flat, 2 µm noise: F %.2f µm on %d points, %d dropped, seen at %.1f deg\n", f.f_um,
              f.plane->points, f.plane->dropped, f.plane->angle_deg);
  // The range of ~10^5 normal deviates, the worst 0.3 % dropped: +-2.97 sigma, of the noise along
  // the rays seen along the normal.
  const double angle = std::atan(0.3);
  EXPECT_NEAR(f.plane->angle_deg, angle * 180 / std::numbers::pi, 1);
  EXPECT_NEAR(f.f_um, 2 * 2.97 * 2 * std::cos(angle), 0.5);
}

// Each bad position names itself and what is wrong.
TEST(Verify, BadPositionsAreClearErrors) {
  const RigCalibration rig = SyntheticRig();
  const VerifyTolerances tolerances;
  VerifyOptions options;
  auto expect = [&](const Scene& scene, ArtefactKind kind, const VerifyArtefacts& a,
                    std::string_view what) {
    const auto p = MeasurePosition(MapOf(scene, rig), kind, 3, a, tolerances, rig, options);
    EXPECT_NE(p.error.find("position 4"), std::string::npos) << p.error;
    EXPECT_NE(p.error.find(what), std::string::npos) << p.error;
    std::printf("%s\n", p.error.c_str());
  };
  VerifyArtefacts small = Artefacts();
  small.sphere_diameter_mm = 3;
  Scene tiny;
  tiny.spheres = {{{0, 0, 450}, 1.5}};
  expect(tiny, ArtefactKind::kSphere, small, "min_sphere_px");
  Scene grazing;
  grazing.flat = {{Eigen::Vector3d(0, 0, 450), Eigen::Vector3d(1, 0, -0.4).normalized()}};
  expect(grazing, ArtefactKind::kFlat, Artefacts(), "grazing");
  Scene far;
  far.spheres = {{{0, 0, 485}, 10}};
  expect(far, ArtefactKind::kSphere, Artefacts(), "outside the measuring volume");
  Scene aside;
  aside.spheres = {{{0, 40, 450}, 10}};  // in the camera's image, not in the projector's
  expect(aside, ArtefactKind::kSphere, Artefacts(), "projector");
  VerifyArtefacts six = Artefacts();
  six.sphere_diameter_mm = 6;
  Scene few;
  few.spheres = {{{0, 0, 450}, 3}};
  options.min_sphere_px = 10;
  expect(few, ArtefactKind::kSphere, six, "fewer than min_points");
  Scene one;
  one.spheres = {{{0, 0, 450}, 10}};
  expect(one, ArtefactKind::kBallBar, Artefacts(), "1 of the 2 spheres");
}

TEST(VerifyOptions, AreValidated) {
  VerifyOptions options;
  options.drop_fraction = 0.01;
  const Status s = options.Validate();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message().find("drop_fraction"), std::string::npos) << s.error().message();
}

}  // namespace

namespace testing {

// The verify plan on the simulated rig, as toiled runs it (the simulator placing the artefacts).
void VerifyScanInto(const sim::SimRigOptions& rig, const std::shared_ptr<sim::SimWorld>& world,
                    const std::filesystem::path& out) {
  acquisition::PlanOptions plans;
  plans.verify = rig.VerifyPlan();
  auto plan = acquisition::FindPlan("verify");
  ASSERT_TRUE(plan) << plan.error().message();
  daemon::SimulatedOperator person(world);
  auto patterns = acquisition::MakeGeometryPatterns(rig.scan, rig.projector.intrinsics.width,
                                                    rig.projector.intrinsics.height);
  ASSERT_TRUE(patterns) << patterns.error().message();
  const sim::TargetState before = world->renderer().targets();
  sim::testing::RunOnSimDevices(
      rig, world, out,
      [&](acquisition::ScanDevices devices, const auto&, const auto&, RecordingWriter& writer) {
        return (*plan)->Run({rig.scan, plans}, {devices, *patterns, writer, &person});
      });
  EXPECT_TRUE(world->SetTargets(before));
}

// With the calibration measured from the rig's own captures: SD and PS within the goals (20 and
// 10 µm); PF and F, ranges of the points' noise, are printed (at this rig's 0.2 mm pixels the noise
// is twice the full rig's; `make verify` checks their goals there). The projector's column ripple
// the calibration measured takes the stripes off: the flatness is below what the truth's purely
// geometric calibration leaves. With the baseline 0.3 mm off, SD is out of tolerance and named.
void CheckTheVerification(const sim::SimRigOptions& rig,
                          const std::shared_ptr<sim::SimWorld>& world,
                          const RigCalibration& measured, const std::filesystem::path& dir) {
  const std::filesystem::path scan = dir / "verify";
  if (!std::filesystem::exists(scan / kJournalFileName)) VerifyScanInto(rig, world, scan);
  auto recording = ReadRecording(scan);
  ASSERT_TRUE(recording) << recording.error().message();
  auto report = Verify(*recording, measured, {});
  ASSERT_TRUE(report) << report.error().message();
  std::printf("measured calibration:\n%s", report->Table().c_str());
  std::filesystem::create_directories(dir / "verify-report");
  ASSERT_TRUE(WriteVerifyReport(*report, dir / "verify-report"));
  EXPECT_TRUE(std::filesystem::exists(dir / "verify-report" / "residuals_ballbar00.png"));
  auto figure = [](const VerifyReport& r, std::string_view name) {
    for (const VerifyFigure& f : r.figures)
      if (f.name == name) return f;
    ADD_FAILURE() << name << " not in the report";
    return VerifyFigure{};
  };
  for (const auto& [name, positions] : {std::pair{"PF", 5}, {"PS", 5}, {"SD", 7}, {"F", 6}})
    EXPECT_EQ(figure(*report, name).positions, positions) << name;
  EXPECT_TRUE(figure(*report, "SD").pass()) << figure(*report, "SD").value_um;
  EXPECT_TRUE(figure(*report, "PS").pass()) << figure(*report, "PS").value_um;
  ASSERT_TRUE(report->scale_ppm);
  EXPECT_LT(std::abs(*report->scale_ppm), 100);
  auto truth = Verify(*recording, world->renderer().TrueCalibration(), {});
  ASSERT_TRUE(truth) << truth.error().message();
  std::printf("the truth's calibration (no column ripple):\n%s", truth->Table().c_str());
  EXPECT_LT(figure(*report, "F").value_um, 0.85 * figure(*truth, "F").value_um);
  // A scan that stopped before its last position: that position is reported missing, by name.
  const std::filesystem::path cut = dir / "verify-cut";
  std::filesystem::remove_all(cut);
  std::filesystem::create_directories(cut);
  std::filesystem::create_directory_symlink(std::filesystem::absolute(scan / "frames"),
                                            cut / "frames");
  {
    std::ifstream in(scan / kJournalFileName);
    std::ofstream out(cut / kJournalFileName);
    for (std::string line; std::getline(in, line);)
      if (line.find("verify/flat05/") == std::string::npos &&
          line.find(R"("name":"stop")") == std::string::npos)
        out << line << "\n";
  }
  auto stopped = ReadRecording(cut);
  ASSERT_TRUE(stopped) << stopped.error().message();
  auto partial = Verify(*stopped, measured, {});
  ASSERT_TRUE(partial) << partial.error().message();
  ASSERT_EQ(partial->positions.size(), report->positions.size());
  EXPECT_FALSE(partial->pass());
  EXPECT_EQ(partial->positions.back().error,
            "flat position 6: not in the recording (the scan stopped before it?)");
  // The baseline 0.3 mm longer, along itself.
  RigCalibration disturbed = measured;
  const Eigen::Vector3d t = disturbed.projector_from_camera->translation();
  disturbed.projector_from_camera = Rigid3<frame::Projector, frame::Camera>(
      disturbed.projector_from_camera->rotation_matrix(), t + 0.3 * t.normalized());
  VerifyOptions quick;
  quick.quick = true;
  auto off = Verify(*recording, disturbed, quick);
  ASSERT_TRUE(off) << off.error().message();
  std::printf("the baseline 0.3 mm off, --quick:\n%s", off->Table().c_str());
  ASSERT_FALSE(off->pass());
  ASSERT_EQ(off->positions.size(), 1u);
  ASSERT_TRUE(off->scale_ppm);
  EXPECT_GT(*off->scale_ppm, 1000);  // 0.3 mm in a baseline of 165 mm: 0.18 %
  EXPECT_NE(off->Failures().front().find("SD"), std::string::npos) << off->Failures().front();
}

}  // namespace testing
}  // namespace toile::calibration
