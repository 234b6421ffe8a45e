// A calibration board as printed: a ChArUco board (OpenCV's aruco module) or a checkerboard.
// The simulator draws it, the calibration finds it; a calibration stream describes it with
// these keys (docs/calibration.md).
#pragma once

#include <Eigen/Core>
#include <string>

#include "toile/core/config.h"
#include "toile/core/error.h"

namespace toile {

enum class BoardKind { kCheckerboard, kCharuco };
template <>
struct EnumNames<BoardKind> {
  static constexpr std::pair<BoardKind, std::string_view> kValues[] = {
      {BoardKind::kCheckerboard, "checkerboard"}, {BoardKind::kCharuco, "charuco"}};
};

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
  double width_mm() const { return squares_x * square_mm; }
  double height_mm() const { return squares_y * square_mm; }
  // Inner corners: (squares_x - 1) x (squares_y - 1).
  int CornerCount() const { return (squares_x - 1) * (squares_y - 1); }
  // Inner corner `id` in the board frame (mm, z = 0): OpenCV's numbering, row by row.
  Eigen::Vector3d Corner(int id) const;
};

// The value of cv::aruco::PREDEFINED_DICTIONARY_NAME for a dictionary's name; the error lists
// the names known.
Result<int> ArucoDictionary(const std::string& name);

}  // namespace toile
