// The capture renderer's scene: the painting as a grid of quads, the wall, the calibration
// targets and the verification's artefacts, placed and moved as a plan asks.
#include "capture_impl.h"

namespace toile::sim {

namespace {

// The board's albedo texture at 20 texels per mm... bounded to 4096 on a side.
Result<Image<float>> MakeBoardTexture(const BoardOptions& board) {
  const double width_mm = board.width_mm(), height_mm = board.height_mm();
  const double texels_per_mm = std::min(20.0, 4096.0 / std::max(width_mm, height_mm));
  const int w = std::max(16, int(std::lround(width_mm * texels_per_mm)));
  const int h = std::max(16, int(std::lround(height_mm * texels_per_mm)));
  cv::Mat drawn;
  if (board.type == BoardKind::kCharuco) {
    TOILE_ASSIGN_OR_RETURN(const int dictionary, ArucoDictionary(board.dictionary));
    auto charuco = cv::aruco::CharucoBoard::create(board.squares_x, board.squares_y,
                                                   float(board.square_mm), float(board.marker_mm),
                                                   cv::aruco::getPredefinedDictionary(dictionary));
    charuco->draw(cv::Size(w, h), drawn, 0, 1);
  } else {
    drawn = cv::Mat(h, w, CV_8U);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const int sx = int(x / double(w) * board.squares_x),
                  sy = int(y / double(h) * board.squares_y);
        drawn.at<uint8_t>(y, x) = ((sx + sy) % 2 == 0) ? 0 : 255;
      }
  }
  Image<float> texture(drawn.cols, drawn.rows, 1);
  for (int y = 0; y < drawn.rows; ++y)
    for (int x = 0; x < drawn.cols; ++x)
      texture(x, y) = static_cast<float>(drawn.at<uint8_t>(y, x) > 127 ? board.white_albedo
                                                                       : board.black_albedo);
  return texture;
}

}  // namespace

Status CaptureRenderer::Impl::Build() {
  // Watertight (without it a line of pixels saw the wall through the painting's quad
  // diagonals), and built for the long tracing of a scan.
  TOILE_ASSIGN_OR_RETURN(tracer, RayScene::Create({.high_quality = true, .robust = true}));
  const Painting& p = *painting;
  // The painting: the whole scene heightfield (canvas, frame, wall margin) as a quad mesh,
  // one quad per grid cell (traced faster than Embree's compressed grid geometry here).
  painting_geom = tracer->AttachGrid(p.width(), p.height(), [&](int i, int j) {
    const Point3<frame::Rig> q =
        rig_from_canvas * Point3<frame::Canvas>(p.X(i), p.Y(j), p.height_mm(i, j));
    return Eigen::Vector3f(float(q.x()), float(q.y()), float(q.z()));
  });
  // The wall, far beyond the scene grid, just behind its margin.
  {
    const double z = -p.options.wall_depth_mm - 0.01, big = 5000;
    auto corner = [&](double x, double y) {
      return (rig_from_canvas * Point3<frame::Canvas>(x, y, z)).xyz;
    };
    wall_geom = tracer->AttachQuad(
        {corner(-big, -big), corner(big, -big), corner(big, big), corner(-big, big)});
  }
  // Targets, disabled until placed.
  board_geom = tracer->AttachQuad(BoardCorners(Rigid3<frame::Rig, frame::Board>::Identity()));
  tracer->Enable(board_geom, false);
  {
    const auto& c = rig.targets.sphere_center_mm;
    sphere_centre = Eigen::Vector3f(float(c[0]), float(c[1]), float(c[2]));
    sphere_geom = AttachSphere(sphere_centre, float(rig.targets.sphere_radius_mm));
  }
  for (unsigned& id : artefact_sphere_geom) id = AttachSphere(Eigen::Vector3f::Zero(), 1);
  flat_geom = tracer->AttachQuad(FlatCorners(Rigid3<frame::Rig, frame::Flat>::Identity(), {1, 1}));
  tracer->Enable(flat_geom, false);
  {
    const auto& c = rig.targets.white_target_center_mm;
    const double h = rig.targets.white_target_size_mm / 2;
    white_geom = tracer->AttachQuad(
        {Eigen::Vector3d(c[0] - h, c[1] - h, c[2]), Eigen::Vector3d(c[0] + h, c[1] - h, c[2]),
         Eigen::Vector3d(c[0] + h, c[1] + h, c[2]), Eigen::Vector3d(c[0] - h, c[1] + h, c[2])});
    tracer->Enable(white_geom, false);
  }
  return tracer->Commit("the scene");
}

void CaptureRenderer::Impl::ComputeCornerRays() {
  const auto& k = camera.intrinsics();
  corner_rays = Image<float>(k.width + 1, k.height + 1, 2);
  tbb::parallel_for(0, k.height + 1, [&](int y) {
    for (int x = 0; x <= k.width; ++x) {
      auto n = k.PixelToNormalized(Eigen::Vector2d(x - 0.5, y - 0.5));
      if (!n)
        n = Eigen::Vector2d((x - 0.5 - k.cx) / k.fx,
                            (y - 0.5 - k.cy) / k.fy);  // far outside: pinhole
      corner_rays(x, y, 0) = float(n->x());
      corner_rays(x, y, 1) = float(n->y());
    }
  });
}

CaptureRenderer::CaptureRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CaptureRenderer::~CaptureRenderer() = default;

