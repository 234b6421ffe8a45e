#include "toile/processing/colour_map.h"

#include <algorithm>
#include <cmath>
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

Image<uint8_t> UpsideUp(const Image<uint8_t>& image) {
  Image<uint8_t> out(image.width(), image.height(), image.channels());
  for (int j = 0; j < image.height(); ++j) {
    const uint8_t* in = image.view().row(image.height() - 1 - j);
    std::copy(in, in + size_t(image.width()) * image.channels(), out.view().row(j));
  }
  return out;
}

double SrgbEncode(double linear) {
  linear = std::clamp(linear, 0.0, 1.0);
  return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1 / 2.4) - 0.055;
}

double SrgbDecode(double v) {
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

}  // namespace toile::processing
