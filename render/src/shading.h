// The maths every mode and both backends share, in float: texture look-ups as OpenGL's LINEAR
// filter with CLAMP_TO_EDGE does them, Lafortune shading in the texel's tangent frame, and the
// relief search (linear, then binary). gl_shaders.h holds the GLSL twin of each function: a
// change here is made there too.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "toile/core/lafortune.h"
#include "toile/render/renderer.h"

namespace toile::render::detail {

constexpr float kPiF = 3.14159265358979f;
// The lobe's largest value: a fitted lobe (C beyond 1, k in the hundreds) overflows a float away
// from the directions it was fitted on, and 0 x inf is NaN where rho_s is 0. The GL shader holds
// the same bound.
constexpr float kMaxLobeTerm = 1e4f;

// The copy's extent (its texel centres span [0, x] x [0, y], mm), in float as the shaders have it.
inline Eigen::Vector2f Extent(const DigitalCopy& copy) {
  const float p = float(copy.manifest.pitch_mm);
  return {float(copy.manifest.width - 1) * p, float(copy.manifest.height - 1) * p};
}
inline bool InExtent(const Eigen::Vector2f& extent, const Eigen::Vector3f& p) {
  return p.x() >= 0 && p.y() >= 0 && p.x() <= extent.x() && p.y() <= extent.y();
}

struct Textures {
  const DigitalCopy* copy = nullptr;
  int width = 0, height = 0;
  float pitch = 1;

  explicit Textures(const DigitalCopy& c)
      : copy(&c),
        width(c.manifest.width),
        height(c.manifest.height),
        pitch(float(c.manifest.pitch_mm)) {}

