#include "toile/processing/reflectance/visibility.h"

#include <cmath>
#include <vector>

#include "toile/core/ray_scene.h"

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
  RayScene tracer;
  size_t triangles = 0;
  bool surroundings = false;

  // One quad per grid cell, vertex (i, j) at (origin + (i, j) * pitch, z).
  void Attach(const Heightfield& hf, const std::vector<float>& z, unsigned mask) {
    const int w = hf.width(), h = hf.height_texels();
    if (w < 2 || h < 2) return;
    tracer.AttachGrid(
        w, h,
        [&](int i, int j) {
          const Eigen::Vector2d uv = hf.TexelToCanvas(i, j);
          return Eigen::Vector3f(float(uv.x()), float(uv.y()), z[size_t(j) * w + i]);
        },
        mask);
    triangles += 2 * size_t(w - 1) * (h - 1);
  }
};

Occluders::Occluders(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Occluders::Occluders(Occluders&&) noexcept = default;
Occluders& Occluders::operator=(Occluders&&) noexcept = default;
Occluders::~Occluders() = default;

Result<Occluders> Occluders::Build(const Heightfield& canvas, const Heightfield* surroundings) {
  TOILE_ASSIGN_OR_RETURN(RayScene tracer, RayScene::Create({}));
  auto impl = std::make_unique<Impl>(std::move(tracer));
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
  TOILE_RETURN_IF_ERROR(impl->tracer.Commit("the relief"));
  return Occluders(std::move(impl));
}

bool Occluders::Occluded(const Eigen::Vector3f& from, const Eigen::Vector3f& to,
                         bool canvas_only) const {
  return impl_->tracer.Occluded(from, to, kClearanceMm,
                                canvas_only ? kCanvasMask : kCanvasMask | kSurroundingsMask);
}

void Occluders::OccludedToward(std::span<const Eigen::Vector3f> from, const Eigen::Vector3f& to,
                               bool canvas_only, std::span<uint8_t> hidden) const {
  impl_->tracer.OccludedToward(from, to, kClearanceMm,
                               canvas_only ? kCanvasMask : kCanvasMask | kSurroundingsMask, hidden);
}

size_t Occluders::triangles() const { return impl_->triangles; }
bool Occluders::has_surroundings() const { return impl_->surroundings; }

}  // namespace toile::processing
