#include "toile/processing/reflectance/visibility.h"

#include <embree3/rtcore.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <vector>

namespace toile::processing {
namespace {

constexpr unsigned kCanvasMask = 1, kSurroundingsMask = 2;

// Heights with every hole filled, layer by layer from its edge, with the highest neighbour
// already known; a grid with no valid texel is all 0.
std::vector<float> FilledHeights(const Heightfield& hf) {
  const int w = hf.width(), h = hf.height_texels();
  std::vector<float> z(size_t(w) * h, NAN);
  std::vector<int> frontier;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (hf.valid(i, j) && std::isfinite(hf.height(i, j))) z[size_t(j) * w + i] = hf.height(i, j);
  auto known = [&](int i, int j) {
    return i >= 0 && j >= 0 && i < w && j < h && std::isfinite(z[size_t(j) * w + i]);
  };
  auto beside_known = [&](int i, int j) {
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di)
        if (known(i + di, j + dj)) return true;
    return false;
  };
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (!known(i, j) && beside_known(i, j)) frontier.push_back(j * w + i);
  if (frontier.empty()) {
    for (float& v : z)
      if (!std::isfinite(v)) v = 0;
    return z;
  }
  std::vector<uint8_t> queued(z.size(), 0);
  for (int p : frontier) queued[size_t(p)] = 1;
  while (!frontier.empty()) {
    std::vector<float> value(frontier.size());
    for (size_t n = 0; n < frontier.size(); ++n) {
      const int i = frontier[n] % w, j = frontier[n] / w;
      float best = -INFINITY;
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di)
          if (known(i + di, j + dj)) best = std::max(best, z[size_t(j + dj) * w + i + di]);
      value[n] = best;
    }
    std::vector<int> next;
    for (size_t n = 0; n < frontier.size(); ++n) z[size_t(frontier[n])] = value[n];
    for (int p : frontier) {
      const int i = p % w, j = p / w;
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          const int ii = i + di, jj = j + dj;
          if (ii < 0 || jj < 0 || ii >= w || jj >= h) continue;
          const size_t q = size_t(jj) * w + ii;
          if (std::isfinite(z[q]) || queued[q]) continue;
          queued[q] = 1;
          next.push_back(int(q));
        }
    }
    frontier = std::move(next);
  }
  return z;
}

}  // namespace

struct Occluders::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  size_t triangles = 0;
  bool surroundings = false;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  // One quad per grid cell, vertex (i, j) at (origin + (i, j) * pitch, z).
  void Attach(const Heightfield& hf, const std::vector<float>& z, unsigned mask) {
    const int w = hf.width(), h = hf.height_texels();
    if (w < 2 || h < 2) return;
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_QUAD);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), size_t(w) * h));
    const size_t cells = size_t(w - 1) * (h - 1);
    auto* index = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, 4 * sizeof(unsigned), cells));
    tbb::parallel_for(0, h, [&](int j) {
      for (int i = 0; i < w; ++i) {
        const Eigen::Vector2d uv = hf.TexelToCanvas(i, j);
        float* out = v + 3 * (size_t(j) * w + i);
        out[0] = float(uv.x());
        out[1] = float(uv.y());
        out[2] = z[size_t(j) * w + i];
        if (i + 1 < w && j + 1 < h) {
          unsigned* quad = index + 4 * (size_t(j) * (w - 1) + i);
          const unsigned base = unsigned(j * w + i);
          quad[0] = base;
          quad[1] = base + 1;
          quad[2] = base + 1 + unsigned(w);
          quad[3] = base + unsigned(w);
        }
      }
    });
    rtcSetGeometryMask(geom, mask);
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    triangles += 2 * cells;
  }
};

Occluders::Occluders(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Occluders::Occluders(Occluders&&) noexcept = default;
Occluders& Occluders::operator=(Occluders&&) noexcept = default;
Occluders::~Occluders() = default;

Result<Occluders> Occluders::Build(const Heightfield& canvas, const Heightfield* surroundings) {
  auto impl = std::make_unique<Impl>();
  impl->device = rtcNewDevice("verbose=0");
  if (!impl->device) {
    return MakeError(ErrorCode::kInternal, "Embree: rtcNewDevice failed (error {})",
                     int(rtcGetDeviceError(nullptr)));
  }
  impl->scene = rtcNewScene(impl->device);
  rtcSetSceneFlags(impl->scene, RTC_SCENE_FLAG_ROBUST);  // no ray through a shared edge
  const std::vector<float> canvas_z = FilledHeights(canvas);
  impl->Attach(canvas, canvas_z, kCanvasMask);
  if (surroundings && surroundings->width() >= 2) {
    std::vector<float> z = FilledHeights(*surroundings);
    // Where the canvas was measured its own finer mesh is the surface: the surroundings sink
    // below it there.
    const int w = surroundings->width();
    for (int j = 0; j < surroundings->height_texels(); ++j)
      for (int i = 0; i < w; ++i) {
        const Eigen::Vector2d uv = surroundings->TexelToCanvas(i, j);
        const int ci = int(std::lround((uv.x() - canvas.origin_u_mm) / canvas.pitch_mm));
        const int cj = int(std::lround((uv.y() - canvas.origin_v_mm) / canvas.pitch_mm));
        if (ci < 0 || cj < 0 || ci >= canvas.width() || cj >= canvas.height_texels() ||
            !canvas.valid(ci, cj))
          continue;
        float& s = z[size_t(j) * w + i];
        s = std::min(s, canvas_z[size_t(cj) * canvas.width() + ci] - 1.0f);
      }
    impl->Attach(*surroundings, z, kSurroundingsMask);
    impl->surroundings = true;
  }
  rtcCommitScene(impl->scene);
  if (RTCError e = rtcGetDeviceError(impl->device); e != RTC_ERROR_NONE)
    return MakeError(ErrorCode::kInternal, "Embree failed to build the relief (error {})", int(e));
  return Occluders(std::move(impl));
}

bool Occluders::Occluded(const Eigen::Vector3f& from, const Eigen::Vector3f& to,
                         bool canvas_only) const {
  const Eigen::Vector3f d = to - from;
  const float length = d.norm();
  if (!(length > kClearanceMm)) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray{};
  ray.org_x = from.x();
  ray.org_y = from.y();
  ray.org_z = from.z();
  ray.dir_x = d.x() / length;
  ray.dir_y = d.y() / length;
  ray.dir_z = d.z() / length;
  ray.tnear = kClearanceMm;
  ray.tfar = length * (1 - 1e-5f);
  ray.mask = canvas_only ? kCanvasMask : kCanvasMask | kSurroundingsMask;
  rtcOccluded1(impl_->scene, &context, &ray);
  return ray.tfar < 0;
}

size_t Occluders::triangles() const { return impl_->triangles; }
bool Occluders::has_surroundings() const { return impl_->surroundings; }

}  // namespace toile::processing
