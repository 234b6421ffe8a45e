// ScoreCanvasMask against a drawn truth: a canvas inside a frame, a mask that keeps the canvas,
// one pixel astride its edge and one further out.
#include "toile/sim/scores.h"

#include <gtest/gtest.h>

#include "toile/sim/capture.h"

namespace toile::sim {
namespace {

TEST(Scores, ACanvasMaskCountsTheFrameKeptBeyondTheCanvassEdge) {
  Image<uint8_t> surface(12, 10, 1, uint8_t(SurfaceCode::kFrame));
  Image<uint8_t> mask(12, 10, 1, uint8_t(0));
  for (int y = 2; y < 8; ++y)
    for (int x = 3; x < 9; ++x) {
      surface(x, y) = uint8_t(SurfaceCode::kCanvas);
      mask(x, y) = 255;
    }
  mask(9, 4) = 255;   // the first frame pixel beside the canvas
  mask(2, 1) = 255;   // diagonal to the canvas's corner: beside it too
  mask(11, 4) = 255;  // two pixels beyond the edge
  auto s = ScoreCanvasMask(mask, surface);
  ASSERT_TRUE(s) << s.error().message();
  EXPECT_EQ(s->kept, 36u + 3u);
  EXPECT_EQ(s->frame_or_wall_kept, 3u);
  EXPECT_EQ(s->kept_beyond_edge, 1u);

  surface(11, 4) = uint8_t(SurfaceCode::kWall);  // the wall counts as the frame does
  EXPECT_EQ(ScoreCanvasMask(mask, surface)->kept_beyond_edge, 1u);

  auto mismatched = ScoreCanvasMask(Image<uint8_t>(12, 9, 1, uint8_t(0)), surface);
  ASSERT_FALSE(mismatched);
  EXPECT_NE(mismatched.error().message().find("12 x 9"), std::string::npos);
}

}  // namespace
}  // namespace toile::sim
