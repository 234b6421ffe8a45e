#include "toile/processing/heightfield/heightfield.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <deque>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "toile/core/files.h"
#include "toile/core/heightfield.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/processing/raster.h"

namespace toile::processing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr int kFourNeighbours[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};

// A plane through `centre` with axes X, Y in it and Z its normal, towards the camera.
struct Frame {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // columns X, Y, Z
  size_t points = 0;

  Eigen::Vector3d Local(const float* p) const {
    return axes.transpose() * (Eigen::Vector3d(p[0], p[1], p[2]) - centre);
  }
  double Height(const float* p) const {
    return axes.col(2).dot(Eigen::Vector3d(p[0], p[1], p[2]) - centre);
  }
  Rigid3<frame::Canvas, frame::Camera> CanvasFromCamera() const {
    return Rigid3<frame::Canvas, frame::Camera>(Eigen::Matrix3d(axes.transpose()),
                                                -(axes.transpose() * centre));
  }
};

// PCA of the valid map points that `keep(x, y)` selects. The axes are the dispersion axes, Z
// the least (the normal) turned towards the camera, X the greatest turned along the camera's
// x; where the two in-plane spreads are nearly equal (a square canvas) their axes are
// arbitrary, and X is the camera's x axis projected on the plane.
template <typename Keep>
Frame Pca(const Map3D& map, Keep keep) {
  // Sums relative to a reference point (the first kept one), for precision; rows summed in a
  // fixed order of blocks, so that a rerun gives the same frame to the bit.
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();
  for (int y = 0, found = 0; y < map.height() && !found; ++y)
    for (int x = 0; x < map.width() && !found; ++x)
      if (map.valid(x, y) && keep(x, y)) {
        const float* p = map.xyz.view().pixel(x, y);
        reference = Eigen::Vector3d(p[0], p[1], p[2]);
        found = 1;
      }
  struct Sums {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
    size_t n = 0;
  };
  const Sums total = tbb::parallel_deterministic_reduce(
      tbb::blocked_range<int>(0, map.height(), 16), Sums{},
      [&](const tbb::blocked_range<int>& rows, Sums s) {
        for (int y = rows.begin(); y < rows.end(); ++y)
          for (int x = 0; x < map.width(); ++x) {
            if (!map.valid(x, y) || !keep(x, y)) continue;
            const float* p = map.xyz.view().pixel(x, y);
            const Eigen::Vector3d d = Eigen::Vector3d(p[0], p[1], p[2]) - reference;
            s.sum += d;
            s.outer += d * d.transpose();
            ++s.n;
          }
        return s;
      },
      [](Sums a, const Sums& b) {
        a.sum += b.sum;
        a.outer += b.outer;
        a.n += b.n;
        return a;
      });
  const Eigen::Vector3d& sum = total.sum;
  const Eigen::Matrix3d& outer = total.outer;
  const size_t n = total.n;
  Frame f;
  f.points = n;
  if (n < 3) return f;
  const Eigen::Vector3d mean = sum / double(n);
  const Eigen::Matrix3d covariance = outer / double(n) - mean * mean.transpose();
  f.centre = reference + mean;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  const Eigen::Vector3d& values = solver.eigenvalues();  // ascending
  Eigen::Vector3d z = solver.eigenvectors().col(0);
  if (z.dot(-f.centre) < 0) z = -z;
  Eigen::Vector3d x = solver.eigenvectors().col(2);
  if (values(2) < 1.05 * values(1)) x = Eigen::Vector3d::UnitX() - z * z.x();
  x = (x - z * z.dot(x)).normalized();
  if (x.x() < 0) x = -x;
  f.axes.col(0) = x;
  f.axes.col(1) = z.cross(x);
  f.axes.col(2) = z;
  return f;
}

// Sobel magnitude of `heights` (mm per pixel, normalised so that a ramp of slope s gives s); a
// missing neighbour takes the centre's height, so that a lone hole is no barrier. NaN where the
// centre is missing.
Image<float> SobelMagnitude(const Image<float>& heights) {
  const int w = heights.width(), h = heights.height();
  Image<float> out(w, h, 1, kNaN);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      const float c = heights(x, y);
      if (!std::isfinite(c)) continue;
      auto at = [&](int dx, int dy) {
        const int xx = std::clamp(x + dx, 0, w - 1), yy = std::clamp(y + dy, 0, h - 1);
        const float v = heights(xx, yy);
        return std::isfinite(v) ? v : c;
      };
      const float gx =
          (at(1, -1) + 2 * at(1, 0) + at(1, 1)) - (at(-1, -1) + 2 * at(-1, 0) + at(-1, 1));
      const float gy =
          (at(-1, 1) + 2 * at(0, 1) + at(1, 1)) - (at(-1, -1) + 2 * at(0, -1) + at(1, -1));
      out(x, y) = std::sqrt(gx * gx + gy * gy) / 8;
    }
  });
  return out;
}

