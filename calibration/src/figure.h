// The calibration's figures: OpenCV drawings written as PNG.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>

#include "toile/core/image.h"
#include "toile/core/image_io.h"

namespace toile::calibration {

// An 8-bit BGR drawing as an RGB PNG.
inline Status WriteBgrPicture(const std::filesystem::path& path, const cv::Mat& picture) {
  Image<uint8_t> out(picture.cols, picture.rows, 3);
  for (int y = 0; y < picture.rows; ++y)
    for (int x = 0; x < picture.cols; ++x)
      for (int c = 0; c < 3; ++c) out(x, y, c) = picture.at<cv::Vec3b>(y, x)[2 - c];
  return WriteImage(path, out.view());
}

}  // namespace toile::calibration
