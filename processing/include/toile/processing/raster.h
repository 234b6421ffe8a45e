// Rasterising the triangles of a camera grid onto another regular grid (the heightfield's
// texels, the projector's pixels): each quad of neighbouring samples whose corners are all valid
// gives two triangles, a quad with one corner missing gives one.
#pragma once

#include <algorithm>
#include <cmath>

namespace toile::processing {

// Calls f(i, j, wa, wb, wc) for each point (i, j) of a w x h integer grid inside the triangle
// a, b, c (each a pointer to x, y in grid units, then whatever the caller interpolates), with its
// barycentric weights. Points on an edge go to both triangles that share it.
template <typename F>
void ForEachGridPointInTriangle(const float* a, const float* b, const float* c, int w, int h,
                                F&& f) {
  const float x0 = std::min({a[0], b[0], c[0]}), x1 = std::max({a[0], b[0], c[0]});
  const float y0 = std::min({a[1], b[1], c[1]}), y1 = std::max({a[1], b[1], c[1]});
  const int i0 = std::max(0, int(std::ceil(x0))), i1 = std::min(w - 1, int(std::floor(x1)));
  const int j0 = std::max(0, int(std::ceil(y0))), j1 = std::min(h - 1, int(std::floor(y1)));
  if (i0 > i1 || j0 > j1) return;
  const float d = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
  if (std::abs(d) < 1e-12f) return;
  constexpr float kEdge = -1e-5f;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const float wb = ((i - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (j - a[1])) / d;
      const float wc = ((b[0] - a[0]) * (j - a[1]) - (i - a[0]) * (b[1] - a[1])) / d;
      const float wa = 1 - wb - wc;
      if (wa < kEdge || wb < kEdge || wc < kEdge) continue;
      f(i, j, wa, wb, wc);
    }
}

// The triangles of the quad p00, p10, p01, p11 (x right, y down) over its valid corners.
template <typename F>
void ForEachQuadTriangle(const float* p00, const float* p10, const float* p01, const float* p11,
                         bool v00, bool v10, bool v01, bool v11, F&& triangle) {
  const int count = v00 + v10 + v01 + v11;
  if (count == 4) {
    triangle(p00, p10, p11);
    triangle(p00, p11, p01);
  } else if (count == 3) {
    if (!v00)
      triangle(p10, p11, p01);
    else if (!v10)
      triangle(p00, p11, p01);
    else if (!v01)
      triangle(p00, p10, p11);
    else
      triangle(p00, p10, p01);
  }
}

}  // namespace toile::processing