// The nearest pixel to `from` (in rings of growing size) where `ok` holds.
template <typename Ok>
std::optional<Eigen::Vector2i> NearestWhere(int w, int h, Eigen::Vector2i from, Ok ok) {
  if (ok(from.x(), from.y())) return from;
  const int reach = std::max(w, h);
  for (int r = 1; r < reach; ++r) {
    std::optional<Eigen::Vector2i> best;
    double best_d = 1e300;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        if (std::max(std::abs(dx), std::abs(dy)) != r) continue;
        const int x = from.x() + dx, y = from.y() + dy;
        if (x < 0 || y < 0 || x >= w || y >= h || !ok(x, y)) continue;
        const double d = double(dx) * dx + double(dy) * dy;
        if (d < best_d) {
          best_d = d;
          best = Eigen::Vector2i(x, y);
        }
      }
    if (best) return best;
  }
  return std::nullopt;
}

// 4-connected flood fill from `seed` over the pixels where `ok` holds; marks 255 in `out`.
template <typename Ok>
size_t FloodFill(Image<uint8_t>& out, Eigen::Vector2i seed, Ok ok) {
  const int w = out.width(), h = out.height();
  std::deque<Eigen::Vector2i> queue{seed};
  out(seed.x(), seed.y()) = 255;
  size_t n = 0;
  while (!queue.empty()) {
    const Eigen::Vector2i p = queue.front();
    queue.pop_front();
    ++n;
    for (const auto& s : kFourNeighbours) {
      const int x = p.x() + s[0], y = p.y() + s[1];
      if (x < 0 || y < 0 || x >= w || y >= h || out(x, y) || !ok(x, y)) continue;
      out(x, y) = 255;
      queue.emplace_back(x, y);
    }
  }
  return n;
}

// The region with its holes: everything that the image border, or a pixel of `outside_seeds`,
// cannot reach without crossing it.
Image<uint8_t> FillHoles(const Image<uint8_t>& region, const Image<uint8_t>& outside_seeds) {
  const int w = region.width(), h = region.height();
  Image<uint8_t> outside(w, h, 1, uint8_t(0));
  auto free = [&](int x, int y) { return region(x, y) == 0; };
  for (int x = 0; x < w; ++x)
    for (int y : {0, h - 1})
      if (free(x, y) && !outside(x, y)) FloodFill(outside, {x, y}, free);
  for (int y = 0; y < h; ++y)
    for (int x : {0, w - 1})
      if (free(x, y) && !outside(x, y)) FloodFill(outside, {x, y}, free);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (outside_seeds(x, y) && free(x, y) && !outside(x, y)) FloodFill(outside, {x, y}, free);
  Image<uint8_t> filled(w, h, 1, uint8_t(0));
  for (size_t i = 0; i < filled.size(); ++i) filled.values()[i] = outside.values()[i] ? 0 : 255;
  return filled;
}

// The commonest height (5 um bins) of the canvas points: the bare or thinly painted canvas.
double CommonestHeight(const Map3D& map, const Image<uint8_t>& mask, const Frame& f) {
  // A regular subsample of at most about a million points is plenty for a histogram.
  const size_t pixels = size_t(map.width()) * map.height();
  const int stride = std::max(1, int(std::sqrt(double(pixels) / 1e6)));
  std::vector<float> heights;
  for (int y = 0; y < map.height(); y += stride)
    for (int x = 0; x < map.width(); x += stride)
      if (mask(x, y) && map.valid(x, y))
        heights.push_back(float(f.Height(map.xyz.view().pixel(x, y))));
  if (heights.empty()) return 0;
  std::nth_element(heights.begin(), heights.begin() + heights.size() / 100, heights.end());
  const float lo = heights[heights.size() / 100];
  std::nth_element(heights.begin(), heights.begin() + heights.size() * 99 / 100, heights.end());
  const float hi = heights[heights.size() * 99 / 100];
  constexpr double kBin = 0.005;
  const int bins = std::max(1, int(std::ceil((hi - lo) / kBin)) + 1);
  std::vector<int> count(bins, 0);
  for (float v : heights)
    if (v >= lo && v <= hi) ++count[std::min(bins - 1, int((v - lo) / kBin))];
  // Smoothed over three bins against noise.
  int best = 0;
  long best_count = -1;
  for (int b = 0; b < bins; ++b) {
    const long c = long(count[b]) + (b > 0 ? count[b - 1] : 0) + (b + 1 < bins ? count[b + 1] : 0);
    if (c > best_count) {
      best_count = c;
      best = b;
    }
  }
  return lo + (best + 0.5) * kBin;
}

// The median spacing of horizontally neighbouring canvas points, in the canvas plane.
double NativePitch(const Map3D& map, const Image<uint8_t>& mask, const Frame& f) {
  std::vector<double> spacing;
  for (int y = 0; y < map.height(); y += 3)
    for (int x = 0; x + 1 < map.width(); x += 3) {
      if (!mask(x, y) || !mask(x + 1, y) || !map.valid(x, y) || !map.valid(x + 1, y)) continue;
      const Eigen::Vector3d a = f.Local(map.xyz.view().pixel(x, y)),
                            b = f.Local(map.xyz.view().pixel(x + 1, y));
      spacing.push_back((a - b).head<2>().norm());
    }
  if (spacing.empty()) return 0;
  std::nth_element(spacing.begin(), spacing.begin() + spacing.size() / 2, spacing.end());
  return spacing[spacing.size() / 2];
}

