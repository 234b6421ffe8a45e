// The CPU reference: s x s rays a pixel, rows in parallel. It composites the boxes and the bump
// plane exactly as the GL backend's depth test and blending do (the boxes in list order, each hit
// in front of the last blended over it by its alpha; then the plane under what they leave).
#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <mutex>
#include <optional>

#include "shading.h"
#include "toile/core/ray_scene.h"

namespace toile::render {
namespace {

using detail::Aabb;
using Eigen::Vector3f;

class CpuRenderer final : public Renderer {
 public:
  explicit CpuRenderer(std::shared_ptr<const DigitalCopy> copy)
      : copy_(std::move(copy)),
        textures_(*copy_),
        extent_(detail::Extent(*copy_)),
        floors_(detail::BoxFloors(*copy_)) {
    const auto& m = copy_->manifest;
    cell_ = std::max(1, m.cell_texels);
    cells_x_ = (m.width + cell_ - 1) / cell_;
    cells_y_ = (m.height + cell_ - 1) / cell_;
    cells_.resize(size_t(cells_x_) * cells_y_);
    for (size_t b = 0; b < copy_->boxes.size(); ++b) {
      const auto& box = copy_->boxes[b];
      for (int cy = box.v / cell_; cy <= (box.v + box.height - 1) / cell_ && cy < cells_y_; ++cy)
        for (int cx = box.u / cell_; cx <= (box.u + box.width - 1) / cell_ && cx < cells_x_; ++cx)
          cells_[size_t(cy) * cells_x_ + cx].push_back(int(b));
    }
  }
  std::string Name() const override { return "cpu"; }

  Result<Frame> Render(const Camera& camera, const Light& light,
                       const RenderOptions& options) override {
    TOILE_RETURN_IF_ERROR(options.Validate());
    if (options.mode == RenderMode::kMesh) TOILE_RETURN_IF_ERROR(BuildMesh());
    Frame frame;
    frame.rgb = Image<float>(camera.width, camera.height, 3, 0.f);
    frame.coverage = Image<uint8_t>(camera.width, camera.height, 1, uint8_t(0));
    const std::vector<float> alphas = BoxAlphas(*copy_, camera, options.mode, options.blend);
    for (float a : alphas) {
      frame.boxes_drawn += a > 0;
      frame.boxes_opaque += a >= 1;
    }
    const Vector3f eye = camera.eye.cast<float>(), l = light.Direction().normalized().cast<float>();
    const Aabb area = detail::PlaneArea(*copy_, eye);
    const PixelRays rays = camera.Rays();
    tbb::parallel_for(
        tbb::blocked_range<int>(0, camera.height), [&](const tbb::blocked_range<int>& rows) {
          RTCIntersectContext context;
          rtcInitIntersectContext(&context);
          std::vector<int> candidates;
          const int ss = options.supersampling;
          const float weight = 1.f / float(ss * ss);
          for (int y = rows.begin(); y < rows.end(); ++y)
            for (int x = 0; x < camera.width; ++x) {
              Vector3f sum = Vector3f::Zero();
              bool any = false;
              for (int sy = 0; sy < ss; ++sy)
                for (int sx = 0; sx < ss; ++sx) {
                  const Vector3f d =
                      rays.Direction(x + (sx + 0.5) / ss - 0.5, y + (sy + 0.5) / ss - 0.5)
                          .cast<float>();
                  Vector3f colour = Vector3f::Zero();
                  bool covered = false;
                  switch (options.mode) {
                    case RenderMode::kMesh:
                      covered = Mesh(eye, d, l, context, colour);
                      break;
                    case RenderMode::kBump:
                      covered = Plane(eye, d, l, options, area, colour);
                      break;
                    case RenderMode::kRelief:
                      covered = Relief(eye, d, l, options, colour);
                      break;
                    case RenderMode::kHybrid:
                    case RenderMode::kAdaptive:
                      covered = Hybrid(eye, d, l, options, area, alphas, candidates, colour);
                      break;
                  }
                  if (!covered) continue;
                  any = true;
                  sum += colour * weight;
                }
              if (!any) continue;
              frame.coverage(x, y) = 255;
              for (int c = 0; c < 3; ++c) frame.rgb(x, y, c) = sum[c];
            }
        });
    return frame;
  }

  Result<double> TimeFrames(const Camera& camera, const Light& light, const RenderOptions& options,
                            int frames) override {
    if (options.mode == RenderMode::kMesh) TOILE_RETURN_IF_ERROR(BuildMesh());
    const auto start = std::chrono::steady_clock::now();
    for (int f = 0; f < frames; ++f) TOILE_RETURN_IF_ERROR(Render(camera, light, options));
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() /
           std::max(frames, 1);
  }

 private:
  // The bump plane: hit at the plane, shaded at the height the texture gives there.
  bool Plane(const Vector3f& o, const Vector3f& d, const Vector3f& l, const RenderOptions& options,
             const Aabb& area, Vector3f& colour) const {
    const float plane = copy_->manifest.bump_plane_mm;
    if (!(d.z() < 0) || !(o.z() > plane)) return false;
    const float t = (plane - o.z()) / d.z();
    const Vector3f hit = o + d * t;
    if (hit.x() < area.lo.x() || hit.y() < area.lo.y() || hit.x() > area.hi.x() ||
        hit.y() > area.hi.y())
      return false;
    Vector3f p;
    if (!detail::PlanePoint(textures_, o, d, t, options.parallax_iterations, p) ||
        !detail::InExtent(extent_, p))
      return false;
    colour = detail::Shade(textures_, p, o, l);
    return true;
  }

