#include "toile/core/board.h"

#include <map>
#include <opencv2/aruco/dictionary.hpp>  // the enum only: nothing of the module is linked here

#include "toile/core/validate.h"

namespace toile {

Result<int> ArucoDictionary(const std::string& name) {
  static const std::map<std::string, cv::aruco::PREDEFINED_DICTIONARY_NAME> kNames = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},   {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250}, {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
      {"DICT_5X5_100", cv::aruco::DICT_5X5_100}, {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},   {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250}, {"DICT_7X7_100", cv::aruco::DICT_7X7_100}};
  const auto it = kNames.find(name);
  if (it == kNames.end()) {
    std::string known;
    for (const auto& [k, _] : kNames) known += (known.empty() ? "" : ", ") + k;
    return MakeError(ErrorCode::kInvalidArgument, "board dictionary '{}' is not one of {}", name,
                     known);
  }
  return int(it->second);
}

Status BoardSpec::Validate() const {
  Check check;
  check.InRange("squares_x", squares_x, 3, 1000)
      .InRange("squares_y", squares_y, 3, 1000)
      .Positive("square_mm", square_mm);
  if (type == BoardKind::kCharuco) {
    check.Positive("marker_mm", marker_mm)
        .That(marker_mm < square_mm, "marker_mm", "must be smaller than square_mm");
    if (auto d = ArucoDictionary(dictionary); !d)
      check.That(false, "dictionary", d.error().message());
  }
  return check.Done();
}

Eigen::Vector3d BoardSpec::Corner(int id) const {
  const int per_row = squares_x - 1;
  return {(id % per_row + 1) * square_mm, (id / per_row + 1) * square_mm, 0};
}

}  // namespace toile