// Resamples the canvas points onto hf's grid (tw x th texels at its pitch and origin): each quad
// of the camera grid whose corners are canvas points gives two triangles, rasterised at the
// texel centres; where several cover a texel the highest (the one the camera sees) wins. A
// triangle with an edge longer than `max_edge_mm` in the plane spans relief the camera did not
// see (behind a stroke, on a flank turned away): its texels stay invalid.
void Rasterise(const Map3D& map, const Image<uint8_t>& mask, const Frame& f, int tw, int th,
               double max_edge_mm, Heightfield& hf) {
  const float max_edge2 = float(std::pow(max_edge_mm / hf.pitch_mm, 2));
  const int w = map.width(), h = map.height();
  // Texel coordinates and height of the camera pixels of rows [y0, y1], NaN off the canvas;
  // made block by block (a whole map's worth, 12 bytes a pixel, costs more to first touch than
  // to compute).
  auto local_rows = [&](int y0, int y1, std::vector<float>& local) {
    local.assign(size_t(y1 - y0 + 1) * w * 3, kNaN);
    for (int y = y0; y <= y1; ++y)
      for (int x = 0; x < w; ++x) {
        if (!mask(x, y) || !map.valid(x, y)) continue;
        const Eigen::Vector3d q = f.Local(map.xyz.view().pixel(x, y));
        float* o = local.data() + (size_t(y - y0) * w + x) * 3;
        o[0] = float((q.x() - hf.origin_u_mm) / hf.pitch_mm);
        o[1] = float((q.y() - hf.origin_v_mm) / hf.pitch_mm);
        o[2] = float(q.z());
      }
  };
  std::vector<float> best(size_t(tw) * th, -std::numeric_limits<float>::infinity());
  auto length2 = [](const float* p, const float* q) {
    return (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]);
  };
  auto raster = [&](const float* a, const float* b, const float* c) {
    if (std::max({length2(a, b), length2(b, c), length2(a, c)}) > max_edge2)
      return;  // across what the camera did not see
    ForEachGridPointInTriangle(a, b, c, tw, th, [&](int i, int j, float wa, float wb, float wc) {
      const float z = wa * a[2] + wb * b[2] + wc * c[2];
      std::atomic_ref<float> slot(best[size_t(j) * tw + i]);
      float current = slot.load(std::memory_order_relaxed);
      while (z > current && !slot.compare_exchange_weak(current, z, std::memory_order_relaxed)) {
      }
    });
  };
  tbb::parallel_for(
      tbb::blocked_range<int>(0, h - 1, 16), [&](const tbb::blocked_range<int>& rows) {
        std::vector<float> local;
        local_rows(rows.begin(), rows.end(), local);  // the quads' second row included
        auto at = [&](int x, int y) {
          return local.data() + (size_t(y - rows.begin()) * w + x) * 3;
        };
        for (int y = rows.begin(); y < rows.end(); ++y)
          for (int x = 0; x + 1 < w; ++x) {
            const float* p00 = at(x, y);
            const float* p10 = at(x + 1, y);
            const float* p01 = at(x, y + 1);
            const float* p11 = at(x + 1, y + 1);
            ForEachQuadTriangle(p00, p10, p01, p11, std::isfinite(p00[2]), std::isfinite(p10[2]),
                                std::isfinite(p01[2]), std::isfinite(p11[2]), raster);
          }
      });
  hf.height = Image<float>(tw, th, 1, kNaN);
  hf.valid = Image<uint8_t>(tw, th, 1, uint8_t(0));
  float top = -std::numeric_limits<float>::infinity();
  for (int j = 0; j < th; ++j)
    for (int i = 0; i < tw; ++i) {
      const float z = best[size_t(j) * tw + i];
      if (!std::isfinite(z)) continue;
      hf.height(i, j) = z;
      hf.valid(i, j) = 255;
      top = std::max(top, z);
    }
  hf.max_height_mm = std::isfinite(top) ? top : 0.f;
}

// The grid at hf's pitch over the points `keep(x, y)` selects: sets hf's origin, returns its
// width and height in texels.
template <typename Keep>
std::pair<int, int> GridOver(const Map3D& map, const Frame& f, Keep keep, Heightfield& hf) {
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x)
      if (keep(x, y)) {
        const Eigen::Vector3d q = f.Local(map.xyz.view().pixel(x, y));
        u0 = std::min(u0, q.x());
        u1 = std::max(u1, q.x());
        v0 = std::min(v0, q.y());
        v1 = std::max(v1, q.y());
      }
  hf.origin_u_mm = std::floor(u0 / hf.pitch_mm) * hf.pitch_mm;
  hf.origin_v_mm = std::floor(v0 / hf.pitch_mm) * hf.pitch_mm;
  return {int(std::ceil((u1 - hf.origin_u_mm) / hf.pitch_mm)) + 1,
          int(std::ceil((v1 - hf.origin_v_mm) / hf.pitch_mm)) + 1};
}

