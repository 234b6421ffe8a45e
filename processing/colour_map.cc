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

namespace {

constexpr int kMinKeyWidth = 360;  // room for the key's text under a small picture
constexpr double kFontScale = 0.4;
const cv::Scalar kText(235, 235, 235);

// The picture (grey or RGB) over a dark strip of `strip` rows, at least kMinKeyWidth wide.
cv::Mat OverStrip(const Image<uint8_t>& picture, int strip) {
  const int w = std::max(picture.width(), kMinKeyWidth);
  cv::Mat out(picture.height() + strip, w, CV_8UC3, cv::Scalar(24, 24, 24));
  for (int y = 0; y < picture.height(); ++y)
    for (int x = 0; x < picture.width(); ++x)
      for (int c = 0; c < 3; ++c)
        out.at<cv::Vec3b>(y, x)[c] = picture(x, y, picture.channels() >= 3 ? c : 0);
  return out;
}

void Text(cv::Mat& m, std::string_view text, cv::Point at) {
  cv::putText(m, std::string(text), at, cv::FONT_HERSHEY_SIMPLEX, kFontScale, kText, 1,
              cv::LINE_AA);
}

Image<uint8_t> FromMat(const cv::Mat& m) {
  Image<uint8_t> out(m.cols, m.rows, 3);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      for (int c = 0; c < 3; ++c) out(x, y, c) = m.at<cv::Vec3b>(y, x)[c];
  return out;
}

}  // namespace

Image<uint8_t> WithColourBar(const Image<uint8_t>& picture, std::string_view title,
                             std::string_view low, std::string_view high) {
  constexpr int kStrip = 52, kBar = 12;
  cv::Mat out = OverStrip(picture, kStrip);
  const int top = picture.height();
  Text(out, title, {6, top + 14});
  const int x0 = 6, x1 = out.cols - 6;
  Image<float> ramp(x1 - x0, 1, 1);
  for (int x = 0; x < ramp.width(); ++x) ramp(x, 0) = float(x) / float(ramp.width() - 1);
  const Image<uint8_t> bar = TurboColours(ramp, Image<uint8_t>(ramp.width(), 1, 1, uint8_t(255)));
  for (int y = top + 20; y < top + 20 + kBar; ++y)
    for (int x = x0; x < x1; ++x)
      for (int c = 0; c < 3; ++c) out.at<cv::Vec3b>(y, x)[c] = bar(x - x0, 0, c);
  Text(out, low, {x0, top + kStrip - 5});
  int baseline = 0;
  const cv::Size size =
      cv::getTextSize(std::string(high), cv::FONT_HERSHEY_SIMPLEX, kFontScale, 1, &baseline);
  Text(out, high, {x1 - size.width, top + kStrip - 5});
  return FromMat(out);
}

Image<uint8_t> WithLegend(const Image<uint8_t>& picture, std::string_view title,
                          const std::vector<LegendEntry>& entries) {
  constexpr int kRow = 16, kColumns = 2;
  const int rows = int(entries.size() + kColumns - 1) / kColumns;
  cv::Mat out = OverStrip(picture, 22 + rows * kRow);
  const int top = picture.height(), column = (out.cols - 12) / kColumns;
  Text(out, title, {6, top + 14});
  for (size_t i = 0; i < entries.size(); ++i) {
    const int x = 6 + int(i % kColumns) * column, y = top + 20 + int(i / kColumns) * kRow;
    const auto& rgb = entries[i].rgb;
    cv::rectangle(out, {x, y + 2}, {x + 10, y + 12}, cv::Scalar(rgb[0], rgb[1], rgb[2]),
                  cv::FILLED);
    cv::rectangle(out, {x, y + 2}, {x + 10, y + 12}, kText, 1);
    Text(out, entries[i].name, {x + 16, y + 12});
  }
  return FromMat(out);
}

}  // namespace toile::processing
