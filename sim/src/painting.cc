#include "toile/sim/painting.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>

#include "toile/core/files.h"
#include "toile/core/heightfield.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::sim {
namespace {

using Eigen::Vector2d;
constexpr double kPi = std::numbers::pi;

class Random {
 public:
  explicit Random(uint64_t seed) : rng_(seed) {}
  double Uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng_);
  }
  double LogUniform(double lo, double hi) { return std::exp(Uniform(std::log(lo), std::log(hi))); }
  int Int(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }

 private:
  std::mt19937_64 rng_;
};

// A paint: its colour as an albedo, and a specular lobe (Cx = Cy = cxy, Cz = cz) expressed in
// the model's gauge, Cz = 1 (the same BRDF: (C . x)^k rho_s = (C / cz . x)^k cz^k rho_s).
LafortuneMaterial Paint(const std::array<double, 3>& albedo, double specular_albedo, double k,
                        double cxy, double cz) {
  LafortuneMaterial m;
  for (int c = 0; c < 3; ++c) m.rho_d[c] = albedo[c] / kPi;
  // A lobe of exponent k integrates to about 2 pi / (k + 2): scale rho_s so that the specular
  // albedo stays plausible whatever k.
  const double rho_s = specular_albedo * (k + 2) / (2 * kPi) * std::pow(cz, k);
  m.rho_s = {rho_s, rho_s, rho_s};
  m.lobe = {cxy / cz, cxy / cz, 1, k};
  return m;
}

LafortuneMaterial RandomPaint(Random& rng) {
  static constexpr std::array<std::array<double, 3>, 12> kPalette = {{
      {0.62, 0.12, 0.08},
      {0.75, 0.55, 0.10},
      {0.10, 0.22, 0.55},
      {0.12, 0.40, 0.20},
      {0.55, 0.35, 0.22},
      {0.85, 0.80, 0.70},
      {0.30, 0.30, 0.32},
      {0.45, 0.10, 0.35},
      {0.20, 0.50, 0.60},
      {0.70, 0.45, 0.40},
      {0.40, 0.28, 0.10},
      {0.65, 0.68, 0.20},
  }};
  std::array<double, 3> albedo = kPalette[rng.Int(0, kPalette.size() - 1)];
  const double tint = rng.Uniform(0.85, 1.15);
  for (auto& a : albedo) a = std::clamp(a * tint, 0.03, 0.92);
  return Paint(albedo, rng.Uniform(0.02, 0.25), rng.LogUniform(5, 200), -rng.Uniform(0.8, 1.05),
               rng.Uniform(0.8, 1.05));
}

// Distance from p to segment ab, and the parameter of the nearest point.
std::pair<double, double> SegmentDistance(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return {(p - (a + t * ab)).norm(), t};
}

struct Canvas {
  Painting& p;
  // Canvas texel bounds in scene grid coordinates.
  int x0, y0, x1, y1;
  Image<float> ground;  // the bare canvas (weave), under all paint

  bool Inside(int i, int j) const { return i >= x0 && i < x1 && j >= y0 && j < y1; }
};