std::string MatrixText(const Eigen::Matrix4d& m) {
  std::ostringstream s;
  s.precision(17);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) s << (r || c ? " " : "") << m(r, c);
  return s.str();
}

// One growing of the canvas in `f`: heights along its normal, their Sobel, the canvas's level
// (the commonest height in the middle of the map: a painting is scanned centred), and the
// region that grows from the pixel nearest `centre` through what is smooth and within the
// paint's reach of that level; and the foot of the frame's wall, which that climbs (a wall seen
// at a grazing angle is a gentle ramp on the camera grid), for the caller to cut off once the
// region's holes are filled (cut before, the paint's own slopes near the frame would wall off
// the canvas beyond them); and the candidates for the region's edge: the Sobel of a canvas
// pixel beside the frame's step straddles the step, so the growing stops a pixel short, and the
// caller grows the region back onto the candidates (within reach of the level, not the wall's
// foot). Fills out.first_heights, gradient and seed.
Result<Image<uint8_t>> GrowCanvas(const Map3D& map, const Frame& f, const CanvasOptions& options,
                                  const Eigen::Vector2i& centre, CanvasExtraction& out,
                                  size_t& grown, Image<uint8_t>& wall_foot,
                                  Image<uint8_t>& candidates) {
  const int w = map.width(), h = map.height();
  out.first_heights = Image<float>(w, h, 1, kNaN);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x)
      if (map.valid(x, y)) out.first_heights(x, y) = float(f.Height(map.xyz.view().pixel(x, y)));
  });
  out.gradient = SobelMagnitude(out.first_heights);
  Image<uint8_t> middle(w, h, 1, uint8_t(0));
  for (int y = h / 4; y < h - h / 4; ++y)
    for (int x = w / 4; x < w - w / 4; ++x) middle(x, y) = 255;
  const double level = CommonestHeight(map, middle, f);
  // What stands further from the level than paint can is frame or wall.
  const Image<float>& hh = out.first_heights;
  auto beyond = [&](int x, int y) {
    return std::isfinite(hh(x, y)) && std::abs(hh(x, y) - level) > options.max_relief_mm;
  };
  // A pixel on a slope: on both sides along some axis (a canvas pixel beside the frame's step
  // is on one side only; a missing neighbour says nothing, the other side decides).
  const float wall_slope = float(options.max_wall_slope);
  Image<uint8_t> sloped(w, h, 1, uint8_t(0));
  tbb::parallel_for(1, h - 1, [&](int y) {
    for (int x = 1; x < w - 1; ++x) {
      const float c = hh(x, y);
      if (!std::isfinite(c) || beyond(x, y)) continue;
      constexpr float kNone = std::numeric_limits<float>::infinity();
      // With both neighbours of an axis missing (the decoder refuses rows of a wall's ramp),
      // the next ones on both sides say it: half their differences.
      auto side = [&](float v) { return std::isfinite(v) ? std::abs(v - c) : kNone; };
      auto axis = [&](int dx, int dy) {
        const float near = std::min(side(hh(x + dx, y + dy)), side(hh(x - dx, y - dy)));
        if (near != kNone || x < 2 || y < 2 || x + 2 >= w || y + 2 >= h) return near;
        return std::min(side(hh(x + 2 * dx, y + 2 * dy)), side(hh(x - 2 * dx, y - 2 * dy))) / 2;
      };
      const float along_x = axis(1, 0), along_y = axis(0, 1);
      const float slope =
          std::max(along_x == kNone ? 0.f : along_x, along_y == kNone ? 0.f : along_y);
      if (slope > wall_slope) sloped(x, y) = 255;
    }
  });
  // The wall's foot: the sloped pixels joined to what stands beyond the paint's reach by a
  // chain of sloped pixels that goes down towards the canvas's level all the way (paint near
  // the frame is parted from it by flat canvas; paint against it goes up and down).
  wall_foot = Image<uint8_t>(w, h, 1, uint8_t(0));
  {
    tbb::parallel_for(1, h - 1, [&](int y) {
      for (int x = 1; x < w - 1; ++x) {
        if (!sloped(x, y)) continue;
        bool touches = false;  // within two pixels: across a refused row
        for (int dy = -2; dy <= 2 && !touches; ++dy)
          for (int dx = -2; dx <= 2 && !touches; ++dx) {
            const int xx = x + dx, yy = y + dy;
            touches = xx >= 0 && yy >= 0 && xx < w && yy < h && beyond(xx, yy);
          }
        if (touches) wall_foot(x, y) = 255;
      }
    });
    std::deque<Eigen::Vector2i> queue;
    for (int y = 1; y < h - 1; ++y)
      for (int x = 1; x < w - 1; ++x)
        if (wall_foot(x, y)) queue.emplace_back(x, y);
    while (!queue.empty()) {
      const Eigen::Vector2i p = queue.front();
      queue.pop_front();
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = p.x() + dx, y = p.y() + dy;
          if (x < 0 || y < 0 || x >= w || y >= h || wall_foot(x, y) || !sloped(x, y)) continue;
          if (!(std::abs(hh(x, y) - level) < std::abs(hh(p.x(), p.y()) - level)))
            continue;  // down the ramp only
          wall_foot(x, y) = 255;
          queue.emplace_back(x, y);
        }
    }
  }
  candidates = Image<uint8_t>(w, h, 1, uint8_t(0));
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      const float v = hh(x, y);
      candidates(x, y) =
          std::isfinite(v) && std::abs(v - level) <= options.max_relief_mm && !wall_foot(x, y) ? 255
                                                                                               : 0;
    }
  });
  // A step of height s gives a normalised Sobel of s / 2 at the pixels beside it.
  const float limit = float(options.max_step_mm / 2);
  auto growable = [&](int x, int y) {
    const float g = out.gradient(x, y);  // NaN where invalid: not growable
    return g <= limit && std::abs(out.first_heights(x, y) - level) <= options.max_relief_mm;
  };
  auto seed = NearestWhere(w, h, centre, growable);
  if (!seed)
    return MakeError(ErrorCode::kInvalidArgument,
                     "the 3D map has no smooth valid region to grow a canvas from");
  out.seed = *seed;
  Image<uint8_t> region(w, h, 1, uint8_t(0));
  grown = FloodFill(region, *seed, growable);
  return region;
}

