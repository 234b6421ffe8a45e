#include "toile/calibration/board.h"

#include <map>
#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "toile/core/validate.h"

namespace toile::calibration {
namespace {

// The image as one float channel (the mean of its channels), and as 8 bits stretched between
// its 1st and 99.5th percentiles for the detectors.
std::pair<cv::Mat, cv::Mat> GreyImages(const AnyImage& image) {
  cv::Mat grey = std::visit(
      [](const auto& im) {
        cv::Mat m;
        auto mean = MeanOfChannels(im.view());
        ToMat(mean).convertTo(m, CV_32F);
        return m;
      },
      image);
  std::vector<float> values(grey.begin<float>(), grey.end<float>());
  const size_t lo_i = values.size() / 100, hi_i = values.size() * 995 / 1000;
  std::nth_element(values.begin(), values.begin() + lo_i, values.end());
  const float lo = values[lo_i];
  std::nth_element(values.begin(), values.begin() + hi_i, values.end());
  const float hi = std::max(values[hi_i], lo + 1e-6f);
  cv::Mat u8;
  grey.convertTo(u8, CV_8U, 255.0 / (hi - lo), -lo * 255.0 / (hi - lo));
  return {grey, u8};
}

}  // namespace

Status DetectionOptions::Validate() const {
  return Check()
      .AtLeast("min_corners", min_corners, 4)
      .InRange("subpixel_window_px", subpixel_window_px, 1, 50)
      .InRange("subpixel_blur_px", subpixel_blur_px, 0.0, 20.0)
      .Done();
}

Result<BoardObservation> DetectBoard(const AnyImage& image, const BoardSpec& board,
                                     const DetectionOptions& options) {
  TOILE_RETURN_IF_ERROR(board.Validate());
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (DepthOf(image) == PixelDepth::kF32 && WidthOf(image) == 0) {
    return MakeError(ErrorCode::kInvalidArgument, "an empty image has no board");
  }
  auto [grey, u8] = GreyImages(image);
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  if (board.type == BoardKind::kCharuco) {
    TOILE_ASSIGN_OR_RETURN(const int dictionary_id, ArucoDictionary(board.dictionary));
    const auto dictionary = cv::aruco::getPredefinedDictionary(dictionary_id);
    auto charuco =
        cv::aruco::CharucoBoard::create(board.squares_x, board.squares_y, float(board.square_mm),
                                        float(board.marker_mm), dictionary);
    std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
    std::vector<int> marker_ids;
    auto parameters = cv::aruco::DetectorParameters::create();
    cv::aruco::detectMarkers(u8, dictionary, marker_corners, marker_ids, parameters, rejected);
    if (!marker_ids.empty()) {
      cv::Mat c, i;
      cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, u8, charuco, c, i);
      if (!i.empty()) {
        for (int k = 0; k < c.rows; ++k) {
          corners.push_back(c.at<cv::Point2f>(k));
          ids.push_back(i.at<int>(k));
        }
      }
    }
  } else {
    const cv::Size pattern(board.squares_x - 1, board.squares_y - 1);
    if (cv::findChessboardCornersSB(u8, pattern, corners, cv::CALIB_CB_ACCURACY)) {
      for (int k = 0; k < int(corners.size()); ++k) ids.push_back(k);
    } else {
      corners.clear();
    }
  }
  if (int(corners.size()) < options.min_corners) {
    return MakeError(
        ErrorCode::kNotFound,
        "the {} board is not in the image: {} of its {} corners found (at least {} needed)",
        EnumToString(board.type), corners.size(), board.CornerCount(), options.min_corners);
  }
  // Sub-pixel refinement on the full-depth image, smoothed against noise and the sensor's
  // aliasing of the edges; window and smoothing stay within the plain checker around a corner
  // (a ChArUco marker starts (square - marker) / 2 from it), judged by the squares' size in pixels.
  std::vector<double> spacing;
  for (size_t a = 0; a < corners.size(); ++a) {
    double nearest = 1e30;
    for (size_t b = 0; b < corners.size(); ++b)
      if (a != b) nearest = std::min(nearest, double(cv::norm(corners[a] - corners[b])));
    spacing.push_back(nearest);
  }
  std::nth_element(spacing.begin(), spacing.begin() + spacing.size() / 2, spacing.end());
  const double square_px = spacing[spacing.size() / 2];
  const int r = std::max(2, std::min(options.subpixel_window_px, int(0.15 * square_px)));
  const double blur = std::min(options.subpixel_blur_px, 0.06 * square_px);
  if (blur > 0.3) cv::GaussianBlur(grey, grey, cv::Size(0, 0), blur);
  cv::cornerSubPix(grey, corners, cv::Size(r, r), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  BoardObservation out;
  for (size_t k = 0; k < corners.size(); ++k) {
    out.ids.push_back(ids[k]);
    out.pixels.emplace_back(corners[k].x, corners[k].y);
  }
  return out;
}

}  // namespace toile::calibration