// A brush stroke along a quadratic Bezier: a rounded ridge of paint with bristle grooves, tapered
// at both ends, added on top of what is there.
void BrushStroke(Canvas& c, Random& rng, uint16_t material, double thickness_mm, double width_mm,
                 double length_mm) {
  Painting& p = c.p;
  const double pitch = p.pitch_mm;
  const Vector2d start(rng.Uniform(c.x0, c.x1) * pitch, rng.Uniform(c.y0, c.y1) * pitch);
  const double angle = rng.Uniform(0, 2 * kPi);
  const Vector2d dir(std::cos(angle), std::sin(angle));
  const Vector2d end = start + length_mm * dir;
  const Vector2d control =
      0.5 * (start + end) + Vector2d(-dir.y(), dir.x()) * rng.Uniform(-0.3, 0.3) * length_mm;
  constexpr int kSegments = 24;
  std::vector<Vector2d> pts(kSegments + 1);
  for (int s = 0; s <= kSegments; ++s) {
    const double t = double(s) / kSegments;
    pts[s] = (1 - t) * (1 - t) * start + 2 * (1 - t) * t * control + t * t * end;
  }
  const double half = 0.5 * width_mm;
  // Bristle grooves, 4 to 8 across the stroke, but no finer than 8 texels a period: the truth
  // grid must sample the relief it holds (finer grooves alias, and no scan at this pitch could
  // measure them either).
  const double groove_period = std::max(width_mm / rng.Uniform(4, 8), 8 * pitch);
  const double groove_phase = rng.Uniform(0, 2 * kPi);
  // Per stroke: the nearest distance and position along the stroke, texel by texel.
  const int bx0 =
      std::max(c.x0, int(std::floor((std::min({start.x(), end.x(), control.x()}) - half) / pitch)));
  const int bx1 = std::min(
      c.x1, int(std::ceil((std::max({start.x(), end.x(), control.x()}) + half) / pitch)) + 1);
  const int by0 =
      std::max(c.y0, int(std::floor((std::min({start.y(), end.y(), control.y()}) - half) / pitch)));
  const int by1 = std::min(
      c.y1, int(std::ceil((std::max({start.y(), end.y(), control.y()}) + half) / pitch)) + 1);
  if (bx0 >= bx1 || by0 >= by1) return;
  const int bw = bx1 - bx0, bh = by1 - by0;
  std::vector<double> best_d(size_t(bw) * bh, 1e30), best_s(size_t(bw) * bh, 0);
  for (int s = 0; s < kSegments; ++s) {
    const Vector2d& a = pts[s];
    const Vector2d& b = pts[s + 1];
    const int sx0 = std::max(bx0, int(std::floor((std::min(a.x(), b.x()) - half) / pitch)));
    const int sx1 = std::min(bx1, int(std::ceil((std::max(a.x(), b.x()) + half) / pitch)) + 1);
    const int sy0 = std::max(by0, int(std::floor((std::min(a.y(), b.y()) - half) / pitch)));
    const int sy1 = std::min(by1, int(std::ceil((std::max(a.y(), b.y()) + half) / pitch)) + 1);
    for (int j = sy0; j < sy1; ++j) {
      for (int i = sx0; i < sx1; ++i) {
        auto [d, t] = SegmentDistance(Vector2d(i * pitch, j * pitch), a, b);
        const size_t k = size_t(j - by0) * bw + (i - bx0);
        if (d < best_d[k]) {
          best_d[k] = d;
          best_s[k] = (s + t) / kSegments;
        }
      }
    }
  }
  for (int j = by0; j < by1; ++j) {
    for (int i = bx0; i < bx1; ++i) {
      const size_t k = size_t(j - by0) * bw + (i - bx0);
      const double across = best_d[k] / half;
      if (across >= 1) continue;
      const double along = best_s[k];
      const double taper = std::sqrt(std::clamp(std::min(along, 1 - along) / 0.12, 0.0, 1.0));
      // Signed position across the stroke, for the grooves the bristles leave.
      const double grooves =
          1 + 0.12 * std::sin(2 * kPi * best_d[k] / groove_period + groove_phase);
      const double t = thickness_mm * std::sqrt(1 - across * across) * taper * grooves;
      if (t <= 0) continue;
      // Wet paint rides over the paint below, partly flattening it: heights stay in the
      // impasto range instead of stacking without bound.
      const float below = p.height_mm(i, j), ground = c.ground(i, j);
      const float top = static_cast<float>(ground + t + 0.3 * (below - ground));
      if (top > below) {
        p.height_mm(i, j) = top;
        if (t > 0.02) p.material_id(i, j) = material;
      }
    }
  }
}