// The canvas mask from the grown region: its holes filled, the wall's foot cut off, the pixel
// before a wall that already rises from the canvas cut off too, and the region grown back (two
// pixels at most) onto the candidates that continue it without a slope, since the Sobel of the
// last canvas pixels straddles the frame's step.
Image<uint8_t> CanvasMask(const Image<uint8_t>& region, const Image<uint8_t>& wall_foot,
                          const Image<uint8_t>& candidates, const Image<float>& heights,
                          const CanvasOptions& options) {
  const int w = region.width(), h = region.height();
  // The wall's foot out first, so that holes opening onto it (the decoder's refused pixels at
  // the frame's edge) are not taken for the canvas's.
  Image<uint8_t> trimmed = region.Clone();
  for (size_t i = 0; i < trimmed.size(); ++i)
    trimmed.values()[i] = wall_foot.values()[i] ? 0 : trimmed.values()[i];
  Image<uint8_t> mask = FillHoles(trimmed, wall_foot);
  const float continuity = float(options.max_wall_slope);
  for (int step = 0; step < 2; ++step) {
    const Image<uint8_t> before = mask.Clone();
    for (int y = 1; y < h - 1; ++y)
      for (int x = 1; x < w - 1; ++x) {
        if (before(x, y) || !candidates(x, y)) continue;
        for (const auto& d : kFourNeighbours) {
          const int px = x + d[0], py = y + d[1];
          if (before(px, py) && std::abs(heights(px, py) - heights(x, y)) <= continuity) {
            mask(x, y) = 255;
            break;
          }
        }
      }
  }
  const Image<uint8_t> before = mask.Clone();
  const float rise = float(options.edge_rise_mm);
  for (int y = 1; y < h - 1; ++y)
    for (int x = 1; x < w - 1; ++x) {
      if (!before(x, y)) continue;
      for (const auto& d : kFourNeighbours) {
        const int wx = x + d[0], wy = y + d[1], bx = x - d[0], by = y - d[1];
        if (wall_foot(wx, wy) && before(bx, by) && heights(x, y) - heights(bx, by) > rise) {
          mask(x, y) = 0;
          break;
        }
      }
    }
  return mask;
}

// The extent of the valid texels along the grid's axes, in mm.
std::array<double, 2> ValidExtentMm(const Heightfield& hf) {
  int x0 = hf.width(), x1 = -1, y0 = hf.height_texels(), y1 = -1;
  for (int y = 0; y < hf.height_texels(); ++y)
    for (int x = 0; x < hf.width(); ++x)
      if (hf.valid(x, y)) {
        x0 = std::min(x0, x), x1 = std::max(x1, x);
        y0 = std::min(y0, y), y1 = std::max(y1, y);
      }
  if (x1 < 0) return {0, 0};
  return {(x1 - x0 + 1) * hf.pitch_mm, (y1 - y0 + 1) * hf.pitch_mm};
}

