// Relief classification (the paper's section 4.3): the heights above delta0 are the significant
// relief, rendered by box-based relief mapping; the rest is the bump-mapped plane. Small
// connected components (scanner noise) are dropped; the grid is cut into cells of n x n texels
// and every cell holding significant relief gets a box.
#pragma once

#include <filesystem>
#include <vector>

#include "toile/processing/heightfield/heightfield.h"

namespace toile::processing {

struct ReliefOptions {
  double delta0 = 0.3;           // the bump plane, as a fraction of the canvas's maximum height
  double min_relief_mm = 0.1;    // the bump plane never lies lower: a flat canvas has no boxes
  int cell_texels = 20;          // n
  int min_component_texels = 8;  // smaller significant components are noise
  int margin_texels = 1;         // significant relief grown by this before the cells are chosen
  // and down to this below the bump plane around it (hysteresis), so that noise at the plane's
  // level does not leave relief out of the boxes
  double margin_mm = 0.02;

  template <typename V>
  void Fields(V& v) {
    v("delta0", delta0);
    v("min_relief_mm", min_relief_mm);
    v("cell_texels", cell_texels);
    v("min_component_texels", min_component_texels);
    v("margin_texels", margin_texels);
    v("margin_mm", margin_mm);
  }
  Status Validate() const;
};

// A box in texture space: texels [u, u + width) x [v, v + height), from the bump plane to the
// canvas's maximum height; its highest point hmax at texel (umax, vmax) (below the bump plane
// in a cell that only the margin around relief in the next cell reaches).
struct ReliefBox {
  int u = 0, v = 0, width = 0, height = 0;
  float bottom_mm = 0, top_mm = 0;
  float hmax_mm = 0;
  int umax = 0, vmax = 0;
};

struct Relief {
  ReliefOptions options;
  float bump_plane_mm = 0;     // delta0 x the maximum height, at least min_relief_mm
  Image<uint8_t> above;        // 255 where h > bump_plane_mm
  Image<uint8_t> significant;  // `above` without its small components
  Image<uint8_t> boxed;        // what the boxes must hold: significant, with its margins
  std::vector<ReliefBox> boxes;
};

Result<Relief> ClassifyRelief(const Heightfield& heightfield, const ReliefOptions& options);

// The boxes a cell size gives, without the rest (for box-count tables).
size_t CountBoxes(const Relief& relief, int cell_texels);

// relief.json: the options, the bump plane and the boxes.
Status WriteRelief(const std::filesystem::path& path, const Relief& relief);

// PNG figures like the paper's Figure 2: heights as a colour map, the threshold, the cleaned
// mask, the boxes over the heights; and the canvas mask and the Sobel gradient on the camera grid.
Status WriteHeightfieldFigures(const std::filesystem::path& directory,
                               const CanvasExtraction& extraction, const Relief& relief);

}  // namespace toile::processing
