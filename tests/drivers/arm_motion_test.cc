#include "toile/drivers/arm_motion.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>

#include "toile/acquisition/plans.h"

namespace toile::drivers {
namespace {

std::vector<size_t> Listed(size_t n) {
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  return order;
}

std::vector<ArmPosition> EveryKth(const std::vector<ArmPosition>& all, size_t k) {
  std::vector<ArmPosition> out;
  for (size_t i = 0; i < all.size(); i += k) out.push_back(all[i]);
  return out;
}

TEST(ArmMotion, AMoveTakesItsTrapezoidAndTheSettle) {
  const ArmMotionProfile profile{.speed_deg_s = 90, .acceleration_deg_s2 = 360, .settle_ms = 150};
  EXPECT_DOUBLE_EQ(profile.MoveSeconds({0, 45}, {0, 45}), 0.0);
  // 180 deg: 0.25 s to full speed and 0.25 s to stop, 1.75 s at 90 deg/s in between.
  EXPECT_NEAR(profile.MoveSeconds({-90, 45}, {90, 45}), 180.0 / 90 + 0.25 + 0.15, 1e-12);
  // Both axes together: the longer one sets the time.
  EXPECT_DOUBLE_EQ(profile.MoveSeconds({0, 10}, {20, 80}), profile.MoveSeconds({0, 10}, {0, 80}));
  // 4 deg never reaches full speed: 2 sqrt(4 / 360) s.
  EXPECT_NEAR(profile.MoveSeconds({0, 10}, {4, 10}), 2 * std::sqrt(4.0 / 360) + 0.15, 1e-12);
}

TEST(ArmMotion, TheTravelOrderVisitsEachPositionOnceFromTheFirstAndShortensTheHemisphere) {
  const std::vector<ArmPosition> all = acquisition::ScanOptions{}.LampPositions();
  ASSERT_EQ(all.size(), 64u);
  // The plans' strides, with the share of the listed order's move time that the tour must beat.
  for (const auto& [stride, most] :
       {std::pair{size_t{1}, 0.55}, {size_t{4}, 0.4}, {size_t{16}, 0.75}}) {
    const auto positions = EveryKth(all, stride);
    const std::vector<size_t> order = TravelOrder(positions);
    std::vector<size_t> sorted = order;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(sorted, Listed(positions.size())) << "a permutation";
    EXPECT_EQ(order.front(), 0u);
    EXPECT_EQ(TravelOrder(positions), order) << "the same order every time";
    const double listed = TravelSeconds(positions, Listed(positions.size()));
    const double toured = TravelSeconds(positions, order);
    fmt::print(
        "every {:2}th of the 64 lamp positions: {:5.1f} s of moves as listed, {:5.1f} s in the "
        "travel order\n",
        stride, listed, toured);
    // Ring by ring, the arm goes back round each ring; taking every k-th position, it crosses
    // the hemisphere at each move.
    EXPECT_LT(toured, most * listed) << "every " << stride << "th";
  }
}

TEST(ArmMotion, TheTravelOrderOfNothingOrOnePositionIsTrivial) {
  EXPECT_TRUE(TravelOrder({}).empty());
  EXPECT_EQ(TravelOrder({{30, 40}}), std::vector<size_t>{0});
  EXPECT_EQ(TravelOrder({{30, 40}, {30, 40}}), (std::vector<size_t>{0, 1}));
}

}  // namespace
}  // namespace toile::drivers
