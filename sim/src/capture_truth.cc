// The capture renderer's truth: each camera pixel's true point and surface, the exact
// calibration, and their files in a session's truth directory.
#include "capture_impl.h"

namespace toile::sim {

TruePoints CaptureRenderer::RenderTruePoints() const {
  const Impl& m = *impl_;
  const auto& k = m.camera.intrinsics();
  TruePoints out{Image<float>(k.width, k.height, 3, std::numeric_limits<float>::quiet_NaN()),
                 Image<uint8_t>(k.width, k.height, 1, uint8_t(SurfaceCode::kNothing)),
                 Image<uint8_t>(k.width, k.height, 1, 0)};
  const Rigid3<frame::Camera, frame::Rig> camera_from_rig = m.rig_from_camera.Inverse();
  const Eigen::Vector3f projector_centre = m.rig_from_projector.translation().cast<float>();
  const Painting& p = *m.painting;
  tbb::parallel_for(0, k.height, [&](int y) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (int x = 0; x < k.width; ++x) {
      auto ray = m.camera.RayThroughPixel({double(x), double(y)});
      if (!ray) continue;
      const Ray3<frame::Rig> r = m.rig_from_camera * *ray;
      RTCRayHit rh{};
      rh.ray.org_x = float(r.origin.x());
      rh.ray.org_y = float(r.origin.y());
      rh.ray.org_z = float(r.origin.z());
      rh.ray.dir_x = float(r.direction.x());
      rh.ray.dir_y = float(r.direction.y());
      rh.ray.dir_z = float(r.direction.z());
      rh.ray.tfar = std::numeric_limits<float>::infinity();
      rh.ray.mask = 0xFFFFFFFF;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(m.tracer->scene(), &context, &rh);
      if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
      const Point3<frame::Rig> hit = r.At(rh.ray.tfar);
      const Point3<frame::Camera> q = camera_from_rig * hit;
      float* o = out.xyz.view().pixel(x, y);
      o[0] = float(q.x());
      o[1] = float(q.y());
      o[2] = float(q.z());
      SurfaceCode code = SurfaceCode::kTarget;
      if (rh.hit.geomID == m.painting_geom) {
        // A cell between canvas texels and frame or wall texels is the frame's inner side (or
        // the frame's outer one) where it rises above its canvas texels: a point at their
        // level (within 0.05 mm) is the canvas meeting the frame.
        const Eigen::Vector3f t =
            m.texel_from_rig_rotation * hit.xyz.cast<float>() + m.texel_from_rig_translation;
        const int i0 = std::clamp(int(std::floor(t.x())), 0, p.width() - 1),
                  j0 = std::clamp(int(std::floor(t.y())), 0, p.height() - 1);
        const int i1 = std::min(i0 + 1, p.width() - 1), j1 = std::min(j0 + 1, p.height() - 1);
        bool frame = false, wall = false, canvas = false;
        float canvas_top = -std::numeric_limits<float>::infinity();
        for (const auto& [i, j] : {std::pair{i0, j0}, {i1, j0}, {i0, j1}, {i1, j1}}) {
          const Region region = Region(p.region(i, j));
          frame |= region == Region::kFrame;
          wall |= region == Region::kWall;
          if (region == Region::kCanvas) {
            canvas = true;
            canvas_top = std::max(canvas_top, p.height_mm(i, j));
          }
        }
        const bool at_canvas_level = canvas && t.z() <= canvas_top + 0.05f;
        code = (frame || wall) && !at_canvas_level
                   ? (frame ? SurfaceCode::kFrame : SurfaceCode::kWall)
                   : SurfaceCode::kCanvas;
      } else if (rh.hit.geomID == m.wall_geom) {
        code = SurfaceCode::kWall;
      }
      out.surface(x, y) = uint8_t(code);
      Eigen::Vector3f ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
      ng.normalize();
      const Eigen::Vector3f point = hit.xyz.cast<float>();
      if (ng.dot(-r.direction.xyz.cast<float>()) < 0) ng = -ng;
      const bool facing = ng.dot(projector_centre - point) > 0;
      out.projector_lit(x, y) = facing && !m.tracer->Occluded(point + ng * (4 * kRayEpsilonMm),
                                                              projector_centre, kRayEpsilonMm);
    }
  });
  return out;
}