// A palette-knife stroke: a convex quadrilateral plateau with sharp edges, a slightly tilted top
// at `thickness` above the mean of what it covers; paint below the top is filled, not cut.
void KnifeStroke(Canvas& c, Random& rng, uint16_t material, double thickness_mm, double size_mm,
                 bool over_paint = false) {
  Painting& p = c.p;
  const double pitch = p.pitch_mm;
  const Vector2d centre(
      rng.Uniform(c.x0 + 0.1 * (c.x1 - c.x0), c.x1 - 0.1 * (c.x1 - c.x0)) * pitch,
      rng.Uniform(c.y0 + 0.1 * (c.y1 - c.y0), c.y1 - 0.1 * (c.y1 - c.y0)) * pitch);
  const double angle = rng.Uniform(0, kPi);
  const double aspect = rng.Uniform(0.4, 1.0);
  std::array<Vector2d, 4> corners;
  for (int k = 0; k < 4; ++k) {
    const double a = angle + k * kPi / 2 + rng.Uniform(-0.25, 0.25);
    const double r = size_mm * 0.5 * rng.Uniform(0.8, 1.2) * (k % 2 ? aspect : 1.0);
    corners[k] = centre + r * Vector2d(std::cos(a), std::sin(a));
  }
  auto inside = [&](const Vector2d& q) {
    for (int k = 0; k < 4; ++k) {
      const Vector2d e = corners[(k + 1) % 4] - corners[k];
      const Vector2d w = q - corners[k];
      if (e.x() * w.y() - e.y() * w.x() < 0) return false;
    }
    return true;
  };
  double minx = 1e30, maxx = -1e30, miny = 1e30, maxy = -1e30;
  for (const auto& q : corners) {
    minx = std::min(minx, q.x());
    maxx = std::max(maxx, q.x());
    miny = std::min(miny, q.y());
    maxy = std::max(maxy, q.y());
  }
  const int bx0 = std::max(c.x0, int(std::floor(minx / pitch))),
            bx1 = std::min(c.x1, int(std::ceil(maxx / pitch)) + 1);
  const int by0 = std::max(c.y0, int(std::floor(miny / pitch))),
            by1 = std::min(c.y1, int(std::ceil(maxy / pitch)) + 1);
  double sum = 0;
  int count = 0;
  for (int j = by0; j < by1; ++j)
    for (int i = bx0; i < bx1; ++i)
      if (inside(Vector2d(i * pitch, j * pitch))) {
        sum += over_paint ? p.height_mm(i, j) : c.ground(i, j);
        ++count;
      }
  if (count == 0) return;
  const double base = sum / count + thickness_mm;
  const Vector2d tilt(rng.Uniform(-0.01, 0.01), rng.Uniform(-0.01, 0.01));  // mm per mm
  for (int j = by0; j < by1; ++j) {
    for (int i = bx0; i < bx1; ++i) {
      const Vector2d q(i * pitch, j * pitch);
      if (!inside(q)) continue;
      const double top = base + tilt.dot(q - centre);
      if (top > p.height_mm(i, j)) {
        p.height_mm(i, j) = static_cast<float>(top);
        p.material_id(i, j) = material;
      }
    }
  }
}

// The frame's moulded profile at distance `d` (mm) from its inner edge: a rabbet lip, a cove
// rising to the top, a bead, and a rounded outer edge.
double FrameProfile(double d, double width, double height) {
  const double s = std::clamp(d / width, 0.0, 1.0);
  double h = height * (0.62 + 0.38 * std::sin(kPi * std::min(1.0, s / 0.7) * 0.5));
  h += 0.06 * height * std::exp(-std::pow((s - 0.28) / 0.05, 2));    // bead
  if (s > 0.85) h -= height * 0.5 * std::pow((s - 0.85) / 0.15, 2);  // rounded outer edge
  return h;
}

}  // namespace

