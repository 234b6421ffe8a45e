#include "toile/sim/scores.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <vector>

namespace toile::sim {
namespace {

Eigen::Vector3d PointAt(const Image<float>& xyz, int x, int y) {
  return {xyz(x, y, 0), xyz(x, y, 1), xyz(x, y, 2)};
}

double SegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                       const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-30), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

// The distance from p to the triangle abc: to its plane where p's foot falls inside it, else to
// the nearest edge.
double TriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                        const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d n = (b - a).cross(c - a);
  const double area2 = n.squaredNorm();
  if (area2 > 1e-30) {
    const Eigen::Vector3d foot = p - n * ((p - a).dot(n) / area2);
    const double u = (c - b).cross(foot - b).dot(n), v = (a - c).cross(foot - c).dot(n),
                 w = (b - a).cross(foot - a).dot(n);
    if (u >= 0 && v >= 0 && w >= 0) return (p - foot).norm();
  }
  return std::min({SegmentDistance(p, a, b), SegmentDistance(p, b, c), SegmentDistance(p, c, a)});
}

// The distance from p to the true surface near pixel (x, y): the two triangles of every cell of
// true canvas points within `reach` pixels; infinity where there is none.
double SurfaceDistance(const Eigen::Vector3d& p, const TruePoints& truth, int x, int y, int reach) {
  const int w = truth.surface.width(), h = truth.surface.height();
  auto canvas = [&](int i, int j) { return truth.surface(i, j) == uint8_t(SurfaceCode::kCanvas); };
  double best = std::numeric_limits<double>::infinity();
  for (int j = std::max(0, y - reach); j < std::min(h - 1, y + reach); ++j)
    for (int i = std::max(0, x - reach); i < std::min(w - 1, x + reach); ++i) {
      if (!canvas(i, j) || !canvas(i + 1, j) || !canvas(i, j + 1) || !canvas(i + 1, j + 1))
        continue;
      const Eigen::Vector3d a = PointAt(truth.xyz, i, j), b = PointAt(truth.xyz, i + 1, j),
                            c = PointAt(truth.xyz, i, j + 1), d = PointAt(truth.xyz, i + 1, j + 1);
      best = std::min({best, TriangleDistance(p, a, b, c), TriangleDistance(p, d, c, b)});
    }
  return best;
}

// The RMS and quantiles of errors (um); the errors come back sorted.
struct ErrorStats {
  double rms = 0, median = 0, p90 = 0, p99 = 0;
};
ErrorStats Stats(std::vector<double>& errors_um) {
  ErrorStats s;
  if (errors_um.empty()) return s;
  double squares = 0;
  for (double e : errors_um) squares += e * e;
  s.rms = std::sqrt(squares / double(errors_um.size()));
  std::sort(errors_um.begin(), errors_um.end());
  auto at = [&](double q) {
    return errors_um[std::min(errors_um.size() - 1, size_t(q * double(errors_um.size())))];
  };
  s.median = at(0.5);
  s.p90 = at(0.9);
  s.p99 = at(0.99);
  return s;
}

}  // namespace

MapScore ScoreMap(const Image<float>& xyz, const Image<uint8_t>& valid, const TruePoints& truth,
                  const Image<uint8_t>* flags) {
  constexpr int kSurfaceReach = 2;  // pixels: a point astride a cliff finds the cliff's wall
  MapScore s;
  std::vector<int> scored;  // y * width + x
  const int w = truth.surface.width(), h = truth.surface.height();
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (truth.surface(x, y) != uint8_t(SurfaceCode::kCanvas)) continue;
      if (!truth.projector_lit(x, y)) {
        ++s.unlit;
        continue;
      }
      ++s.canvas;
      if (!valid(x, y)) {
        if (flags)
          for (int b = 0; b < 8; ++b) s.refused[b] += ((*flags)(x, y) >> b) & 1;
        continue;
      }
      ++s.valid;
      scored.push_back(y * w + x);
    }
  std::vector<double> along_ray(scored.size()), to_surface(scored.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, scored.size(), 4096),
                    [&](const tbb::blocked_range<size_t>& range) {
                      for (size_t k = range.begin(); k < range.end(); ++k) {
                        const int x = scored[k] % w, y = scored[k] / w;
                        const Eigen::Vector3d p = PointAt(xyz, x, y);
                        along_ray[k] = 1000 * (p - PointAt(truth.xyz, x, y)).norm();
                        to_surface[k] = std::min(
                            along_ray[k], 1000 * SurfaceDistance(p, truth, x, y, kSurfaceReach));
                      }
                    });
  const ErrorStats ray = Stats(along_ray), surface = Stats(to_surface);
  s.rms_um = ray.rms;
  s.median_um = ray.median;
  s.p90_um = ray.p90;
  s.p99_um = ray.p99;
  s.surface_rms_um = surface.rms;
  s.surface_median_um = surface.median;
  s.surface_p99_um = surface.p99;
  return s;
}

Result<MaskScore> ScoreCanvasMask(const Image<uint8_t>& mask, const Image<uint8_t>& surface) {
  const int w = surface.width(), h = surface.height();
  if (mask.width() != w || mask.height() != h)
    return MakeError(ErrorCode::kInvalidArgument, "a {} x {} canvas mask against a {} x {} truth",
                     mask.width(), mask.height(), w, h);
  auto canvas = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && surface(x, y) == uint8_t(SurfaceCode::kCanvas);
  };
  MaskScore s;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (!mask(x, y)) continue;
      ++s.kept;
      if (canvas(x, y)) continue;
      ++s.frame_or_wall_kept;
      bool beside_canvas = false;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) beside_canvas |= canvas(x + dx, y + dy);
      s.kept_beyond_edge += !beside_canvas;
    }
  return s;
}

