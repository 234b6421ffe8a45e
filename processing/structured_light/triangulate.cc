#include "toile/processing/structured_light/triangulate.h"

#include <tbb/parallel_for.h>

#include <cstring>

#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/validate.h"

namespace toile::processing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

}  // namespace

Status TriangulationOptions::Validate() const {
  return Check()
      .Positive("max_ray_distance_mm", max_ray_distance_mm)
      .Positive("min_depth_mm", min_depth_mm)
      .That(max_depth_mm > min_depth_mm, "max_depth_mm", "must be greater than min_depth_mm")
      .Done();
}

size_t Map3D::ValidCount() const {
  size_t n = 0;
  for (uint8_t v : valid.values()) n += v != 0;
  return n;
}

Result<Map3D> Triangulate(const ProjectorCoordinates& pc, const RigCalibration& calibration,
                          const TriangulationOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_RETURN_IF_ERROR(calibration.Validate());
  if (!calibration.has_projector()) {
    return MakeError(ErrorCode::kInvalidArgument, "the calibration has no projector: calibrate the projector first");
  }
  const PinholeIntrinsics& cam = calibration.camera;
  const PinholeIntrinsics& proj = *calibration.projector;
  const int w = pc.width(), h = pc.height();
  if (w != cam.width || h != cam.height) {
    return MakeError(ErrorCode::kInvalidArgument, "the frames are {}x{} but the calibrated camera is {}x{}", w, h,
                     cam.width, cam.height);
  }
  const Rigid3<frame::Camera, frame::Projector> camera_from_projector = calibration.projector_from_camera->Inverse();
  const Eigen::Matrix3d rotation = camera_from_projector.rotation_matrix();
  const Eigen::Vector3d centre = camera_from_projector.translation();  // the projector centre, camera frame
  Map3D map;
  map.xyz = Image<float>(w, h, 3, kNaN);
  map.confidence = Image<float>(w, h, 1, 0.f);
  map.valid = Image<uint8_t>(w, h, 1, 0);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      if (!pc.valid(x, y)) continue;
      const double col = pc.column(x, y), row = pc.row(x, y);
      if (!std::isfinite(col) || !std::isfinite(row)) continue;
      auto nc = cam.PixelToNormalized({double(x), double(y)});
      auto np = proj.PixelToNormalized({col, row});
      auto np2 = proj.PixelToNormalized({col, row + 1.0});
      if (!nc || !np || !np2) continue;
      const Eigen::Vector3d dc = Eigen::Vector3d(nc->x(), nc->y(), 1).normalized();
      const Eigen::Vector3d dp = rotation * Eigen::Vector3d(np->x(), np->y(), 1).normalized();
      const Eigen::Vector3d dp2 = rotation * Eigen::Vector3d(np2->x(), np2->y(), 1).normalized();
      // The column surface, locally the plane through the projector centre and the rays of
      // (col, row) and (col, row + 1).
      const Eigen::Vector3d normal = dp.cross(dp2);
      const double denominator = normal.dot(dc);
      if (std::abs(denominator) < 1e-12) continue;
      const double t = normal.dot(centre) / denominator;
      const Eigen::Vector3d point = t * dc;
      if (!(point.z() >= options.min_depth_mm && point.z() <= options.max_depth_mm)) continue;
      // The row check: camera ray against the projector ray of (col, row).
      const Eigen::Vector3d across = dc.cross(dp);
      const double ray_distance = std::abs(centre.dot(across)) / std::max(across.norm(), 1e-300);
      if (ray_distance > options.max_ray_distance_mm) continue;
      float* out = map.xyz.view().pixel(x, y);
      out[0] = float(point.x());
      out[1] = float(point.y());
      out[2] = float(point.z());
      map.confidence(x, y) = pc.modulation(x, y);
      map.valid(x, y) = 255;
    }
  });
  return map;
}

Status WriteMap(const std::filesystem::path& path, const Map3D& map) {
  const int w = map.width(), h = map.height();
  Image<float> xyzc(w, h, 4);
  Image<float> valid(w, h, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) xyzc(x, y, c) = map.xyz(x, y, c);
      xyzc(x, y, 3) = map.confidence(x, y);
      valid(x, y) = map.valid(x, y) ? 1.f : 0.f;
    }
  ExrWriteOptions options;
  options.attributes["toile:kind"] = "3d-map";
  options.attributes["toile:frame"] = "camera";
  options.attributes["toile:units"] = "mm";
  return WriteExrPlanes(path, {{"X", xyzc.view(), 0}, {"Y", xyzc.view(), 1}, {"Z", xyzc.view(), 2},
                               {"confidence", xyzc.view(), 3}, {"valid", valid.view(), 0}},
                        options);
}

Result<Map3D> ReadMap(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(ExrImage main, ReadExr(path, {"X", "Y", "Z", "confidence"}));
  TOILE_ASSIGN_OR_RETURN(ExrImage valid, ReadExr(path, {"valid"}));
  if (main.attributes["toile:kind"] != "3d-map") {
    return MakeError(ErrorCode::kCorrupt, "'{}' is not a Toile 3D map (attribute toile:kind is '{}')", path.string(),
                     main.attributes["toile:kind"]);
  }
  const int w = main.pixels.width(), h = main.pixels.height();
  Map3D map;
  map.xyz = Image<float>(w, h, 3);
  map.confidence = Image<float>(w, h, 1);
  map.valid = Image<uint8_t>(w, h, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) map.xyz(x, y, c) = main.pixels(x, y, c);
      map.confidence(x, y) = main.pixels(x, y, 3);
      map.valid(x, y) = valid.pixels(x, y) > 0.5f ? 255 : 0;
    }
  return map;
}

Status WritePly(const std::filesystem::path& path, const Map3D& map) {
  const size_t n = map.ValidCount();
  std::string out = fmt::format(
      "ply\nformat binary_little_endian 1.0\ncomment Toile 3D map, camera frame, mm\nelement vertex {}\n"
      "property float x\nproperty float y\nproperty float z\nproperty float confidence\nend_header\n",
      n);
  const size_t header = out.size();
  out.resize(header + n * 16);
  char* p = out.data() + header;
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) {
      if (!map.valid(x, y)) continue;
      const float v[4] = {map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2), map.confidence(x, y)};
      std::memcpy(p, v, sizeof v);  // x86-64 and aarch64 are little-endian
      p += sizeof v;
    }
  return WriteFileAtomic(path, std::string_view(out));
}

}  // namespace toile::processing
