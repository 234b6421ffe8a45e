// OpenCV contrib's Gray-code decoding set beside ours on the same captures: a synthetic camera
// whose pixel (x, y) sees projector pixel round(a x + b), round(c y + d), with noise. Shared by
// the equivalence test and the decode benchmark.
#pragma once

#include <opencv2/structured_light.hpp>
#include <random>
#include <vector>

#include "toile/processing/structured_light/decode.h"

namespace toile::processing::testing {

struct GrayCodeCaptures {
  PatternDescriptor descriptor;  // ours, Gray code only
  std::vector<AnyImage> frames;  // in our descriptor's order
  std::vector<cv::Mat> opencv;   // the same frames in OpenCV's order (patterns, then black, white)
  cv::Ptr<cv::structured_light::GrayCodePattern> opencv_decoder;
};

inline GrayCodeCaptures MakeGrayCodeCaptures(int camera_width, int camera_height,
                                             int projector_width, int projector_height,
                                             uint64_t seed) {
  GrayCodeCaptures out;
  PatternOptions options;
  options.width = projector_width;
  options.height = projector_height;
  options.phase_steps = 0;
  out.descriptor = DescribePatterns(options).value();
  out.opencv_decoder =
      cv::structured_light::GrayCodePattern::create(projector_width, projector_height);
  std::vector<cv::Mat> opencv_patterns;
  out.opencv_decoder->generate(opencv_patterns);
  // Which of our patterns each of OpenCV's is: the one with the same pixels.
  std::vector<Image<uint8_t>> ours;
  for (int i = 0; i < out.descriptor.size(); ++i) ours.push_back(RenderPattern(out.descriptor, i));
  std::vector<int> ours_for_opencv;
  for (const cv::Mat& p : opencv_patterns) {
    int match = -1;
    for (int i = 0; i < out.descriptor.size() && match < 0; ++i) {
      cv::Mat mine(projector_height, projector_width, CV_8U, ours[i].data());
      cv::Mat a, b;
      cv::threshold(p, a, 127, 255, cv::THRESH_BINARY);
      cv::threshold(mine, b, 127, 255, cv::THRESH_BINARY);
      if (cv::countNonZero(a != b) == 0) match = i;
    }
    ours_for_opencv.push_back(match);
  }
  // The captures.
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.f, 2.5f);
  const double a = 0.49, b = 3.2, c = 0.47, d = 2.7;
  std::vector<cv::Mat> captured(out.descriptor.size());
  for (int i = 0; i < out.descriptor.size(); ++i) {
    Image<uint8_t> frame(camera_width, camera_height, 1);
    for (int y = 0; y < camera_height; ++y) {
      const int row = std::min(projector_height - 1, int(std::lround(c * y + d)));
      for (int x = 0; x < camera_width; ++x) {
        const int col = std::min(projector_width - 1, int(std::lround(a * x + b)));
        const float level = ours[i](col, row) > 127 ? 210.f : 25.f;
        frame(x, y) = uint8_t(std::clamp(level + noise(rng), 0.0f, 255.0f));
      }
    }
    captured[i] = ToMat(frame).clone();
    out.frames.emplace_back(std::move(frame));
  }
  for (int index : ours_for_opencv) out.opencv.push_back(index >= 0 ? captured[index] : cv::Mat());
  return out;
}

}  // namespace toile::processing::testing