  // Bilinear at the copy-frame point (x, y) mm: texel coordinates x / pitch, clamped to the grid.
  void Sample(const Image<float>& image, float x, float y, float* out) const {
    const float u = std::clamp(x / pitch, 0.f, float(width - 1)),
                v = std::clamp(y / pitch, 0.f, float(height - 1));
    const int i0 = int(u), j0 = int(v);
    const int i1 = std::min(i0 + 1, width - 1), j1 = std::min(j0 + 1, height - 1);
    const float fu = u - float(i0), fv = v - float(j0);
    const auto view = image.view();
    const float *a = view.pixel(i0, j0), *b = view.pixel(i1, j0), *c = view.pixel(i0, j1),
                *d = view.pixel(i1, j1);
    for (int k = 0; k < image.channels(); ++k)
      out[k] = (a[k] * (1 - fu) + b[k] * fu) * (1 - fv) + (c[k] * (1 - fu) + d[k] * fu) * fv;
  }
  // The height of the triangulated heightfield at (x, y): each quad split along the diagonal
  // from (i, j) to (i + 1, j + 1), as the mesh mode's triangles, so that relief mapping and the
  // mesh intersect the same surface.
  float Height(float x, float y) const {
    const float u = std::clamp(x / pitch, 0.f, float(width - 1)),
                v = std::clamp(y / pitch, 0.f, float(height - 1));
    const int i = std::min(int(u), width - 2), j = std::min(int(v), height - 2);
    const float fu = u - float(i), fv = v - float(j);
    const auto g = copy->geometry.view();
    const float h00 = g(i, j, 0), h10 = g(i + 1, j, 0), h01 = g(i, j + 1, 0),
                h11 = g(i + 1, j + 1, 0);
    return fu >= fv ? h00 + fu * (h10 - h00) + fv * (h11 - h10)
                    : h00 + fv * (h01 - h00) + fu * (h11 - h01);
  }
};

// Radiance at the surface point `p` (its texture look-ups at p.x, p.y) seen from `eye`, lit from
// the unit direction `light` with irradiance pi.
inline Eigen::Vector3f Shade(const Textures& t, const Eigen::Vector3f& p,
                             const Eigen::Vector3f& eye, const Eigen::Vector3f& light) {
  float g[3], rd[3], rs[3], lobe[4];
  t.Sample(t.copy->geometry, p.x(), p.y(), g);
  t.Sample(t.copy->rho_d, p.x(), p.y(), rd);
  t.Sample(t.copy->rho_s, p.x(), p.y(), rs);
  t.Sample(t.copy->lobe, p.x(), p.y(), lobe);
  const Eigen::Vector3f n =
      Eigen::Vector3f(g[1], g[2], std::sqrt(std::max(0.f, 1 - g[1] * g[1] - g[2] * g[2])))
          .normalized();
  const float n_dot_l = n.dot(light);
  if (n_dot_l <= 0) return Eigen::Vector3f::Zero();
  const Eigen::Matrix3f frame = TangentFrame(n);
  const Eigen::Vector3f v = frame * (eye - p).normalized(), l = frame * light;
  const float term = std::min(
      LafortuneLobeTerm(lobe[0], lobe[1], lobe[2], lobe[3], v.data(), l.data()), kMaxLobeTerm);
  return Eigen::Vector3f(rd[0] + rs[0] * term, rd[1] + rs[1] * term, rd[2] + rs[2] * term) *
         (n_dot_l * kPiF);
}

// The bump plane's shading point for the ray that meets the plane at parameter t: moved along the
// ray to the height found there, up to `iterations` times or until it moves less than a tenth of a
// texel (parallax-corrected look-ups, on the bilinear heights: one texture fetch each), so that
// the relief is not seen displaced by its distance to the plane. False for a ray that meets the
// plane outside the copy and does not settle on it (it would smear the edge's texels outwards).
inline bool PlanePoint(const Textures& t, const Eigen::Vector3f& o, const Eigen::Vector3f& d,
                       float at, int iterations, Eigen::Vector3f& p) {
  p = o + d * at;
  const bool outside = !InExtent(Extent(*t.copy), p);
  bool settled = false;
  float g[3];
  for (int k = 0; k < iterations && !settled; ++k) {
    t.Sample(t.copy->geometry, p.x(), p.y(), g);
    const Eigen::Vector3f next = o + d * ((g[0] - o.z()) / d.z());
    settled = (next.head<2>() - p.head<2>()).norm() < 0.1f * t.pitch;
    p = next;
  }
  if (outside && !settled) return false;
  t.Sample(t.copy->geometry, p.x(), p.y(), g);
  p.z() = g[0];
  return true;
}

struct Aabb {
  Eigen::Vector3f lo, hi;
};

// The ray's parameters where it enters and leaves the box; false if it misses or t_out <= 0.
inline bool RayBox(const Eigen::Vector3f& o, const Eigen::Vector3f& d, const Aabb& box, float& t_in,
                   float& t_out) {
  t_in = 0;
  t_out = std::numeric_limits<float>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12f) {
      if (o[a] < box.lo[a] || o[a] > box.hi[a]) return false;
      continue;
    }
    float t0 = (box.lo[a] - o[a]) / d[a], t1 = (box.hi[a] - o[a]) / d[a];
    if (t0 > t1) std::swap(t0, t1);
    t_in = std::max(t_in, t0);
    t_out = std::min(t_out, t1);
  }
  return t_in < t_out;
}

// Relief mapping from t_in to t_out: the first point where the ray crosses the heightfield,
// refined by binary search. Steps per the ray's footprint in texels (RenderOptions). A ray that
// enters below the surface (through a side, under the sheet) hits where it comes out, as a ray
// against the mesh hits the sheet's underside: the heightfield has no side walls.
inline bool ReliefSearch(const Textures& t, const Eigen::Vector3f& o, const Eigen::Vector3f& d,
                         float t_in, float t_out, const RenderOptions& options, float& t_hit) {
  const float footprint = d.head<2>().norm() * (t_out - t_in) / t.pitch;
  const int steps = std::clamp(int(std::ceil(footprint / float(options.step_texels))),
                               options.min_linear_steps, options.max_linear_steps);
  const float dt = (t_out - t_in) / float(steps);
  auto below = [&](float s) {
    const Eigen::Vector3f p = o + d * s;
    return p.z() <= t.Height(p.x(), p.y());
  };
  const bool start = below(t_in);
  float previous = t_in;
  for (int s = 1; s <= steps; ++s) {
    const float current = t_in + dt * float(s);
    if (below(current) != start) {
      float lo = previous, hi = current;
      for (int b = 0; b < options.binary_steps; ++b) {
        const float mid = 0.5f * (lo + hi);
        (below(mid) != start ? hi : lo) = mid;
      }
      t_hit = 0.5f * (lo + hi);
      return true;
    }
    previous = current;
  }
  return false;
}