MapAlignment AlignMapToTruth(const Image<float>& xyz, const Image<uint8_t>& valid,
                             const TruePoints& truth) {
  std::vector<Eigen::Vector3d> from, to;
  for (int y = 0; y < truth.surface.height(); ++y)
    for (int x = 0; x < truth.surface.width(); ++x) {
      if (truth.surface(x, y) != uint8_t(SurfaceCode::kCanvas) || !truth.projector_lit(x, y) ||
          !valid(x, y))
        continue;
      const Eigen::Vector3d p(xyz(x, y, 0), xyz(x, y, 1), xyz(x, y, 2)),
          q(truth.xyz(x, y, 0), truth.xyz(x, y, 1), truth.xyz(x, y, 2));
      if (p.allFinite() && q.allFinite()) {
        from.push_back(p);
        to.push_back(q);
      }
    }
  MapAlignment out{xyz.Clone()};
  if (from.size() < 3) return out;
  auto fit = [&](const std::vector<size_t>& use) {
    Eigen::Matrix3Xd a(3, use.size()), b(3, use.size());
    for (size_t k = 0; k < use.size(); ++k) {
      a.col(Eigen::Index(k)) = from[use[k]];
      b.col(Eigen::Index(k)) = to[use[k]];
    }
    return Eigen::Matrix4d(Eigen::umeyama(a, b, true));
  };
  std::vector<size_t> all(from.size());
  std::iota(all.begin(), all.end(), size_t(0));
  Eigen::Matrix4d t = fit(all);
  auto apply = [&](const Eigen::Matrix4d& m, const Eigen::Vector3d& p) -> Eigen::Vector3d {
    return m.topLeftCorner<3, 3>() * p + m.topRightCorner<3, 1>();
  };
  std::vector<double> distances(from.size());
  for (size_t k = 0; k < from.size(); ++k) distances[k] = (apply(t, from[k]) - to[k]).norm();
  std::vector<double> sorted = distances;
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2),
                   sorted.end());
  const double limit = 5 * sorted[sorted.size() / 2];
  std::vector<size_t> inliers;
  for (size_t k = 0; k < from.size(); ++k)
    if (distances[k] <= limit) inliers.push_back(k);
  if (inliers.size() >= 3) t = fit(inliers);
  out.truth_from_map = t;
  const Eigen::Matrix3d sr = t.topLeftCorner<3, 3>();
  const double scale = std::cbrt(sr.determinant());
  out.scale_ppm = 1e6 * (scale - 1);
  out.rotation_deg =
      Eigen::AngleAxisd(Eigen::Matrix3d(sr / scale)).angle() * 180 / std::numbers::pi;
  out.translation_um = 1000 * t.topRightCorner<3, 1>().norm();
  out.points = inliers.size();
  for (int y = 0; y < xyz.height(); ++y)
    for (int x = 0; x < xyz.width(); ++x) {
      const Eigen::Vector3d p = apply(t, Eigen::Vector3d(xyz(x, y, 0), xyz(x, y, 1), xyz(x, y, 2)));
      for (int c = 0; c < 3; ++c) out.xyz(x, y, c) = float(p[c]);
    }
  return out;
}

Image<float> MapNormalErrors(const Image<float>& xyz, const Image<uint8_t>& valid,
                             const TruePoints& truth) {
  auto point = [](const Image<float>& p, int x, int y) {
    return Eigen::Vector3d(p(x, y, 0), p(x, y, 1), p(x, y, 2));
  };
  auto normal = [&](const Image<float>& p, int x, int y) {
    return (point(p, x + 1, y) - point(p, x - 1, y))
        .cross(point(p, x, y + 1) - point(p, x, y - 1))
        .normalized();
  };
  auto usable = [&](int x, int y) {
    return truth.surface(x, y) == uint8_t(SurfaceCode::kCanvas) && valid(x, y);
  };
  Image<float> angles(truth.surface.width(), truth.surface.height(), 1,
                      std::numeric_limits<float>::quiet_NaN());
  for (int y = 1; y + 1 < truth.surface.height(); ++y)
    for (int x = 1; x + 1 < truth.surface.width(); ++x) {
      if (!usable(x, y) || !usable(x - 1, y) || !usable(x + 1, y) || !usable(x, y - 1) ||
          !usable(x, y + 1))
        continue;
      angles(x, y) =
          float(std::acos(std::clamp(normal(xyz, x, y).dot(normal(truth.xyz, x, y)), -1.0, 1.0)) *
                180 / std::numbers::pi);
    }
  return angles;
}

NormalScore ScoreMapNormals(const Image<float>& xyz, const Image<uint8_t>& valid,
                            const TruePoints& truth) {
  const Image<float> errors = MapNormalErrors(xyz, valid, truth);
  NormalScore s;
  std::vector<double> angles;
  double squares = 0;
  for (const float angle : errors.values()) {
    if (!std::isfinite(angle)) continue;
    squares += double(angle) * angle;
    angles.push_back(angle);
  }
  s.pixels = angles.size();
  if (angles.empty()) return s;
  s.rms_deg = std::sqrt(squares / double(angles.size()));
  std::sort(angles.begin(), angles.end());
  s.median_deg = angles[angles.size() / 2];
  s.p90_deg = angles[size_t(0.9 * double(angles.size() - 1))];
  s.p99_deg = angles[size_t(0.99 * double(angles.size() - 1))];
  return s;
}

}  // namespace toile::sim
