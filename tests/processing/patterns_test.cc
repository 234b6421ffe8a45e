#include "toile/processing/structured_light/patterns.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>

namespace toile::processing {
namespace {

using ::testing::HasSubstr;

TEST(GrayCode, RoundTripsAndChangesOneBitAtATime) {
  for (uint32_t v = 0; v < 5000; ++v) {
    EXPECT_EQ(FromGray(ToGray(v)), v);
    EXPECT_EQ(std::popcount(ToGray(v) ^ ToGray(v + 1)), 1);
  }
}

TEST(Patterns, SequenceForAnyResolution) {
  PatternOptions o;
  o.width = 912;
  o.height = 1140;
  o.phase_steps = 4;
  auto d = DescribePatterns(o);
  ASSERT_TRUE(d) << d.error().message();
  EXPECT_EQ(d->column_bits, 10);  // 2^10 >= 912
  EXPECT_EQ(d->row_bits, 11);     // 2^11 >= 1140
  EXPECT_EQ(d->size(), 2 + 2 * 10 + 2 * 11 + 4 + 4);
  EXPECT_EQ(d->Find(PatternKind::kWhite), 0);
  EXPECT_EQ(d->Find(PatternKind::kBlack), 1);
  const int bit3 = d->Find(PatternKind::kGray, PatternAxis::kColumns, 3);
  const int bit3_inverse = d->Find(PatternKind::kGrayInverse, PatternAxis::kColumns, 3);
  ASSERT_GE(bit3, 0);
  auto a = RenderPattern(*d, bit3), b = RenderPattern(*d, bit3_inverse);
  for (int x = 0; x < o.width; ++x) {
    const bool on = (ToGray(x) >> (10 - 1 - 3)) & 1;
    EXPECT_EQ(a(x, 17), on ? 255 : 0);
    EXPECT_EQ(b(x, 17), on ? 0 : 255);
  }
  // Decoding every Gray bit of a column gives the column back.
  for (int x : {0, 1, 2, 511, 512, 911}) {
    uint32_t gray = 0;
    for (int bit = 0; bit < d->column_bits; ++bit) {
      gray =
          (gray << 1) |
          (RenderPattern(*d, d->Find(PatternKind::kGray, PatternAxis::kColumns, bit))(x, 5) > 127);
    }
    EXPECT_EQ(FromGray(gray), uint32_t(x));
  }
}

TEST(Patterns, PhaseShiftHasThePeriodAndTheShift) {
  PatternOptions o;
  o.width = 256;
  o.height = 64;
  o.phase_period_px = 16;
  o.phase_steps = 4;
  auto d = DescribePatterns(o);
  ASSERT_TRUE(d);
  auto p0 = RenderPattern(*d, d->Find(PatternKind::kPhase, PatternAxis::kColumns, -1, 0));
  auto p1 = RenderPattern(*d, d->Find(PatternKind::kPhase, PatternAxis::kColumns, -1, 1));
  for (int x = 0; x < 240; ++x) {
    EXPECT_EQ(p0(x, 0), p0(x + 16, 0));
    EXPECT_NEAR(p1(x, 3), p0((x + 12) % 256, 3), 1);  // a quarter period later
  }
}

TEST(Patterns, DescriptorRoundTripsAndRefusesAMismatch) {
  auto d = DescribePatterns(PatternOptions{});
  ASSERT_TRUE(d);
  nlohmann::json json = d->ToJson();
  auto back = PatternDescriptor::FromJson(json);
  ASSERT_TRUE(back) << back.error().message();
  EXPECT_EQ(back->size(), d->size());
  json["patterns"][5]["bit"] = 7;
  auto bad = PatternDescriptor::FromJson(json);
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error().message(), HasSubstr("entry 5"));
  EXPECT_FALSE(PatternDescriptor::FromJson(nlohmann::json{{"type", "other"}}));
}

TEST(Patterns, OptionsAreValidated) {
  PatternOptions o;
  o.phase_steps = 3;
  auto d = DescribePatterns(o);
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().key(), "phase_steps");
  o.phase_steps = 4;
  o.phase_period_px = 12;
  EXPECT_EQ(DescribePatterns(o).error().key(), "phase_period_px");
}

}  // namespace
}  // namespace toile::processing