  bool Relief(const Vector3f& o, const Vector3f& d, const Vector3f& l, const RenderOptions& options,
              Vector3f& colour) const {
    float t_in, t_out, t_hit;
    if (!detail::RayBox(o, d, detail::WholeVolume(*copy_), t_in, t_out)) return false;
    if (!detail::ReliefSearch(textures_, o, d, t_in, t_out, options, t_hit)) return false;
    colour = detail::Shade(textures_, o + d * t_hit, o, l);
    return true;
  }

  // The boxes in list order, each hit in front of the last blended over it by its alpha
  // (depth-tested, premultiplied), then the plane under what they leave uncovered.
  bool Hybrid(const Vector3f& o, const Vector3f& d, const Vector3f& l, const RenderOptions& options,
              const Aabb& area, const std::vector<float>& alphas, std::vector<int>& candidates,
              Vector3f& colour) const {
    Vector3f boxes = Vector3f::Zero(), plane = Vector3f::Zero();
    float coverage = 0, depth = std::numeric_limits<float>::infinity();
    if (!copy_->boxes.empty() && d.z() < 0) {
      // The cells the ray crosses between the boxes' top and the lowest floor.
      const auto& m = copy_->manifest;
      const float t0 = std::max(0.f, (m.max_height_mm - o.z()) / d.z()),
                  t1 = (m.min_height_mm - o.z()) / d.z();
      if (t1 > 0) {
        const Vector3f a = o + d * t0, b = o + d * t1;
        auto cell_of = [&](float v, int count) {
          return std::clamp(int(std::floor((v / textures_.pitch + 0.5f) / float(cell_))), 0,
                            count - 1);
        };
        const int cx0 = cell_of(std::min(a.x(), b.x()), cells_x_),
                  cx1 = cell_of(std::max(a.x(), b.x()), cells_x_);
        const int cy0 = cell_of(std::min(a.y(), b.y()), cells_y_),
                  cy1 = cell_of(std::max(a.y(), b.y()), cells_y_);
        candidates.clear();
        for (int cy = cy0; cy <= cy1; ++cy)
          for (int cx = cx0; cx <= cx1; ++cx)
            for (int box : cells_[size_t(cy) * cells_x_ + cx])
              if (alphas[size_t(box)] > 0) candidates.push_back(box);
        std::sort(candidates.begin(), candidates.end());
        candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
        for (int box : candidates) {
          float t_in, t_out, t_hit;
          const auto volume =
              detail::BoxVolume(*copy_, copy_->boxes[size_t(box)], floors_[size_t(box)]);
          if (!detail::RayBox(o, d, volume, t_in, t_out)) continue;
          if (!detail::ReliefSearch(textures_, o, d, t_in, t_out, options, t_hit) ||
              !(t_hit < depth))
            continue;
          const float alpha = alphas[size_t(box)];
          Vector3f c = detail::Shade(textures_, o + d * t_hit, o, l);
          if (options.show_boxes) c = detail::BoxTint(c, alpha);
          boxes = alpha * c + (1 - alpha) * boxes;
          coverage = alpha + (1 - alpha) * coverage;
          depth = t_hit;
        }
      }
    }
    const bool plane_covered = coverage < 1 && Plane(o, d, l, options, area, plane);
    colour = plane_covered ? Vector3f(boxes + (1 - coverage) * plane) : boxes;
    return coverage > 0 || plane_covered;
  }

  bool Mesh(const Vector3f& o, const Vector3f& d, const Vector3f& l, RTCIntersectContext& context,
            Vector3f& colour) const {
    RTCRayHit rh{};
    rh.ray.org_x = o.x();
    rh.ray.org_y = o.y();
    rh.ray.org_z = o.z();
    rh.ray.dir_x = d.x();
    rh.ray.dir_y = d.y();
    rh.ray.dir_z = d.z();
    rh.ray.tnear = 0;
    rh.ray.tfar = std::numeric_limits<float>::infinity();
    rh.ray.mask = 0xFFFFFFFF;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(tracer_->scene(), &context, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    colour = detail::Shade(textures_, o + d * rh.ray.tfar, o, l);
    return true;
  }

  // The full heightfield, two triangles a quad split as the GL backend and the mesh export do.
  Status BuildMesh() {
    std::lock_guard lock(mesh_mutex_);
    if (tracer_) return Ok();
    const auto& m = copy_->manifest;
    TOILE_ASSIGN_OR_RETURN(RayScene tracer, RayScene::Create({.robust = false}));
    const std::vector<uint32_t> triangles = processing::GridTriangles(m.width, m.height);
    auto vertex = [&](int i, int j) {
      return Vector3f(float(i) * textures_.pitch, float(j) * textures_.pitch,
                      copy_->geometry(i, j, 0));
    };
    TOILE_RETURN_IF_ERROR(tracer.AttachGridTriangles(m.width, m.height, vertex, triangles));
    TOILE_RETURN_IF_ERROR(tracer.Commit("the copy's mesh"));
    tracer_ = std::move(tracer);
    return Ok();
  }

  std::shared_ptr<const DigitalCopy> copy_;
  detail::Textures textures_;
  Eigen::Vector2f extent_;
  int cell_ = 1, cells_x_ = 0, cells_y_ = 0;
  std::vector<float> floors_;            // each box's lowest height
  std::vector<std::vector<int>> cells_;  // the boxes over each cell
  std::mutex mesh_mutex_;
  std::optional<RayScene> tracer_;  // the mesh mode's, built on its first render
};

}  // namespace

Result<std::unique_ptr<Renderer>> MakeCpuRenderer(std::shared_ptr<const DigitalCopy> copy) {
  if (!copy) return MakeError(ErrorCode::kInvalidArgument, "no copy to render");
  TOILE_RETURN_IF_ERROR(processing::ValidateCopy(*copy));
  return std::unique_ptr<Renderer>(new CpuRenderer(std::move(copy)));
}

}  // namespace toile::render
