#include "colour_map.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

namespace toile::processing {

Image<uint8_t> TurboColours(const Image<float>& level, const Image<uint8_t>& valid) {
  const int w = level.width(), h = level.height();
  Image<uint8_t> bytes(w, h, 1, uint8_t(0));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (valid(x, y)) bytes(x, y) = uint8_t(std::clamp(level(x, y), 0.f, 1.f) * 255);
  cv::Mat coloured;
  cv::applyColorMap(ToMat(bytes), coloured, cv::COLORMAP_TURBO);
  cv::cvtColor(coloured, coloured, cv::COLOR_BGR2RGB);
  Image<uint8_t> out(w, h, 3, uint8_t(0));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (valid(x, y))
        for (int c = 0; c < 3; ++c) out(x, y, c) = coloured.at<cv::Vec3b>(y, x)[c];
  return out;
}

}  // namespace toile::processing
