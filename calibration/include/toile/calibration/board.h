// Calibration boards: a ChArUco board (OpenCV's aruco module) or a plain checkerboard, found in
// an image with sub-pixel corners.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "toile/core/config.h"
#include "toile/core/error.h"
#include "toile/core/image.h"

namespace toile::calibration {

enum class BoardKind { kCheckerboard, kCharuco };

// What is printed, as the calibration stream of a recording describes it (docs/calibration.md).
struct BoardSpec {
  BoardKind type = BoardKind::kCharuco;
  int squares_x = 9;
  int squares_y = 7;
  double square_mm = 10;
  double marker_mm = 7;  // ChArUco only
  std::string dictionary = "DICT_5X5_100";

  template <typename V>
  void Fields(V& v) {
    v("type", type);
    v("squares_x", squares_x);
    v("squares_y", squares_y);
    v("square_mm", square_mm);
    v("marker_mm", marker_mm);
    v("dictionary", dictionary);
  }
  Status Validate() const;
  // Inner corners: (squares_x - 1) x (squares_y - 1).
  int CornerCount() const { return (squares_x - 1) * (squares_y - 1); }
  // Inner corner `id` in the board frame (mm, z = 0): OpenCV's numbering, row by row.
  Eigen::Vector3d Corner(int id) const;
};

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

template <>
struct toile::EnumNames<toile::calibration::BoardKind> {
  static constexpr std::pair<toile::calibration::BoardKind, std::string_view> kValues[] = {
      {toile::calibration::BoardKind::kCheckerboard, "checkerboard"},
      {toile::calibration::BoardKind::kCharuco, "charuco"}};
};