// The extracted canvas against the size it is known to have, either way round (the grid's axes
// follow the canvas's longer side only as the PCA finds it).
void CheckCanvasSize(CanvasExtraction& out, const CanvasOptions& options) {
  const auto& expected = options.expected_size_mm;
  if (!(expected[0] > 0 && expected[1] > 0)) return;
  auto off = [&](double a, double b) {
    return std::max(std::abs(a / expected[0] - 1), std::abs(b / expected[1] - 1));
  };
  const auto& size = out.size_mm;
  const double error = std::min(off(size[0], size[1]), off(size[1], size[0]));
  if (error <= options.size_tolerance) return;
  const bool larger = size[0] * size[1] > expected[0] * expected[1];
  out.warnings.push_back(fmt::format(
      "the canvas found is {:.1f} x {:.1f} mm, the expected {:.1f} x {:.1f} mm ({:.0f} % off, "
      "more than canvas.size_tolerance {:.0f} %): {}",
      size[0], size[1], expected[0], expected[1], 100 * error, 100 * options.size_tolerance,
      larger ? "part of the frame or the wall is probably kept (see canvas_mask.png; set "
               "canvas.max_relief_mm and max_step_mm below the frame's lip)"
             : "part of the canvas is probably lost (unlit, or cut by canvas.max_step_mm)"));
}

}  // namespace

size_t Heightfield::ValidCount() const {
  size_t n = 0;
  for (uint8_t v : valid.values()) n += v != 0;
  return n;
}

Status CanvasOptions::Validate() const {
  return Check()
      .Positive("max_step_mm", max_step_mm)
      .Positive("max_relief_mm", max_relief_mm)
      .Positive("max_wall_slope", max_wall_slope)
      .NonNegative("edge_rise_mm", edge_rise_mm)
      .InRange("erosion_px", erosion_px, 0, 100)
      .InOpenRange("min_canvas_fraction", min_canvas_fraction, 0.0, 1.0)
      .NonNegative("pitch_mm", pitch_mm)
      .Positive("base_band_mm", base_band_mm)
      .AtLeast("max_stretch", max_stretch, 1.5)
      .NonNegative("expected_size_mm[0]", expected_size_mm[0])
      .NonNegative("expected_size_mm[1]", expected_size_mm[1])
      .InOpenRange("size_tolerance", size_tolerance, 0.0, 1.0)
      .That(surroundings_pitch_factor == 0 || surroundings_pitch_factor >= 1,
            "surroundings_pitch_factor", "must be 0 (no surroundings) or at least 1")
      .Done();
}

namespace {

// 1.-2. The canvas's pixels: the first frame from every point, heights along its normal, Sobel,
// growing from the centre. The first frame leans with the frame and wall it holds, so the
// growing is repeated with the plane of the region it found until the region settles. Returns
// how many points the region grew to.
Result<size_t> FindCanvas(const Map3D& map, const CanvasOptions& options, size_t valid_count,
                          CanvasExtraction& out) {
  const int w = map.width(), h = map.height();
  const Eigen::Vector2i centre(w / 2, h / 2);
  Frame frame_k = Pca(map, [](int, int) { return true; });
  size_t grown = 0;
  for (int pass = 0; pass < 4; ++pass) {
    Image<uint8_t> wall_foot, candidates;
    auto region = GrowCanvas(map, frame_k, options, centre, out, grown, wall_foot, candidates);
    if (!region) return std::unexpected(region.error());
    if (double(grown) < options.min_canvas_fraction * double(valid_count)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "no canvas in the 3D map: the smooth region around ({}, {}) holds {} "
                       "points, {:.2f} % of the "
                       "valid ones (min_canvas_fraction {})",
                       out.seed.x(), out.seed.y(), grown, 100.0 * grown / valid_count,
                       options.min_canvas_fraction);
    }
    Image<uint8_t> mask = CanvasMask(*region, wall_foot, candidates, out.first_heights, options);
    size_t changed = 0;
    if (!out.mask.empty())
      for (size_t i = 0; i < mask.size(); ++i)
        changed += (mask.values()[i] != 0) != (out.mask.values()[i] != 0);
    const bool settled = !out.mask.empty() && double(changed) < 1e-3 * double(grown);
    out.mask = std::move(mask);
    if (settled) break;
    frame_k = Pca(map, [&](int x, int y) { return out.mask(x, y) != 0; });
  }
  if (out.seed != centre) {
    Logger("processing.heightfield")
        ->warn(
            "the map's centre ({}, {}) is not on a smooth valid point: the canvas grows from ({}, "
            "{}) "
            "instead",
            centre.x(), centre.y(), out.seed.x(), out.seed.y());
  }
  if (options.erosion_px > 0) {
    cv::Mat m = ToMat(out.mask);
    cv::erode(m, m, cv::getStructuringElement(cv::MORPH_CROSS, cv::Size(3, 3)), cv::Point(-1, -1),
              options.erosion_px);
  }
  // The canvas is one region: what the cuts and the erosion parted from the seed's goes.
  if (out.mask(out.seed.x(), out.seed.y())) {
    Image<uint8_t> joined(w, h, 1, uint8_t(0));
    FloodFill(joined, out.seed, [&](int x, int y) { return out.mask(x, y) != 0; });
    out.mask = std::move(joined);
  }
  return grown;
}