Status PaintingOptions::Validate() const {
  return Check()
      .InRange("width_mm", width_mm, 1.0, 2000.0)
      .InRange("height_mm", height_mm, 1.0, 2000.0)
      .InRange("pitch_mm", pitch_mm, 0.005, 5.0)
      .That(width_mm / pitch_mm <= 30000 && height_mm / pitch_mm <= 30000, "pitch_mm",
            "gives a grid over 30000 texels on a side; use a coarser pitch")
      .NonNegative("weave_amplitude_mm", weave_amplitude_mm)
      .Positive("weave_period_mm", weave_period_mm)
      .InRange("underpainting_regions", underpainting_regions, 0, 1000)
      .NonNegative("brush_strokes", brush_strokes)
      .NonNegative("knife_strokes", knife_strokes)
      .Positive("impasto_min_mm", impasto_min_mm)
      .That(impasto_max_mm >= impasto_min_mm, "impasto_max_mm", "must be >= impasto_min_mm")
      .Positive("knife_min_mm", knife_min_mm)
      .That(knife_max_mm >= knife_min_mm, "knife_max_mm", "must be >= knife_min_mm")
      .InRange("extreme_paint_fraction", extreme_paint_fraction, 0.0, 0.3)
      .NonNegative("frame_width_mm", frame_width_mm)
      .NonNegative("frame_height_mm", frame_height_mm)
      .NonNegative("wall_depth_mm", wall_depth_mm)
      .NonNegative("wall_margin_mm", wall_margin_mm)
      .Done();
}

namespace {

// The weave of the bare canvas, the gilt frame's profile around it and the wall beyond; the
// materials 0-2 are the wall, the frame and the gesso ground.
void LayGround(Canvas& canvas, const PaintingOptions& options) {
  Painting& p = canvas.p;
  const double pitch = options.pitch_mm;
  const int w = p.width(), h = p.height();
  const uint16_t kWall = 0, kFrame = 1, kGround = 2;
  // Origin of the canvas frame for stroke geometry: scene grid coordinates * pitch.
  for (int j = 0; j < h; ++j) {
    for (int i = 0; i < w; ++i) {
      if (canvas.Inside(i, j)) {
        const double x = (i - p.canvas_x0) * pitch, y = (j - p.canvas_y0) * pitch;
        // Plain weave: threads alternate over and under.
        const double fx = x / options.weave_period_mm, fy = y / options.weave_period_mm;
        const double checker = ((int(std::floor(fx)) + int(std::floor(fy))) % 2 == 0) ? 1.0 : -1.0;
        const double weave = 0.5 + 0.5 * checker * std::sin(kPi * fx) * std::sin(kPi * fy);
        p.height_mm(i, j) = static_cast<float>(options.weave_amplitude_mm * weave);
        canvas.ground(i, j) = p.height_mm(i, j);
        p.material_id(i, j) = kGround;
        continue;
      }
      // Distance outside the canvas rectangle, in mm.
      const double dx = std::max({0, p.canvas_x0 - i, i - (canvas.x1 - 1)}) * pitch;
      const double dy = std::max({0, p.canvas_y0 - j, j - (canvas.y1 - 1)}) * pitch;
      const double d = std::max(dx, dy);
      if (d <= options.frame_width_mm && options.frame_width_mm > 0) {
        p.region(i, j) = uint8_t(Region::kFrame);
        p.height_mm(i, j) =
            static_cast<float>(FrameProfile(d, options.frame_width_mm, options.frame_height_mm));
        p.material_id(i, j) = kFrame;
      } else {
        p.region(i, j) = uint8_t(Region::kWall);
        p.height_mm(i, j) = static_cast<float>(-options.wall_depth_mm);
        p.material_id(i, j) = kWall;
      }
    }
  }
}

// Underpainting: thin flat colour over Voronoi regions; the weave shows through it.
void Underpaint(Canvas& canvas, Random& rng, const PaintingOptions& options) {
  Painting& p = canvas.p;
  if (options.underpainting_regions <= 0) return;
  std::vector<Vector2d> seeds;
  std::vector<uint16_t> ids;
  for (int r = 0; r < options.underpainting_regions; ++r) {
    seeds.emplace_back(rng.Uniform(canvas.x0, canvas.x1), rng.Uniform(canvas.y0, canvas.y1));
    ids.push_back(uint16_t(p.materials.size()));
    p.materials.push_back(RandomPaint(rng));
  }
  for (int j = canvas.y0; j < canvas.y1; ++j) {
    for (int i = canvas.x0; i < canvas.x1; ++i) {
      size_t best = 0;
      double best_d = 1e300;
      for (size_t r = 0; r < seeds.size(); ++r) {
        const double d = (seeds[r] - Vector2d(i, j)).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best = r;
        }
      }
      p.material_id(i, j) = ids[best];
      p.height_mm(i, j) += 0.02f;
      canvas.ground(i, j) = p.height_mm(i, j);
    }
  }
}

