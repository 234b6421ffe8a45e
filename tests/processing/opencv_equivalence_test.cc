// Our Gray-code decoding gives the same whole projector pixels as OpenCV contrib's
// GrayCodePattern::getProjPixel wherever both call a pixel valid.
#include <gtest/gtest.h>

#include "opencv_gray_code.h"

namespace toile::processing {
namespace {

TEST(OpenCvGrayCode, SameWholePixelsWhereBothAreValid) {
  auto captures = testing::MakeGrayCodeCaptures(320, 240, 200, 150, 1);
  for (const auto& m : captures.opencv)
    ASSERT_FALSE(m.empty()) << "an OpenCV pattern has no twin in ours";
  std::vector<const AnyImage*> frames;
  for (const auto& f : captures.frames) frames.push_back(&f);
  auto decoded = DecodeExposure(captures.descriptor, frames, 8, DecodeOptions{});
  ASSERT_TRUE(decoded);
  int both = 0, differ = 0;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      cv::Point p;
      const bool opencv_error = captures.opencv_decoder->getProjPixel(captures.opencv, x, y, p);
      if (opencv_error || !decoded->valid(x, y)) continue;
      ++both;
      differ += p.x != int(decoded->gray_column(x, y)) || p.y != int(decoded->gray_row(x, y));
    }
  EXPECT_GT(both, 320 * 240 * 9 / 10);
  EXPECT_EQ(differ, 0);
}

}  // namespace
}  // namespace toile::processing