// Box b's volume: its footprint, from its floor to the copy's highest point. The floor is the
// lowest height under the footprint (bump plane at most): the search goes on below the plane, so
// that the feet of the strokes inside a box are not replaced by the plane's look-ups.
inline std::vector<float> BoxFloors(const DigitalCopy& copy) {
  std::vector<float> floors;
  const auto g = copy.geometry.view();
  for (const auto& box : copy.boxes) {
    float lo = copy.manifest.bump_plane_mm;
    for (int j = std::max(0, box.v - 1);
         j <= std::min(copy.manifest.height - 1, box.v + box.height); ++j)
      for (int i = std::max(0, box.u - 1);
           i <= std::min(copy.manifest.width - 1, box.u + box.width); ++i)
        lo = std::min(lo, g(i, j, 0));
    floors.push_back(lo);
  }
  return floors;
}
inline Aabb BoxVolume(const DigitalCopy& copy, const processing::ReliefBox& box, float floor) {
  const float p = float(copy.manifest.pitch_mm);
  const Eigen::Vector2f extent = Extent(copy);
  return {Eigen::Vector3f(std::max(0.f, (float(box.u) - 0.5f) * p),
                          std::max(0.f, (float(box.v) - 0.5f) * p), floor),
          Eigen::Vector3f(std::min(extent.x(), (float(box.u + box.width) - 0.5f) * p),
                          std::min(extent.y(), (float(box.v + box.height) - 0.5f) * p),
                          copy.manifest.max_height_mm)};
}
// Where the plane is drawn: past the copy's edges by as far as a corrected look-up can move,
// (max - min height) x the tangent of the steepest ray that meets the copy from `eye`.
inline Aabb PlaneArea(const DigitalCopy& copy, const Eigen::Vector3f& eye) {
  const auto& m = copy.manifest;
  const Eigen::Vector2f extent = Extent(copy);
  const float relief = m.max_height_mm - m.min_height_mm, cap = 3 * relief;
  float reach = 0;
  for (float x : {0.f, extent.x()})
    for (float y : {0.f, extent.y()})
      reach = std::max(reach, Eigen::Vector2f(x - eye.x(), y - eye.y()).norm());
  const float above = eye.z() - m.bump_plane_mm;
  const float margin =
      std::min(cap, above > 0 ? relief * (reach + cap) / above : cap) + float(m.pitch_mm);
  return {Eigen::Vector3f(-margin, -margin, m.bump_plane_mm),
          Eigen::Vector3f(extent.x() + margin, extent.y() + margin, m.bump_plane_mm)};
}

// Relief mode's volume: the whole copy, from its lowest to its highest point (never flat).
inline Aabb WholeVolume(const DigitalCopy& copy) {
  const Eigen::Vector2f extent = Extent(copy);
  return {Eigen::Vector3f(0, 0, copy.manifest.min_height_mm),
          Eigen::Vector3f(extent.x(), extent.y(), copy.manifest.max_height_mm + 1e-4f)};
}

// show_boxes: green (alpha 0) to red (alpha 1), mixed in at 35 %.
inline Eigen::Vector3f BoxTint(const Eigen::Vector3f& colour, float alpha) {
  return colour * 0.65f + Eigen::Vector3f(alpha, 1 - alpha, 0.f) * 0.35f;
}

}  // namespace toile::render::detail
