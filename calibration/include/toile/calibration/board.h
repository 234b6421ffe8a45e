// Calibration boards (toile/core/board.h) found in an image, with sub-pixel corners.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "toile/core/board.h"
#include "toile/core/config.h"
#include "toile/core/error.h"
#include "toile/core/image.h"

namespace toile::calibration {

// The inner corners found in one image: ids (0 .. CornerCount() - 1) and pixel positions.
struct BoardObservation {
  std::vector<int> ids;
  std::vector<Eigen::Vector2d> pixels;
  size_t size() const { return ids.size(); }
};

struct DetectionOptions {
  int min_corners = 12;           // fewer: the board is not found
  int subpixel_window_px = 7;     // half-size of the corner refinement window, at most 0.15 square
  double subpixel_blur_px = 2.5;  // Gaussian sigma before the refinement, at most 0.06 square
  template <typename V>
  void Fields(V& v) {
    v("min_corners", min_corners);
    v("subpixel_window_px", subpixel_window_px);
    v("subpixel_blur_px", subpixel_blur_px);
  }
  Status Validate() const;
};

// The board in a grey image (any depth; scaled to 8 bits for the marker detection, the corners
// refined on the full-depth image). kNotFound when fewer than min_corners corners are found.
Result<BoardObservation> DetectBoard(const AnyImage& image, const BoardSpec& board,
                                     const DetectionOptions& options);

}  // namespace toile::calibration
