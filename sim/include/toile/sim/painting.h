// A synthetic painting with known ground truth, generated from a seed: canvas weave, brush
// strokes with impasto, palette-knife plateaus, a moulded frame standing above the canvas and a
// wall behind, with a Lafortune material per stroke.
//
// Geometry lives on one scene grid at the painting's pitch, covering the canvas, the frame and
// a margin of wall. In the canvas frame (x right, y up, z out of the canvas, mm), scene texel
// (i, j) sits at ((i - canvas_x0) * pitch, (j - canvas_y0) * pitch, height(i, j)); the canvas's
// first texel is the canvas frame's origin.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "toile/core/error.h"
#include "toile/core/image.h"
#include "toile/core/lafortune.h"

namespace toile::sim {

struct PaintingOptions {
  uint64_t seed = 1;
  double width_mm = 100;  // canvas, inside the frame
  double height_mm = 75;
  double pitch_mm = 0.1;
  double weave_amplitude_mm = 0.03;
  double weave_period_mm = 0.6;
  int underpainting_regions = 24;  // thin flat-colour areas covering the canvas
  int brush_strokes = 110;
  int knife_strokes = 16;
  double impasto_min_mm = 0.2;
  double impasto_max_mm = 2.0;
  double knife_min_mm = 0.3;
  double knife_max_mm = 1.2;
  // Area fraction of the canvas covered by each of the very dark (albedo 0.03) and very bright
  // (0.9) paints; 0 leaves them out.
  double extreme_paint_fraction = 0.08;
  double frame_width_mm = 10;
  double frame_height_mm = 15;  // above the canvas plane
  double wall_depth_mm = 25;    // the wall behind, below the canvas plane
  double wall_margin_mm = 6;    // wall visible around the frame

  template <typename V>
  void Fields(V& v) {
    v("seed", seed);
    v("width_mm", width_mm);
    v("height_mm", height_mm);
    v("pitch_mm", pitch_mm);
    v("weave_amplitude_mm", weave_amplitude_mm);
    v("weave_period_mm", weave_period_mm);
    v("underpainting_regions", underpainting_regions);
    v("brush_strokes", brush_strokes);
    v("knife_strokes", knife_strokes);
    v("impasto_min_mm", impasto_min_mm);
    v("impasto_max_mm", impasto_max_mm);
    v("knife_min_mm", knife_min_mm);
    v("knife_max_mm", knife_max_mm);
    v("extreme_paint_fraction", extreme_paint_fraction);
    v("frame_width_mm", frame_width_mm);
    v("frame_height_mm", frame_height_mm);
    v("wall_depth_mm", wall_depth_mm);
    v("wall_margin_mm", wall_margin_mm);
  }
  Status Validate() const;
};

enum class Region : uint8_t { kWall = 0, kFrame = 1, kCanvas = 2 };

struct Painting {
  PaintingOptions options;
  double pitch_mm = 0.1;
  // The scene grid.
  Image<float> height_mm;       // canvas-frame z of every scene vertex
  Image<uint8_t> region;        // Region per vertex
  Image<uint16_t> material_id;  // index into `materials`
  Image<float> normal;          // 3 channels, from NormalsFromHeights
  std::vector<LafortuneMaterial> materials;
  // The canvas inside the scene grid.
  int canvas_x0 = 0, canvas_y0 = 0, canvas_width = 0, canvas_height = 0;
  float canvas_max_height_mm = 0;  // highest canvas point above the canvas plane

  int width() const { return height_mm.width(); }
  int height() const { return height_mm.height(); }
  // Canvas-frame x, y of scene vertex (i, j).
  double X(double i) const { return (i - canvas_x0) * pitch_mm; }
  double Y(double j) const { return (j - canvas_y0) * pitch_mm; }
  const LafortuneMaterial& MaterialAt(int i, int j) const { return materials[material_id(i, j)]; }
};

Result<Painting> GeneratePainting(const PaintingOptions& options);

// The canvas's ground truth on its own grid (texel (i, j) = scene texel (canvas_x0 + i,
// canvas_y0 + j)): heights (mm), normals (nx, ny, nz), rho_d and rho_s (RGB), lobe (Cx, Cy, Cz, k).
struct CanvasTruth {
  Image<float> height, normal, rho_d, rho_s, lobe;
};
CanvasTruth TrueCanvasMaps(const Painting& painting);

// A ground-truth directory (docs/simulation.md): maps over the canvas grid, the scene's heights,
// and truth.json (sizes, pitch, seed, canvas placement, maximum height). Its height map is not
// the heightfield stage's heightfield.exr (no frame, no validity): it has its own name.
struct TruthDirectory {
  static constexpr const char* kHeight = "height.exr";             // h, mm above the canvas plane
  static constexpr const char* kNormals = "normals.exr";           // nx, ny, nz
  static constexpr const char* kRhoD = "rho_d.exr";                // R, G, B
  static constexpr const char* kRhoS = "rho_s.exr";                // R, G, B
  static constexpr const char* kLobe = "lobe.exr";                 // Cx, Cy, Cz, k
  static constexpr const char* kSceneHeight = "scene_height.exr";  // h over the scene grid
  static constexpr const char* kCanvasMask = "canvas_mask.png";    // 255 = canvas
  static constexpr const char* kPreview = "preview.png";
  static constexpr const char* kFacts = "truth.json";
};
Status WriteGroundTruth(const Painting& painting, const std::filesystem::path& directory);

// The true geometry over the canvas, as WriteGroundTruth wrote it. Errors name the file.
struct TruthGeometry {
  double pitch_mm = 0;
  Image<float> height;  // mm
  Image<float> normal;  // unit, 3 channels
};
Result<TruthGeometry> ReadTruthGeometry(const std::filesystem::path& directory);

}  // namespace toile::sim