// The knife and brush strokes, each of its own paint, sized after the canvas, then the
// extreme paints' plateaus over them.
void PaintStrokes(Canvas& canvas, Random& rng, const PaintingOptions& options) {
  Painting& p = canvas.p;
  const double canvas_area = options.width_mm * options.height_mm;
  const double scale = std::sqrt(canvas_area) / 100.0;  // stroke sizes follow the canvas size
  for (int s = 0; s < options.knife_strokes; ++s) {
    const uint16_t material = uint16_t(p.materials.size());
    p.materials.push_back(RandomPaint(rng));
    KnifeStroke(canvas, rng, material, rng.Uniform(options.knife_min_mm, options.knife_max_mm),
                rng.Uniform(4, 14) * scale);
  }
  for (int s = 0; s < options.brush_strokes; ++s) {
    const uint16_t material = uint16_t(p.materials.size());
    p.materials.push_back(RandomPaint(rng));
    BrushStroke(canvas, rng, material,
                rng.LogUniform(options.impasto_min_mm, options.impasto_max_mm),
                rng.Uniform(1.5, 6.0) * std::min(1.0, scale * 1.5), rng.Uniform(8, 35) * scale);
  }
  if (options.extreme_paint_fraction > 0) {
    // Very dark and very bright paint, as large knife plateaus, so that exposure bracketing
    // matters.
    const uint16_t dark = uint16_t(p.materials.size());
    p.materials.push_back(Paint({0.03, 0.03, 0.03}, 0.04, 30, -1, 1));
    const uint16_t bright = uint16_t(p.materials.size());
    p.materials.push_back(Paint({0.9, 0.9, 0.88}, 0.05, 15, -1, 1));
    for (uint16_t material : {dark, bright}) {
      // Several plateaus adding up to the fraction asked for (quads fill ~0.5 of size^2).
      // Laid last, over the paint, so that they keep their area.
      const double size = std::sqrt(options.extreme_paint_fraction * canvas_area / 0.45 / 3);
      for (int n = 0; n < 3; ++n)
        KnifeStroke(canvas, rng, material, rng.Uniform(0.2, 0.5), size, /*over_paint=*/true);
    }
  }
}

// Each surface's normals from its own vertices: the rabbet where canvas meets frame, and the
// frame's outer edge over the wall, are creases, not curves to smooth across.
void SurfaceNormals(Painting& p) {
  const int w = p.width(), h = p.height();
  p.normal = Image<float>(w, h, 3, 0.f);
  for (const Region r : {Region::kWall, Region::kFrame, Region::kCanvas}) {
    Image<float> own = p.height_mm.Clone();
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i)
        if (p.region(i, j) != uint8_t(r)) own(i, j) = std::numeric_limits<float>::quiet_NaN();
    const Image<float> normals = NormalsFromHeights(own.view(), p.pitch_mm);
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i)
        if (p.region(i, j) == uint8_t(r))
          for (int c = 0; c < 3; ++c) p.normal(i, j, c) = normals(i, j, c);
  }
}

}  // namespace