RigCalibration CaptureRenderer::TrueCalibration() const {
  RigCalibration c;
  c.source = "simulator truth";
  c.camera = impl_->camera.intrinsics();
  c.projector = impl_->projector.intrinsics();
  c.projector_from_camera = impl_->projector_from_rig * impl_->rig_from_camera;
  const SimRigOptions& rig = impl_->rig;
  ArmCalibration arm;
  arm.camera_from_arm = impl_->rig_from_camera.Inverse() * rig.arm.RigFromArm();
  arm.axes = rig.arm.Axes();
  arm.sphere_radius_mm = rig.targets.sphere_radius_mm;
  arm.lamp_positions = int(rig.scan.LampPositions().size());
  c.arm = arm;
  // The sensor at 0 dB of gain, read out at the scan's depth as its frames are (devices.cc), and
  // the lamp, isotropic, proportional to its setting.
  const SensorOptions sensor = rig.camera.sensor.AtDepth(drivers::BitDepth(rig.scan.pixel_format));
  RadiometricCalibration radiometry;
  radiometry.dark_level_dn = sensor.dark_level_dn;
  radiometry.full_scale_dn = sensor.max_dn();
  radiometry.gamma = sensor.gamma;
  radiometry.lamp_intensity = 1;
  const double scale =
      sensor.electrons_per_radiance_us / sensor.electrons_per_dn() * rig.arm.lamp_intensity_w_sr;
  radiometry.lamp_scale = {scale, scale, scale};
  radiometry.target_albedo = rig.targets.white_target_albedo;
  c.radiometry = radiometry;
  return c;
}

Status WriteCameraTruth(const CaptureRenderer& renderer, const std::filesystem::path& directory) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  TOILE_RETURN_IF_ERROR(
      WriteCalibration(directory / "calibration.yaml", renderer.TrueCalibration()));
  const TruePoints truth = renderer.RenderTruePoints();
  Image<float> surface(truth.surface.width(), truth.surface.height(), 1),
      lit(surface.width(), surface.height(), 1);
  for (size_t i = 0; i < surface.size(); ++i) {
    surface.values()[i] = truth.surface.values()[i];
    lit.values()[i] = truth.projector_lit.values()[i];
  }
  return WriteExrPlanes(directory / "camera_truth.exr", {{"X", truth.xyz.view(), 0},
                                                         {"Y", truth.xyz.view(), 1},
                                                         {"Z", truth.xyz.view(), 2},
                                                         {"surface", surface.view(), 0},
                                                         {"projector_lit", lit.view(), 0}});
}

Image<float> TruePoints::LitCanvas() const {
  Image<float> out = xyz.Clone();
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x)
      if (surface(x, y) != uint8_t(SurfaceCode::kCanvas) || !projector_lit(x, y))
        for (int c = 0; c < 3; ++c) out(x, y, c) = std::numeric_limits<float>::quiet_NaN();
  return out;
}

Result<TruePoints> ReadCameraTruth(const std::filesystem::path& directory) {
  const std::filesystem::path file = directory / "camera_truth.exr";
  TOILE_ASSIGN_OR_RETURN(ExrImage image,
                         ReadExr(file, {"X", "Y", "Z", "surface"}));  // four at most a read
  TOILE_ASSIGN_OR_RETURN(ExrImage lit, ReadExr(file, {"projector_lit"}));
  const int w = image.pixels.width(), h = image.pixels.height();
  TruePoints t{Image<float>(w, h, 3), Image<uint8_t>(w, h, 1), Image<uint8_t>(w, h, 1)};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float* p = image.pixels.view().pixel(x, y);
      for (int c = 0; c < 3; ++c) t.xyz(x, y, c) = p[c];
      t.surface(x, y) = uint8_t(std::clamp(std::lround(p[3]), 0L, 255L));
      t.projector_lit(x, y) = lit.pixels(x, y) > 0.5f ? 1 : 0;
    }
  return t;
}

}  // namespace toile::sim
