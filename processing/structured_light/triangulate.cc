#include "toile/processing/structured_light/triangulate.h"

#include <tbb/blocked_range.h>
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

Result<Triangulator> Triangulator::Create(const RigCalibration& calibration,
                                          const TriangulationOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_RETURN_IF_ERROR(calibration.Validate());
  if (!calibration.has_projector()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the calibration has no projector: calibrate the projector first");
  }
  Triangulator t;
  t.options_ = options;
  t.column_ripple_px_ = calibration.projector_column_ripple_px;
  const PinholeIntrinsics& cam = calibration.camera;
  const PinholeIntrinsics& proj = *calibration.projector;
  t.camera_width_ = cam.width;
  t.camera_height_ = cam.height;
  t.projector_width_ = proj.width;
  t.projector_height_ = proj.height;
  t.camera_rays_ = Image<float>(cam.width, cam.height, 3, kNaN);
  tbb::parallel_for(0, cam.height, [&](int y) {
    for (int x = 0; x < cam.width; ++x) {
      if (auto n = cam.PixelToNormalized({double(x), double(y)})) {
        const Eigen::Vector3d d = Eigen::Vector3d(n->x(), n->y(), 1).normalized();
        float* out = t.camera_rays_.view().pixel(x, y);
        out[0] = float(d.x());
        out[1] = float(d.y());
        out[2] = float(d.z());
      }
    }
  });
  // Projector corners at (-0.5 + i, -0.5 + j), one beyond each edge so that a row + 1 lookup stays
  // inside.
  const int lw = proj.width + 2, lh = proj.height + 2;
  t.projector_lattice_.assign(size_t(lw) * lh * 2, std::numeric_limits<double>::quiet_NaN());
  tbb::parallel_for(0, lh, [&](int j) {
    for (int i = 0; i < lw; ++i) {
      auto n = proj.PixelToNormalized({i - 0.5, j - 0.5});
      if (!n) n = Eigen::Vector2d((i - 0.5 - proj.cx) / proj.fx, (j - 0.5 - proj.cy) / proj.fy);
      t.projector_lattice_[2 * (size_t(j) * lw + i)] = n->x();
      t.projector_lattice_[2 * (size_t(j) * lw + i) + 1] = n->y();
    }
  });
  const Rigid3<frame::Camera, frame::Projector> camera_from_projector =
      calibration.projector_from_camera->Inverse();
  t.camera_from_projector_rotation_ = camera_from_projector.rotation_matrix();
  t.projector_centre_ = camera_from_projector.translation();
  return t;
}

Eigen::Vector2d Triangulator::ProjectorNormalized(double col, double row) const {
  const int lw = projector_width_ + 2;
  const double u = std::clamp(col + 0.5, 0.0, double(projector_width_) + 1 - 1e-9);
  const double v = std::clamp(row + 0.5, 0.0, double(projector_height_) + 1 - 1e-9);
  const int i = int(u), j = int(v);
  const double fu = u - i, fv = v - j;
  const double* p00 = &projector_lattice_[2 * (size_t(j) * lw + i)];
  const double* p10 = p00 + 2;
  const double* p01 = p00 + 2 * lw;
  const double* p11 = p01 + 2;
  return {(1 - fv) * ((1 - fu) * p00[0] + fu * p10[0]) + fv * ((1 - fu) * p01[0] + fu * p11[0]),
          (1 - fv) * ((1 - fu) * p00[1] + fu * p10[1]) + fv * ((1 - fu) * p01[1] + fu * p11[1])};
}

Result<Map3D> Triangulator::Run(const ProjectorCoordinates& pc) const {
  Map3D map;
  TOILE_RETURN_IF_ERROR(RunInto(pc, map));
  return map;
}

Status Triangulator::RunInto(const ProjectorCoordinates& pc, Map3D& map) const {
  return RunInto(std::span<const ProjectorCoordinates>(&pc, 1), map);
}

