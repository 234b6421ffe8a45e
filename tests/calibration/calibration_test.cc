// Calibration against the simulated rig's truth: the board's corners, the camera, the projector
// and projector_from_camera, from a calibration scan with noise on.
#include <gtest/gtest.h>

#include <numbers>

#include "../core/test_dir.h"
#include "../sim/sim_test_util.h"
#include "calibration_rig.h"
#include "toile/calibration/calibrate.h"

namespace toile::calibration {
namespace {

using sim::SimRigOptions;
using sim::SimWorld;

using testing::CalibrationRig;

BoardSpec SpecOf(const SimRigOptions& rig) {
  auto node = ConfigNode::FromJson(rig.targets.board.Describe(), "board");
  EXPECT_TRUE(node);
  auto spec = ReadConfig<BoardSpec>(*node);
  EXPECT_TRUE(spec) << spec.error().message();
  return *spec;
}

// The true pixel of each detected corner.
double CornerRms(const BoardObservation& found, const BoardSpec& spec,
                 const sim::CaptureRenderer& r,
                 const Rigid3<frame::Rig, frame::Board>& rig_from_board) {
  const auto camera_from_board = r.rig_from_camera().Inverse() * rig_from_board;
  double sum = 0;
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < found.size(); ++i) {
    const auto p =
        r.camera().Project(camera_from_board * Point3<frame::Board>(spec.Corner(found.ids[i])));
    EXPECT_TRUE(p);
    sum += (*p - found.pixels[i]).squaredNorm();
    bias += found.pixels[i] - *p;
  }
  bias /= double(std::max<size_t>(1, found.size()));
  std::printf("  mean offset of the found corners %.4f %.4f px\n", bias.x(), bias.y());
  return std::sqrt(sum / double(std::max<size_t>(1, found.size())));
}

TEST(Board, CornersAreFoundWhereTheTruthPutsThem) {
  const SimRigOptions rig = CalibrationRig();
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  const BoardSpec spec = SpecOf(rig);
  const auto poses = rig.BoardPoses();
  ASSERT_EQ(poses.size(), 12u);
  auto [sequence, descriptor] = sim::testing::Patterns(rig);
  const int white = descriptor.Find(processing::PatternKind::kWhite);
  for (size_t k : {size_t(0), size_t(1)}) {
    ASSERT_TRUE((*world)->SetTargets(sim::TargetState::Board(poses[k])));
    sim::SimDeviceOptions device{"sim", "", "TEST", {}};
    sim::SimCamera camera(*world, device);
    sim::SimProjector projector(*world, device);
    ASSERT_TRUE(projector.Prepare(sequence, drivers::Milliseconds(1000)));
    ASSERT_TRUE(projector.Show(white, drivers::Milliseconds(1000)));
    ASSERT_TRUE(
        camera.Configure({rig.calibration_scan.exposures_us[0], 0,
                          rig.calibration_scan.pixel_format, drivers::TriggerMode::kSoftware}));
    auto frame = camera.Capture(drivers::Milliseconds(20000));
    ASSERT_TRUE(frame) << frame.error().message();
    auto found = DetectBoard(frame->image, spec, {});
    ASSERT_TRUE(found) << found.error().message();
    EXPECT_EQ(int(found->size()), spec.CornerCount()) << "pose " << k;
    const double rms = CornerRms(*found, spec, (*world)->renderer(), poses[k]);
    std::printf("pose %zu: %zu corners, %.4f px RMS from the truth\n", k, found->size(), rms);
    EXPECT_LT(rms, 0.1);
  }
}

// The calibration scan the checks below share, with its codes decoded once.
struct ScanUnderTest {
  std::filesystem::path scan;
  std::filesystem::path work;  // the test's own folder for what the checks write
  const SimRigOptions& rig;
  std::shared_ptr<SimWorld> world;
  CalibrationCapture decoded;
};

// The structured light decoded on the board agrees with the truth: no offset of the projector
// coordinates (which would move the projector's principal point), little noise.
void CheckTheDecodedBoardIsUnbiased(const ScanUnderTest& t) {
  const CalibrationCapture* capture = &t.decoded;
  const SimRigOptions& rig = t.rig;
  const std::shared_ptr<SimWorld>& world = t.world;
  const auto poses = rig.BoardPoses();
  const auto& r = world->renderer();
  const auto projector_from_camera = r.rig_from_projector().Inverse() * r.rig_from_camera();
  for (size_t v : {size_t(0), size_t(3)}) {
    ASSERT_TRUE(world->SetTargets(sim::TargetState::Board(poses[size_t(capture->views[v].pose)])));
    const sim::TruePoints truth = r.RenderTruePoints();
    const auto& d = *capture->views[v].decoded;
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    double squares = 0;
    size_t n = 0,
           outliers = 0;  // beyond a projector pixel: a wrong period or a pixel across a step
    for (int y = 0; y < d.height(); ++y)
      for (int x = 0; x < d.width(); ++x) {
        if (!d.valid(x, y) || truth.surface(x, y) != uint8_t(sim::SurfaceCode::kTarget)) continue;
        const Point3<frame::Camera> p(
            Eigen::Vector3d(truth.xyz(x, y, 0), truth.xyz(x, y, 1), truth.xyz(x, y, 2)));
        const auto q = r.projector().Project(projector_from_camera * p);
        if (!q) continue;
        const Eigen::Vector2d e(d.column(x, y) - q->x(), d.row(x, y) - q->y());
        if (e.norm() > 1) {
          ++outliers;
          continue;
        }
        sum += e;
        squares += e.squaredNorm();
        ++n;
      }
    ASSERT_GT(n, 1000u);
    const Eigen::Vector2d mean = sum / double(n);
    std::printf(
        "pose %d: %zu board pixels decoded within a projector pixel of the truth (%zu beyond): "
        "mean offset %.4f "
        "%.4f projector px, RMS %.4f\n",
        capture->views[v].pose, n, outliers, mean.x(), mean.y(), std::sqrt(squares / double(n)));
    EXPECT_LT(mean.norm(), 0.02);
    EXPECT_LT(double(outliers), 0.01 * double(n));
    // The corners located in projector pixels against their true projection.
    auto found = DetectBoard(capture->views[v].white, capture->board, {});
    ASSERT_TRUE(found);
    const BoardObservation corners = ProjectorCorners(*found, d, {});
    const auto projector_from_board =
        r.rig_from_projector().Inverse() * poses[size_t(capture->views[v].pose)];
    Eigen::Vector2d bias = Eigen::Vector2d::Zero();
    double corner_squares = 0;
    for (size_t i = 0; i < corners.size(); ++i) {
      const auto q = r.projector().Project(
          projector_from_board * Point3<frame::Board>(capture->board.Corner(corners.ids[i])));
      ASSERT_TRUE(q);
      bias += corners.pixels[i] - *q;
      corner_squares += (corners.pixels[i] - *q).squaredNorm();
    }
    bias /= double(corners.size());
    std::printf(
        "  %zu corners in projector pixels: mean offset %.4f %.4f, RMS %.4f px from the truth\n",
        corners.size(), bias.x(), bias.y(), std::sqrt(corner_squares / double(corners.size())));
    EXPECT_LT(std::sqrt(corner_squares / double(corners.size())), 0.1);
  }
  ASSERT_TRUE(world->SetTargets({}));
}

void ExpectIntrinsicsNear(const PinholeIntrinsics& fitted, const PinholeIntrinsics& truth,
                          const char* what) {
  std::printf(
      "%s: fx %.3f (true %.3f, %.4f %%), fy %.3f (%.4f %%), cx %.3f (%.3f), cy %.3f (%.3f), k1 "
      "%.5f (%.5f), k2 %.5f "
      "(%.5f)\n",
      what, fitted.fx, truth.fx, 100 * (fitted.fx / truth.fx - 1), fitted.fy,
      100 * (fitted.fy / truth.fy - 1), fitted.cx, truth.cx, fitted.cy, truth.cy,
      fitted.distortion.k1, truth.distortion.k1, fitted.distortion.k2, truth.distortion.k2);
  EXPECT_NEAR(fitted.fx / truth.fx, 1, 1e-3) << what;
  EXPECT_NEAR(fitted.fy / truth.fy, 1, 1e-3) << what;
}

void CheckTheCameraAlone(const ScanUnderTest& t) {
  const CalibrationCapture* capture = &t.decoded;
  const std::shared_ptr<SimWorld>& world = t.world;
  EXPECT_EQ(capture->views.size(), 12u);
  auto result = CalibrateCamera(*capture, {});
  ASSERT_TRUE(result) << result.error().message();
  const RigCalibration truth = world->renderer().TrueCalibration();
  std::printf("camera alone: RMS %.4f px\n", result->calibration.camera_rms_px);
  ExpectIntrinsicsNear(result->calibration.camera, truth.camera, "camera alone");
  EXPECT_LE(result->calibration.camera_rms_px, 0.1);
}

void CheckCameraAndProjector(const ScanUnderTest& t) {
  const CalibrationCapture* capture = &t.decoded;
  const std::shared_ptr<SimWorld>& world = t.world;
  auto result = CalibrateCameraAndProjector(*capture, {});
  ASSERT_TRUE(result) << result.error().message();
  const RigCalibration& c = result->calibration;
  const RigCalibration truth = world->renderer().TrueCalibration();
  for (const auto& v : c.views) {
    std::printf("  pose %d: %d corners (%d in the projector), RMS %.4f / %.4f px %s\n", v.pose,
                v.corners, v.projector_corners, v.camera_rms_px, v.projector_rms_px,
                v.rejected.c_str());
  }
  ASSERT_TRUE(c.has_projector());
  const double angle = RotationAngle(*c.projector_from_camera, *truth.projector_from_camera) * 180 /
                       std::numbers::pi;
  const double distance =
      TranslationDistance(*c.projector_from_camera, *truth.projector_from_camera);
  std::printf(
      "joint: camera RMS %.4f px, projector RMS %.4f px; projector_from_camera %.4f mm and %.5f "
      "deg from the truth\n",
      c.camera_rms_px, c.projector_rms_px, distance, angle);
  ExpectIntrinsicsNear(c.camera, truth.camera, "camera");
  ExpectIntrinsicsNear(*c.projector, *truth.projector, "projector");
  EXPECT_LE(c.camera_rms_px, 0.1);
  EXPECT_LE(c.projector_rms_px, 0.15);
  EXPECT_LE(distance, 0.1);
  EXPECT_LE(angle, 0.02);
  // Written and read back whole.
  const std::filesystem::path& dir = t.work;
  ASSERT_TRUE(WriteCalibration(dir / "calibration.yaml", c));
  auto back = ReadCalibration(dir / "calibration.yaml");
  ASSERT_TRUE(back) << back.error().message();
  EXPECT_EQ(back->views.size(), c.views.size());
  EXPECT_DOUBLE_EQ(back->projector_rms_px, c.projector_rms_px);
  testing::CheckTheCanvasMeasuredWith(c, *world, "default");
  SCOPED_TRACE("verification");
  testing::CheckTheVerification(t.rig, world, c, dir);
}

// The lens models: chosen by the held-out poses (k1 here: the field is too narrow for more), or
// the options' when told; no held-out figures, and no error, when the poses are too few to leave
// folds out.
void CheckTheLensModels(const ScanUnderTest& t) {
  CalibrationOptions fast;
  fast.dense_points_per_view = 0;  // the corners alone: a second, not a minute
  auto chosen = CalibrateCameraAndProjector(t.decoded, fast);
  ASSERT_TRUE(chosen) << chosen.error().message();
  ASSERT_TRUE(chosen->calibration.held_out);
  const HeldOutCheck& h = *chosen->calibration.held_out;
  EXPECT_EQ(h.camera_model, "k1");
  EXPECT_EQ(chosen->calibration.camera.distortion.k2, 0);
  EXPECT_EQ(h.folds, 4);
  EXPECT_EQ(h.poses, 12);
  EXPECT_LT(h.board_rms_um, 30);  // the corners' noise, 0.07 px, at 415 mm
  EXPECT_LT(std::abs(h.scale_ppm), 300);
  EXPECT_GT(h.camera_principal_point_sigma_px, 0);
  CalibrationOptions given = fast;
  given.lens_models.select = false;
  auto kept = CalibrateCameraAndProjector(t.decoded, given);
  ASSERT_TRUE(kept) << kept.error().message();
  ASSERT_TRUE(kept->calibration.held_out);
  EXPECT_EQ(kept->calibration.held_out->camera_model, "k1 k2");
  EXPECT_NE(kept->calibration.camera.distortion.k2, 0);
  CalibrationOptions few = fast;
  few.min_views = 9;  // two folds of 6 leave 6 poses to fit on
  few.lens_models.folds = 2;
  auto without = CalibrateCameraAndProjector(t.decoded, few);
  ASSERT_TRUE(without) << without.error().message();
  EXPECT_FALSE(without->calibration.held_out);
}

// Bad input: each a clear error that says what to capture again, or a pose reported and left out.
void CheckBadCaptures(const ScanUnderTest& t) {
  const std::filesystem::path& scan = t.scan;
  auto recording = ReadRecording(scan);
  ASSERT_TRUE(recording) << recording.error().message();
  auto read = [&] {
    auto capture = ReadCalibrationCapture(*recording, false);
    EXPECT_TRUE(capture) << capture.error().message();
    return std::move(*capture);
  };
  // A pose where the board is not found: reported, the others calibrate.
  CalibrationCapture blank = read();
  blank.views[2].white = Image<uint16_t>(blank.camera_width, blank.camera_height, 1, uint16_t(100));
  auto without = CalibrateCamera(blank, {});
  ASSERT_TRUE(without) << without.error().message();
  EXPECT_NE(without->calibration.views[2].rejected.find("not in the image"), std::string::npos)
      << without->calibration.views[2].rejected;
  EXPECT_FALSE(without->camera_from_board[2]);
  // Too few poses.
  CalibrationCapture few = read();
  few.views.resize(3);
  auto too_few = CalibrateCamera(few, {});
  ASSERT_FALSE(too_few);
  EXPECT_NE(too_few.error().message().find("at least 4 needed"), std::string::npos)
      << too_few.error().message();
  // The same pose over and over: degenerate.
  CalibrationCapture same = read();
  for (auto& v : same.views)
    v.white =
        std::visit([](const auto& im) -> AnyImage { return im.Clone(); }, same.views[0].white);
  auto degenerate = CalibrateCamera(same, {});
  ASSERT_FALSE(degenerate);
  EXPECT_NE(degenerate.error().message().find("degenerate"), std::string::npos)
      << degenerate.error().message();
  const CalibrationCapture capture = read();
  // A projector calibration without the codes.
  auto no_codes = CalibrateCameraAndProjector(capture, {});
  ASSERT_FALSE(no_codes);
  EXPECT_NE(no_codes.error().message().find("structured light"), std::string::npos)
      << no_codes.error().message();
  // A recording that is not a calibration scan.
  const std::filesystem::path& dir = t.work;
  auto writer = RecordingWriter::Create(dir / "empty", StartDoc{});
  ASSERT_TRUE(writer);
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  auto empty = ReadRecording(dir / "empty");
  ASSERT_TRUE(empty);
  auto none = ReadCalibrationCapture(*empty, false);
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message().find("no 'calibration' stream"), std::string::npos)
      << none.error().message();
}