Result<Painting> GeneratePainting(const PaintingOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  Random rng(options.seed);
  Painting p;
  p.options = options;
  p.pitch_mm = options.pitch_mm;
  const double pitch = options.pitch_mm;
  p.canvas_width = std::max(2, int(std::lround(options.width_mm / pitch)));
  p.canvas_height = std::max(2, int(std::lround(options.height_mm / pitch)));
  const int frame_px = int(std::lround(options.frame_width_mm / pitch));
  const int wall_px = int(std::lround(options.wall_margin_mm / pitch));
  p.canvas_x0 = p.canvas_y0 = frame_px + wall_px;
  const int w = p.canvas_width + 2 * p.canvas_x0;
  const int h = p.canvas_height + 2 * p.canvas_y0;
  p.height_mm = Image<float>(w, h, 1, 0.f);
  p.region = Image<uint8_t>(w, h, 1, uint8_t(Region::kCanvas));
  p.material_id = Image<uint16_t>(w, h, 1, 0);
  p.materials.push_back(Paint({0.45, 0.45, 0.43}, 0.0, 5, -1, 1));    // the wall
  p.materials.push_back(Paint({0.45, 0.32, 0.10}, 0.35, 60, -1, 1));  // the gilt frame
  p.materials.push_back(Paint({0.80, 0.78, 0.72}, 0.02, 8, -1, 1));   // the gesso ground

  Canvas canvas{p,
                p.canvas_x0,
                p.canvas_y0,
                p.canvas_x0 + p.canvas_width,
                p.canvas_y0 + p.canvas_height,
                Image<float>(w, h, 1, 0.f)};
  LayGround(canvas, options);
  Underpaint(canvas, rng, options);
  PaintStrokes(canvas, rng, options);
  float max_height = 0;
  for (int j = canvas.y0; j < canvas.y1; ++j)
    for (int i = canvas.x0; i < canvas.x1; ++i)
      max_height = std::max(max_height, p.height_mm(i, j));
  p.canvas_max_height_mm = max_height;
  SurfaceNormals(p);
  Logger("sim")->debug(
      "painting seed {}: {}x{} scene grid, {} materials, max canvas height {:.3f} mm", options.seed,
      w, h, p.materials.size(), max_height);
  return p;
}

CanvasTruth TrueCanvasMaps(const Painting& p) {
  const int cw = p.canvas_width, ch = p.canvas_height;
  CanvasTruth t{Image<float>(cw, ch, 1), Image<float>(cw, ch, 3), Image<float>(cw, ch, 3),
                Image<float>(cw, ch, 3), Image<float>(cw, ch, 4)};
  for (int j = 0; j < ch; ++j) {
    for (int i = 0; i < cw; ++i) {
      const int si = i + p.canvas_x0, sj = j + p.canvas_y0;
      t.height(i, j) = p.height_mm(si, sj);
      for (int c = 0; c < 3; ++c) t.normal(i, j, c) = p.normal(si, sj, c);
      const LafortuneMaterial& m = p.MaterialAt(si, sj);
      for (int c = 0; c < 3; ++c) {
        t.rho_d(i, j, c) = static_cast<float>(m.rho_d[c]);
        t.rho_s(i, j, c) = static_cast<float>(m.rho_s[c]);
      }
      t.lobe(i, j, 0) = static_cast<float>(m.lobe.cx);
      t.lobe(i, j, 1) = static_cast<float>(m.lobe.cy);
      t.lobe(i, j, 2) = static_cast<float>(m.lobe.cz);
      t.lobe(i, j, 3) = static_cast<float>(m.lobe.k);
    }
  }
  return t;
}