Status Triangulator::RunInto(std::span<const ProjectorCoordinates> bracket, Map3D& map) const {
  if (bracket.empty()) return MakeError(ErrorCode::kInvalidArgument, "no exposure to triangulate");
  if (bracket.size() > 256)
    return MakeError(ErrorCode::kInvalidArgument, "{} exposures; at most 256", bracket.size());
  const int w = bracket[0].width(), h = bracket[0].height();
  for (const auto& pc : bracket) {
    if (pc.width() != w || pc.height() != h) {
      return MakeError(ErrorCode::kInvalidArgument, "the exposures of a bracket differ in size");
    }
  }
  if (w != camera_width_ || h != camera_height_) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the frames are {}x{} but the calibrated camera is {}x{}", w, h, camera_width_,
                     camera_height_);
  }
  if (map.width() != w || map.height() != h) {
    map.xyz = Image<float>(w, h, 3);
    map.confidence = Image<float>(w, h, 1);
    map.valid = Image<uint8_t>(w, h, 1);
  }
  const Eigen::Matrix3d& rotation = camera_from_projector_rotation_;
  const Eigen::Vector3d& centre = projector_centre_;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    std::vector<int> chosen(w);
    for (int y = rows.begin(); y < rows.end(); ++y) {
      ChooseExposures(bracket, y, chosen.data());
      float* xyz = map.xyz.view().row(y);
      float* confidence = map.confidence.view().row(y);
      uint8_t* valid = map.valid.view().row(y);
      for (int x = 0; x < w; ++x) {
        xyz[3 * x] = xyz[3 * x + 1] = xyz[3 * x + 2] = kNaN;
        confidence[x] = 0;
        valid[x] = 0;
        const ProjectorCoordinates& pc = bracket[chosen[x]];
        if (!pc.valid(x, y)) continue;
        double col = pc.column(x, y);
        const double row = pc.row(x, y);
        col -= ColumnRipple(column_ripple_px_, col);
        const float* ray = camera_rays_.view().pixel(x, y);
        if (!std::isfinite(col) || !std::isfinite(row) || !std::isfinite(ray[0])) continue;
        const Eigen::Vector3d dc(ray[0], ray[1], ray[2]);
        const Eigen::Vector2d np = ProjectorNormalized(col, row),
                              np2 = ProjectorNormalized(col, row + 1);
        const Eigen::Vector3d dp = rotation * Eigen::Vector3d(np.x(), np.y(), 1);
        const Eigen::Vector3d dp2 = rotation * Eigen::Vector3d(np2.x(), np2.y(), 1);
        // The column surface, locally the plane through the projector centre and the rays of
        // (col, row) and (col, row + 1).
        const Eigen::Vector3d normal = dp.cross(dp2);
        const double denominator = normal.dot(dc);
        if (std::abs(denominator) < 1e-12 * normal.norm()) continue;
        const double t = normal.dot(centre) / denominator;
        const Eigen::Vector3d point = t * dc;
        if (!(point.z() >= options_.min_depth_mm && point.z() <= options_.max_depth_mm)) continue;
        // The row check: camera ray against the projector ray of (col, row).
        const Eigen::Vector3d across = dc.cross(dp);
        const double ray_distance = std::abs(centre.dot(across)) / std::max(across.norm(), 1e-300);
        if (ray_distance > options_.max_ray_distance_mm) continue;
        xyz[3 * x] = float(point.x());
        xyz[3 * x + 1] = float(point.y());
        xyz[3 * x + 2] = float(point.z());
        confidence[x] = pc.modulation(x, y);
        valid[x] = 255;
      }
    }
  });
  return Ok();
}

Result<Map3D> Triangulate(const ProjectorCoordinates& pc, const RigCalibration& calibration,
                          const TriangulationOptions& options) {
  TOILE_ASSIGN_OR_RETURN(Triangulator triangulator, Triangulator::Create(calibration, options));
  return triangulator.Run(pc);
}

Status WriteMap(const std::filesystem::path& path, const Map3D& map) {
  Image<float> valid(map.width(), map.height(), 1);
  for (size_t i = 0; i < valid.size(); ++i) valid.values()[i] = map.valid.values()[i] ? 1.f : 0.f;
  ExrWriteOptions options;
  options.attributes["toile:kind"] = "3d-map";
  options.attributes["toile:frame"] = "camera";
  options.attributes["toile:units"] = "mm";
  return WriteExrPlanes(path,
                        {{"X", map.xyz.view(), 0},
                         {"Y", map.xyz.view(), 1},
                         {"Z", map.xyz.view(), 2},
                         {"confidence", map.confidence.view(), 0},
                         {"valid", valid.view(), 0}},
                        options);
}

Result<Map3D> ReadMap(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(ExrImage main, ReadExr(path, {"X", "Y", "Z", "confidence"}));
  TOILE_ASSIGN_OR_RETURN(ExrImage valid, ReadExr(path, {"valid"}));
  if (main.attributes["toile:kind"] != "3d-map") {
    return MakeError(ErrorCode::kCorrupt,
                     "'{}' is not a Toile 3D map (attribute toile:kind is '{}')", path.string(),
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
      "ply\nformat binary_little_endian 1.0\ncomment Toile 3D map, camera frame, mm\nelement "
      "vertex {}\n"
      "property float x\nproperty float y\nproperty float z\nproperty float "
      "confidence\nend_header\n",
      n);
  const size_t header = out.size();
  out.resize(header + n * 16);
  char* p = out.data() + header;
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) {
      if (!map.valid(x, y)) continue;
      const float v[4] = {map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2),
                          map.confidence(x, y)};
      std::memcpy(p, v, sizeof v);  // x86-64 and aarch64 are little-endian
      p += sizeof v;
    }
  return WriteFileAtomic(path, std::string_view(out));
}

}  // namespace toile::processing
