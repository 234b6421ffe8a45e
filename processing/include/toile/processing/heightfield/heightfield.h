// From a 3D map to the painting's heightfield (the paper's section 4.2): PCA of the map -> a
// first frame and heights; Sobel on the heights and region growing from the map's centre,
// stopped by the canvas/frame step -> the canvas mask on the camera grid; erosion; a second PCA
// on the canvas points alone, refined on the bare canvas -> canvas_from_camera; the canvas
// points resampled onto a regular grid in the canvas plane -> h(u, v) with its validity and
// normals.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "toile/core/geometry.h"
#include "toile/core/image.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::processing {

struct CanvasOptions {
  // The tallest step the paint itself makes between neighbouring pixels: a taller one (the
  // frame's rabbet lip, the wall) bounds the canvas. Paint is rarely a cliff of 2.5 mm within a
  // pixel, and a cliff-rimmed blob the growing cannot enter is a hole, filled afterwards.
  double max_step_mm = 2.5;
  // The paint never stands higher above (or lower below) the canvas than this: the frame and
  // the wall do. A wall seen at a grazing angle is a gentle ramp on the camera grid, which the
  // step test alone would climb; its foot, sloped and near what stands this high, is cut off
  // from the grown region.
  // A small frame (the small simulated rig's lip stands 3.7 mm) needs it lower, above the paint.
  double max_relief_mm = 5.0;
  double max_wall_slope = 0.08;  // mm per pixel, on both sides: a slope
  double edge_rise_mm =
      0.02;  // a pixel beside a wall's foot this far above the canvas behind it is the wall's
  int erosion_px = 0;                 // the mask's edge pixels removed after growing
  double min_canvas_fraction = 0.02;  // of the map's valid points: a smaller region is no canvas
  double pitch_mm = 0;  // the heightfield's grid; 0: the map's own (median neighbour spacing)
  // The canvas plane is refitted on the points within this band of the commonest height (the
  // bare or thinly painted canvas), so that impasto does not tilt it.
  double base_band_mm = 0.1;
  // Neighbouring camera points further apart in the plane than this many times the map's
  // pitch are not interpolated between: the camera did not see the surface between them.
  double max_stretch = 2.5;
  // The surroundings' grid (every point of the map, the frame and the wall with the canvas:
  // what may cast a shadow on it) is this many times coarser; 0: not made.
  double surroundings_pitch_factor = 2;
  // The canvas's size inside the frame (width, height in mm) when known: an extracted canvas
  // that differs from it by more than `size_tolerance` (a fraction) is reported. 0: unknown.
  std::array<double, 2> expected_size_mm{0, 0};
  double size_tolerance = 0.08;

  template <typename V>
  void Fields(V& v) {
    v("max_step_mm", max_step_mm);
    v("max_relief_mm", max_relief_mm);
    v("max_wall_slope", max_wall_slope);
    v("edge_rise_mm", edge_rise_mm);
    v("erosion_px", erosion_px);
    v("min_canvas_fraction", min_canvas_fraction);
    v("pitch_mm", pitch_mm);
    v("base_band_mm", base_band_mm);
    v("max_stretch", max_stretch);
    v("surroundings_pitch_factor", surroundings_pitch_factor);
    v("expected_size_mm", expected_size_mm);
    v("size_tolerance", size_tolerance);
  }
  Status Validate() const;
};

// h(u, v): texel (i, j) at canvas-frame (origin_u + i * pitch, origin_v + j * pitch), height
// along the canvas normal (mm, towards the camera), 0 at the bare canvas.
struct Heightfield {
  double pitch_mm = 0;
  double origin_u_mm = 0, origin_v_mm = 0;
  Rigid3<frame::Canvas, frame::Camera> canvas_from_camera;
  Image<float> height;      // NaN where invalid
  Image<uint8_t> valid;     // 255 where a canvas point covers the texel
  Image<float> normal;      // 3 channels, unit, nz > 0
  float max_height_mm = 0;  // of the valid texels

  int width() const { return height.width(); }
  int height_texels() const { return height.height(); }
  size_t ValidCount() const;
  // Canvas-frame position of texel (i, j).
  Eigen::Vector2d TexelToCanvas(double i, double j) const {
    return {origin_u_mm + i * pitch_mm, origin_v_mm + j * pitch_mm};
  }
};

struct CanvasExtraction {
  Image<uint8_t> mask;         // camera grid: 255 on the canvas
  Image<float> first_heights;  // camera grid: heights in the first PCA frame (NaN invalid)
  Image<float> gradient;       // camera grid: Sobel magnitude of those heights, mm per pixel
  Eigen::Vector2i seed;        // where the growing started
  Heightfield heightfield;
  // Every point of the map (canvas, frame, wall) on a coarser grid in the canvas frame, for the
  // reflectance's shadow rays; empty when surroundings_pitch_factor is 0.
  Heightfield surroundings;
  // The canvas's extent along the heightfield's axes (mm), and what disagrees with the options'
  // expectations (a frame kept, a canvas cut short), for the caller to show.
  std::array<double, 2> size_mm{0, 0};
  std::vector<std::string> warnings;
};

// Runs the whole chain. Errors name the map: no valid point, no canvas (the region that grows
// from the centre is too small).
Result<CanvasExtraction> ExtractHeightfield(const Map3D& map, const CanvasOptions& options);

// heightfield.exr (channels h, nx, ny, valid; the frame and pitch as attributes) and back.
Status WriteHeightfield(const std::filesystem::path& path, const Heightfield& heightfield);
Result<Heightfield> ReadHeightfield(const std::filesystem::path& path);

// A heightfield directory (the heightfield stage's, the fusion's, `toile heightfield --out`): the
// canvas's heightfield, the surroundings (frame and wall, coarser) where they were measured, and
// beside them the relief's boxes and the canvas mask where the heightfield stage wrote them.
struct HeightfieldDirectory {
  static constexpr const char* kHeightfield = "heightfield.exr";
  static constexpr const char* kSurroundings = "surroundings.exr";
  static constexpr const char* kRelief = "relief.json";
  static constexpr const char* kCanvasMask = "canvas_mask.png";

  Heightfield heightfield;
  std::optional<Heightfield> surroundings;  // absent: the frame casts no shadow
};
inline constexpr const char* kHeightfieldFile = HeightfieldDirectory::kHeightfield;

// The heightfield and, where the directory holds them, the surroundings.
Result<HeightfieldDirectory> ReadHeightfieldDirectory(const std::filesystem::path& directory);
// The heightfield alone.
inline Result<Heightfield> ReadHeightfieldIn(const std::filesystem::path& directory) {
  return ReadHeightfield(directory / kHeightfieldFile);
}
// Creates the directory; writes the heightfield and the surroundings where there are any.
Status WriteHeightfieldDirectory(const std::filesystem::path& directory,
                                 const Heightfield& heightfield, const Heightfield* surroundings);

}  // namespace toile::processing