// 3. The canvas's frame: the second PCA, from the canvas alone, refitted on the bare canvas, its
// origin on the canvas plane under the centre of the canvas points.
Result<Frame> CanvasFrame(const Map3D& map, const Image<uint8_t>& mask,
                          const CanvasOptions& options) {
  const int w = map.width(), h = map.height();
  const Frame second = Pca(map, [&](int x, int y) { return mask(x, y) != 0; });
  if (second.points < 3)
    return MakeError(ErrorCode::kInvalidArgument, "the canvas region holds no valid point");
  const double base = CommonestHeight(map, mask, second);
  Frame frame = Pca(map, [&](int x, int y) {
    return mask(x, y) &&
           std::abs(second.Height(map.xyz.view().pixel(x, y)) - base) < options.base_band_mm;
  });
  if (frame.points < 3) frame = second;
  {
    // Keep the second PCA's in-plane axes, turned onto the refitted plane.
    const Eigen::Vector3d z = frame.axes.col(2);
    const Eigen::Vector3d x = (second.axes.col(0) - z * z.dot(second.axes.col(0))).normalized();
    frame.axes.col(0) = x;
    frame.axes.col(1) = z.cross(x);
  }
  // The origin on the canvas plane, under the centre of the canvas points.
  {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    size_t n = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (mask(x, y) && map.valid(x, y)) {
          const float* p = map.xyz.view().pixel(x, y);
          sum += Eigen::Vector3d(p[0], p[1], p[2]);
          ++n;
        }
    const Eigen::Vector3d mean = sum / double(n);
    frame.centre = mean - frame.axes.col(2) * frame.axes.col(2).dot(mean - frame.centre);
  }
  return frame;
}

// 4. The grid over the canvas, the points resampled onto it, and 5. its normals.
Status ResampleCanvas(const Map3D& map, const Frame& frame, const CanvasOptions& options,
                      size_t valid_count, CanvasExtraction& out) {
  Heightfield& hf = out.heightfield;
  hf.canvas_from_camera = frame.CanvasFromCamera();
  const double native_pitch = NativePitch(map, out.mask, frame);
  if (!(native_pitch > 0))
    return MakeError(ErrorCode::kInvalidArgument, "the canvas has no two neighbouring points");
  hf.pitch_mm = options.pitch_mm > 0 ? options.pitch_mm : native_pitch;
  const auto [tw, th] = GridOver(
      map, frame, [&](int x, int y) { return out.mask(x, y) && map.valid(x, y); }, hf);
  if (double(tw) * th > 4e8) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "a {}x{} heightfield at {} mm: the pitch is too fine for this canvas", tw, th,
                     hf.pitch_mm);
  }
  Rasterise(map, out.mask, frame, tw, th, options.max_stretch * native_pitch, hf);
  // At the native pitch a texel covers about a pixel: a region of scattered points covers
  // almost none.
  if (double(hf.ValidCount()) < 0.5 * options.min_canvas_fraction * double(valid_count)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "no canvas in the 3D map: the smooth region around ({}, {}) is scattered "
                     "points that cover {} "
                     "texels",
                     out.seed.x(), out.seed.y(), hf.ValidCount());
  }
  out.size_mm = ValidExtentMm(hf);
  CheckCanvasSize(out, options);
  // 5. Normals from the triangles of each texel's 8-neighbourhood.
  hf.normal = NormalsFromHeights(hf.height.view(), hf.pitch_mm);
  return Ok();
}

// The surroundings (the frame, the wall), unless the options ask for none: every valid point,
// coarser, in the canvas's frame.
void ResampleSurroundings(const Map3D& map, const Frame& frame, const CanvasOptions& options,
                          CanvasExtraction& out) {
  const int w = map.width(), h = map.height();
  const Heightfield& hf = out.heightfield;
  if (options.surroundings_pitch_factor > 0) {
    Heightfield& s = out.surroundings;
    s.canvas_from_camera = hf.canvas_from_camera;
    s.pitch_mm = hf.pitch_mm * options.surroundings_pitch_factor;
    Image<uint8_t> all(w, h, 1, uint8_t(255));
    const auto [sw, sh] = GridOver(
        map, frame, [&](int x, int y) { return map.valid(x, y) != 0; }, s);
    if (double(sw) * sh <= 4e8) {
      // No edge is too long here: a step the camera saw across (the frame's edge) is a wall.
      Rasterise(map, all, frame, sw, sh, std::numeric_limits<double>::infinity(), s);
      s.normal = NormalsFromHeights(s.height.view(), s.pitch_mm);
    }
  }
}

}  // namespace

Result<CanvasExtraction> ExtractHeightfield(const Map3D& map, const CanvasOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  const int w = map.width(), h = map.height();
  if (w < 3 || h < 3)
    return MakeError(ErrorCode::kInvalidArgument, "the 3D map is {}x{}: too small", w, h);
  const size_t valid_count = map.ValidCount();
  if (valid_count < 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the 3D map has no valid point: nothing to make a heightfield of");
  }
  CanvasExtraction out;
  TOILE_ASSIGN_OR_RETURN(const size_t grown, FindCanvas(map, options, valid_count, out));
  TOILE_ASSIGN_OR_RETURN(const Frame frame, CanvasFrame(map, out.mask, options));
  TOILE_RETURN_IF_ERROR(ResampleCanvas(map, frame, options, valid_count, out));
  ResampleSurroundings(map, frame, options, out);
  const Heightfield& hf = out.heightfield;
  auto log = Logger("processing.heightfield");
  log->info(
      "canvas: {} points of {}; {:.1f} x {:.1f} mm, heightfield {}x{} at {:.4f} mm, maximum "
      "height {:.3f} mm",
      grown, valid_count, out.size_mm[0], out.size_mm[1], hf.width(), hf.height_texels(),
      hf.pitch_mm, hf.max_height_mm);
  for (const std::string& warning : out.warnings) log->warn("{}", warning);
  return out;
}