// One calibration scan of the default plan (12 board poses, two minutes to render) serves every
// check. TOILE_CALIBRATION_SCAN=DIR keeps the scan there and reuses it.
TEST(Calibration, OneScanMeetsTheGoals) {
  const SimRigOptions rig = CalibrationRig();
  auto world = SimWorld::Create(rig);
  ASSERT_TRUE(world) << world.error().message();
  toile::testing::TempDir dir;
  const char* keep = std::getenv("TOILE_CALIBRATION_SCAN");
  const std::filesystem::path scan = keep ? std::filesystem::path(keep) : dir / "calibration";
  if (!keep || !std::filesystem::exists(scan / kJournalFileName))
    sim::testing::CalibrationScanInto(rig, *world, scan);
  auto recording = ReadRecording(scan);
  ASSERT_TRUE(recording) << recording.error().message();
  auto decoded = ReadCalibrationCapture(*recording, true);
  ASSERT_TRUE(decoded) << decoded.error().message();
  const ScanUnderTest t{scan, dir.path(), rig, *world, std::move(*decoded)};
  for (const auto& [name, check] : {std::pair{"decoded board", &CheckTheDecodedBoardIsUnbiased},
                                    {"camera alone", &CheckTheCameraAlone},
                                    {"camera and projector", &CheckCameraAndProjector},
                                    {"lens models", &CheckTheLensModels},
                                    {"bad captures", &CheckBadCaptures}}) {
    SCOPED_TRACE(name);
    check(t);
  }
}

TEST(CalibrationOptions, AreValidated) {
  CalibrationOptions o;
  o.min_views = 1;
  EXPECT_EQ(o.Validate().error().key(), "min_views");
  o = {};
  o.projector_distortion.radial_terms = 4;
  EXPECT_EQ(o.Validate().error().key(), "projector_distortion.radial_terms");
  o = {};
  o.detection.min_corners = 2;
  EXPECT_EQ(o.Validate().error().key(), "detection.min_corners");
  o = {};
  o.lens_models.folds = 1;
  EXPECT_EQ(o.Validate().error().key(), "lens_models.folds");
  o = {};
  o.lens_models.warn_focal_percent = 0;
  EXPECT_EQ(o.Validate().error().key(), "lens_models.warn_focal_percent");
}

}  // namespace
}  // namespace toile::calibration