Result<std::unique_ptr<CaptureRenderer>> CaptureRenderer::Create(
    const SimRigOptions& rig, std::shared_ptr<const Painting> painting) {
  TOILE_RETURN_IF_ERROR(rig.Validate());
  if (!painting) return MakeError(ErrorCode::kInvalidArgument, "CaptureRenderer needs a painting");
  auto impl = std::make_unique<Impl>();
  impl->rig = rig;
  impl->painting = std::move(painting);
  impl->camera = PinholeCamera<frame::Camera>(rig.camera.intrinsics.ToIntrinsics());
  impl->projector = PinholeCamera<frame::Projector>(rig.projector.intrinsics.ToIntrinsics());
  impl->rig_from_camera = rig.camera.pose.RigFrom<frame::Camera>();
  impl->rig_from_projector = rig.projector.pose.RigFrom<frame::Projector>();
  impl->projector_from_rig = impl->rig_from_projector.Inverse();
  impl->rig_from_canvas = rig.RigFromCanvas(*impl->painting);
  impl->canvas_from_rig = impl->rig_from_canvas.Inverse();
  impl->sample_angle =
      float(1.0 / (impl->camera.intrinsics().fx * std::sqrt(double(rig.camera.samples_per_pixel))));
  {
    const Painting& p = *impl->painting;
    Eigen::Matrix3d scale = Eigen::Vector3d(1 / p.pitch_mm, 1 / p.pitch_mm, 1).asDiagonal();
    impl->texel_from_rig_rotation = (scale * impl->canvas_from_rig.rotation_matrix()).cast<float>();
    impl->texel_from_rig_translation =
        (scale * impl->canvas_from_rig.translation() + Eigen::Vector3d(p.canvas_x0, p.canvas_y0, 0))
            .cast<float>();
    impl->rig_from_canvas_rotation = impl->rig_from_canvas.rotation_matrix().cast<float>();
    impl->canvas_x = impl->rig_from_canvas_rotation.col(0);
  }
  TOILE_ASSIGN_OR_RETURN(impl->board_texture, MakeBoardTexture(rig.targets.board));
  impl->board_width_mm = rig.targets.board.squares_x * rig.targets.board.square_mm;
  impl->board_height_mm = rig.targets.board.squares_y * rig.targets.board.square_mm;
  TOILE_RETURN_IF_ERROR(impl->Build());
  impl->ComputeCornerRays();
  return std::unique_ptr<CaptureRenderer>(new CaptureRenderer(std::move(impl)));
}

Status CaptureRenderer::SetTargets(const TargetState& targets) {
  Impl& m = *impl_;
  if (targets.artefact_spheres.size() > m.artefact_sphere_geom.size())
    return MakeError(ErrorCode::kInvalidArgument, "the simulator places at most {} spheres, not {}",
                     m.artefact_sphere_geom.size(), targets.artefact_spheres.size());
  RayScene& tracer = *m.tracer;
  if (targets.board) tracer.SetQuad(m.board_geom, m.BoardCorners(*targets.board));
  tracer.Enable(m.board_geom, targets.board.has_value());
  if (targets.sphere) {
    const auto& d = m.rig.targets.sphere_center_mm;
    const Eigen::Vector3d c = targets.sphere_center_mm.value_or(Eigen::Vector3d(d[0], d[1], d[2]));
    m.sphere_centre = c.cast<float>();
    tracer.MoveSphere(m.sphere_geom, m.sphere_centre, float(m.rig.targets.sphere_radius_mm));
  }
  tracer.Enable(m.sphere_geom, targets.sphere);
  for (size_t k = 0; k < m.artefact_sphere_geom.size(); ++k) {
    const bool placed = k < targets.artefact_spheres.size();
    if (placed)
      tracer.MoveSphere(m.artefact_sphere_geom[k], targets.artefact_spheres[k].cast<float>(),
                        float(targets.artefact_sphere_radius_mm));
    tracer.Enable(m.artefact_sphere_geom[k], placed);
  }
  if (targets.flat) tracer.SetQuad(m.flat_geom, m.FlatCorners(*targets.flat, targets.flat_size_mm));
  tracer.Enable(m.flat_geom, targets.flat.has_value());
  tracer.Enable(m.white_geom, targets.white_target);
  tracer.Enable(m.painting_geom, targets.painting);
  const Status built = tracer.Commit("the targets");
  m.targets = targets;
  return built;
}

const TargetState& CaptureRenderer::targets() const { return impl_->targets; }
const SimRigOptions& CaptureRenderer::rig() const { return impl_->rig; }
const Painting& CaptureRenderer::painting() const { return *impl_->painting; }
const PinholeCamera<frame::Camera>& CaptureRenderer::camera() const { return impl_->camera; }
const PinholeCamera<frame::Projector>& CaptureRenderer::projector() const {
  return impl_->projector;
}
const Rigid3<frame::Rig, frame::Camera>& CaptureRenderer::rig_from_camera() const {
  return impl_->rig_from_camera;
}
const Rigid3<frame::Rig, frame::Projector>& CaptureRenderer::rig_from_projector() const {
  return impl_->rig_from_projector;
}
const Rigid3<frame::Rig, frame::Canvas>& CaptureRenderer::rig_from_canvas() const {
  return impl_->rig_from_canvas;
}
const Image<float>& CaptureRenderer::board_texture() const { return impl_->board_texture; }
double CaptureRenderer::board_width_mm() const { return impl_->board_width_mm; }
double CaptureRenderer::board_height_mm() const { return impl_->board_height_mm; }

}  // namespace toile::sim