Status WriteGroundTruth(const Painting& p, const std::filesystem::path& dir) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(dir));
  const int cw = p.canvas_width, ch = p.canvas_height;
  const CanvasTruth t = TrueCanvasMaps(p);
  const Image<float>& normals = t.normal;
  Image<uint8_t> mask(cw, ch, 1, 255);
  Image<uint8_t> preview(cw, ch, 3);
  for (int j = 0; j < ch; ++j) {
    for (int i = 0; i < cw; ++i) {
      const LafortuneMaterial& m = p.MaterialAt(i + p.canvas_x0, j + p.canvas_y0);
      // Preview: albedo lit from the upper left, rows flipped so that +y is up on screen.
      const double shade = std::clamp(
          0.35 +
              0.75 * (0.5 * normals(i, j, 2) - 0.35 * normals(i, j, 0) + 0.35 * normals(i, j, 1)),
          0.0, 1.2);
      for (int c = 0; c < 3; ++c) {
        preview(i, ch - 1 - j, c) = static_cast<uint8_t>(
            std::clamp(255.0 * std::pow(m.rho_d[c] * kPi * shade, 1 / 2.2), 0.0, 255.0));
      }
    }
  }
  Image<float> scene_height = p.height_mm.Clone();
  using D = TruthDirectory;
  TOILE_RETURN_IF_ERROR(WriteExr(dir / D::kHeight, t.height.view(), {"h"}));
  TOILE_RETURN_IF_ERROR(WriteExr(dir / D::kNormals, normals.view(), {"nx", "ny", "nz"}));
  TOILE_RETURN_IF_ERROR(WriteExr(dir / D::kRhoD, t.rho_d.view(), {"R", "G", "B"}));
  TOILE_RETURN_IF_ERROR(WriteExr(dir / D::kRhoS, t.rho_s.view(), {"R", "G", "B"}));
  TOILE_RETURN_IF_ERROR(WriteExr(dir / D::kLobe, t.lobe.view(), {"Cx", "Cy", "Cz", "k"}));
  TOILE_RETURN_IF_ERROR(WriteExr(dir / D::kSceneHeight, scene_height.view(), {"h"}));
  TOILE_RETURN_IF_ERROR(WriteImage(dir / D::kCanvasMask, mask.view()));
  TOILE_RETURN_IF_ERROR(WriteImage(dir / D::kPreview, preview.view()));
  nlohmann::json truth = {
      {"format", "toile-sim-truth"},
      {"version", 1},
      {"seed", p.options.seed},
      {"pitch_mm", p.pitch_mm},
      {"canvas",
       {{"width", cw},
        {"height", ch},
        {"width_mm", cw * p.pitch_mm},
        {"height_mm", ch * p.pitch_mm},
        {"max_height_mm", p.canvas_max_height_mm}}},
      {"scene",
       {{"width", p.width()},
        {"height", p.height()},
        {"canvas_x0", p.canvas_x0},
        {"canvas_y0", p.canvas_y0}}},
      {"materials", p.materials.size()},
      {"conventions",
       "texel (i, j) at canvas (i, j) * pitch_mm; rho_d is the diffuse BRDF (albedo / pi)"}};
  return WriteFileAtomic(dir / D::kFacts, truth.dump(2) + "\n");
}

Result<TruthGeometry> ReadTruthGeometry(const std::filesystem::path& directory) {
  using D = TruthDirectory;
  const std::filesystem::path facts_file = directory / D::kFacts;
  TOILE_ASSIGN_OR_RETURN(std::string text, ReadFileText(facts_file));
  const nlohmann::json facts = nlohmann::json::parse(text, nullptr, false);
  if (!facts.is_object() || !facts.contains("pitch_mm") || !facts["pitch_mm"].is_number() ||
      !(facts["pitch_mm"].get<double>() > 0)) {
    return MakeError(ErrorCode::kCorrupt, "'{}': no positive pitch_mm", facts_file.string());
  }
  // Truth written before the height map had a name of its own called it heightfield.exr.
  if (!std::filesystem::exists(directory / D::kHeight) &&
      std::filesystem::exists(directory / "heightfield.exr")) {
    return MakeError(ErrorCode::kNotFound,
                     "'{}': no {}, but a heightfield.exr: a truth of an older Toile (its height "
                     "map is now {}); generate it again with `toile sim generate`",
                     directory.string(), D::kHeight, D::kHeight);
  }
  TOILE_ASSIGN_OR_RETURN(ExrImage h, ReadExr(directory / D::kHeight, {"h"}));
  TOILE_ASSIGN_OR_RETURN(ExrImage n, ReadExr(directory / D::kNormals, {"nx", "ny", "nz"}));
  if (n.pixels.width() != h.pixels.width() || n.pixels.height() != h.pixels.height()) {
    return MakeError(ErrorCode::kCorrupt, "'{}': {}x{} normals for {}x{} heights",
                     (directory / D::kNormals).string(), n.pixels.width(), n.pixels.height(),
                     h.pixels.width(), h.pixels.height());
  }
  return TruthGeometry{facts["pitch_mm"].get<double>(), std::move(h.pixels), std::move(n.pixels)};
}

}  // namespace toile::sim