Status WriteHeightfield(const std::filesystem::path& path, const Heightfield& hf) {
  Image<float> valid(hf.width(), hf.height_texels(), 1);
  for (size_t i = 0; i < valid.size(); ++i) valid.values()[i] = hf.valid.values()[i] ? 1.f : 0.f;
  ExrWriteOptions options;
  options.attributes["toile:kind"] = "heightfield";
  options.attributes["toile:units"] = "mm";
  options.attributes["toile:pitch_mm"] = fmt::format("{:.17g}", hf.pitch_mm);
  options.attributes["toile:origin_mm"] =
      fmt::format("{:.17g} {:.17g}", hf.origin_u_mm, hf.origin_v_mm);
  options.attributes["toile:canvas_from_camera"] = MatrixText(hf.canvas_from_camera.matrix());
  return WriteExrPlanes(path,
                        {{"h", hf.height.view(), 0},
                         {"nx", hf.normal.view(), 0},
                         {"ny", hf.normal.view(), 1},
                         {"valid", valid.view(), 0}},
                        options);
}

Result<Heightfield> ReadHeightfield(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(ExrImage image, ReadExr(path, {"h", "nx", "ny", "valid"}));
  auto& a = image.attributes;
  if (a["toile:kind"] != "heightfield") {
    return MakeError(ErrorCode::kCorrupt,
                     "'{}' is not a Toile heightfield (attribute toile:kind is '{}')",
                     path.string(), a["toile:kind"]);
  }
  Heightfield hf;
  std::istringstream pitch(a["toile:pitch_mm"]), origin(a["toile:origin_mm"]),
      frame(a["toile:canvas_from_camera"]);
  Eigen::Matrix4d m;
  bool ok = bool(pitch >> hf.pitch_mm) && bool(origin >> hf.origin_u_mm >> hf.origin_v_mm);
  for (int k = 0; k < 16 && ok; ++k) ok = bool(frame >> m(k / 4, k % 4));
  if (!ok || !(hf.pitch_mm > 0)) {
    return MakeError(
        ErrorCode::kCorrupt,
        "'{}': the pitch, origin or canvas_from_camera attribute is missing or malformed",
        path.string());
  }
  hf.canvas_from_camera = Rigid3<frame::Canvas, frame::Camera>::FromMatrix(m);
  const int w = image.pixels.width(), h = image.pixels.height();
  hf.height = Image<float>(w, h, 1, kNaN);
  hf.valid = Image<uint8_t>(w, h, 1, uint8_t(0));
  hf.normal = Image<float>(w, h, 3, 0.f);
  float top = -std::numeric_limits<float>::infinity();
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const float* p = image.pixels.view().pixel(i, j);
      const bool valid = p[3] > 0.5f && std::isfinite(p[0]);
      hf.valid(i, j) = valid ? 255 : 0;
      hf.height(i, j) = valid ? p[0] : kNaN;
      const float nx = p[1], ny = p[2];
      hf.normal(i, j, 0) = nx;
      hf.normal(i, j, 1) = ny;
      hf.normal(i, j, 2) = std::sqrt(std::max(0.f, 1 - nx * nx - ny * ny));
      if (valid) top = std::max(top, p[0]);
    }
  hf.max_height_mm = std::isfinite(top) ? top : 0.f;
  return hf;
}

Result<HeightfieldDirectory> ReadHeightfieldDirectory(const std::filesystem::path& directory) {
  HeightfieldDirectory d;
  TOILE_ASSIGN_OR_RETURN(d.heightfield, ReadHeightfieldIn(directory));
  const std::filesystem::path surroundings = directory / HeightfieldDirectory::kSurroundings;
  if (std::error_code ec; std::filesystem::exists(surroundings, ec)) {
    TOILE_ASSIGN_OR_RETURN(d.surroundings, ReadHeightfield(surroundings));
  }
  return d;
}

Status WriteHeightfieldDirectory(const std::filesystem::path& directory,
                                 const Heightfield& heightfield, const Heightfield* surroundings) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  TOILE_RETURN_IF_ERROR(
      WriteHeightfield(directory / HeightfieldDirectory::kHeightfield, heightfield));
  if (surroundings && surroundings->width() > 0)
    TOILE_RETURN_IF_ERROR(
        WriteHeightfield(directory / HeightfieldDirectory::kSurroundings, *surroundings));
  return Ok();
}

}  // namespace toile::processing
