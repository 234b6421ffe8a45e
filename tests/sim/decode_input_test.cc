// Bad input to the structured-light decoding of a recording: each case gives a clear error that
// names the recording and the frame, and nothing crashes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/acquisition/plans.h"
#include "toile/processing/structured_light/patterns.h"
#include "toile/processing/structured_light/scan_decode.h"
#include "toile/processing/structured_light/triangulate.h"
#include "toile/sim/devices.h"

namespace toile::sim {
namespace {

using namespace toile::acquisition;

using ::testing::HasSubstr;
namespace fs = std::filesystem;

class DecodeInputTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new toile::testing::TempDir("DecodeInputTest");
    auto options = testing::SmallRig();
    options.scan.reflectance = false;
    auto world = SimWorld::Create(options);
    ASSERT_TRUE(world);
    descriptor_ =
        new processing::PatternDescriptor(testing::ScanInto(options, *world, *dir_ / "good"));
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete descriptor_;
  }

  // A copy of the good recording; `change` may replace a frame (or drop it: nullopt), and the
  // geometry stream may declare another descriptor.
  fs::path Copy(const std::string& name,
                const std::function<std::optional<AnyImage>(int, AnyImage)>& change,
                const nlohmann::json& descriptor = {}) {
    auto good = ReadRecording(*dir_ / "good");
    EXPECT_TRUE(good);
    fs::path path = *dir_ / name;
    auto writer = RecordingWriter::Create(path, good->start);
    EXPECT_TRUE(writer);
    const DescriptorDoc* stream = good->FindStream("geometry");
    nlohmann::json configuration = stream->configuration;
    if (!descriptor.is_null()) configuration["patterns"] = descriptor;
    EXPECT_TRUE(writer->AddStream("geometry", stream->data_keys, configuration));
    for (const auto& e : good->events) {
      auto frame = good->LoadFrame(e);
      EXPECT_TRUE(frame);
      auto replaced = change(e.data["pattern_index"], std::move(*frame));
      if (replaced) {
        EXPECT_TRUE(writer->WriteFrame("geometry", e.step_id, *replaced, e.data));
      }
    }
    EXPECT_TRUE(writer->Stop(ExitStatus::kSuccess));
    return path;
  }

  static Result<processing::GeometryDecode> Decode(const fs::path& path) {
    auto rec = ReadRecording(path);
    if (!rec) return std::unexpected(rec.error());
    return processing::DecodeGeometryScan(*rec, processing::DecodeOptions{});
  }

  static toile::testing::TempDir* dir_;
  static processing::PatternDescriptor* descriptor_;
};
toile::testing::TempDir* DecodeInputTest::dir_ = nullptr;
processing::PatternDescriptor* DecodeInputTest::descriptor_ = nullptr;

TEST_F(DecodeInputTest, GoodRecordingDecodes) {
  auto decoded = Decode(*dir_ / "good");
  ASSERT_TRUE(decoded) << decoded.error().message();
  EXPECT_GT(decoded->merged.ValidFraction(), 0.5);
}

TEST_F(DecodeInputTest, MissingPatternNamesRecordingAndPattern) {
  auto path = Copy("missing", [](int pattern, AnyImage f) -> std::optional<AnyImage> {
    if (pattern == 7) return std::nullopt;
    return f;
  });
  auto decoded = Decode(path);
  ASSERT_FALSE(decoded);
  EXPECT_THAT(decoded.error().message(), HasSubstr(path.string()));
  EXPECT_THAT(decoded.error().message(), HasSubstr("has no frame of pattern 7"));
}

TEST_F(DecodeInputTest, MissingFrameFileNamesTheFrame) {
  auto path = Copy("deleted", [](int, AnyImage f) -> std::optional<AnyImage> { return f; });
  auto rec = ReadRecording(path);
  ASSERT_TRUE(rec);
  fs::remove(rec->FramePath(rec->events[3]));
  auto decoded = Decode(path);
  ASSERT_FALSE(decoded);
  EXPECT_THAT(decoded.error().message(), HasSubstr(rec->events[3].frame));
}

TEST_F(DecodeInputTest, FramesOfAnotherSizeOrDepthAreNamed) {
  auto size = Copy("size", [](int pattern, AnyImage f) -> std::optional<AnyImage> {
    if (pattern == 4) return AnyImage(Image<uint16_t>(50, 40, 3, uint16_t(100)));
    return f;
  });
  auto decoded = Decode(size);
  ASSERT_FALSE(decoded);
  EXPECT_THAT(decoded.error().message(), HasSubstr("is 50x40 u16"));
  EXPECT_THAT(decoded.error().message(), HasSubstr("00000005_geometry.png"));
  auto depth = Copy("depth", [](int pattern, AnyImage f) -> std::optional<AnyImage> {
    if (pattern == 9) return AnyImage(Image<uint8_t>(WidthOf(f), HeightOf(f), 3, uint8_t(10)));
    return f;
  });
  decoded = Decode(depth);
  ASSERT_FALSE(decoded);
  EXPECT_THAT(decoded.error().message(), HasSubstr("u8"));
}

TEST_F(DecodeInputTest, DescriptorThatDoesNotMatchTheFramesIsRefused) {
  processing::PatternOptions more = descriptor_->options;
  more.phase_steps = 8;  // the frames were taken with 4 steps
  auto path = Copy(
      "descriptor", [](int, AnyImage f) -> std::optional<AnyImage> { return f; },
      processing::DescribePatterns(more)->ToJson());
  auto decoded = Decode(path);
  ASSERT_FALSE(decoded);
  EXPECT_THAT(decoded.error().message(), HasSubstr(path.string()));
  EXPECT_THAT(decoded.error().message(), HasSubstr("has no frame of pattern"));
  auto tampered = descriptor_->ToJson();
  tampered["patterns"][3]["kind"] = "phase";
  auto bad = Copy(
      "tampered", [](int, AnyImage f) -> std::optional<AnyImage> { return f; }, tampered);
  decoded = Decode(bad);
  ASSERT_FALSE(decoded);
  EXPECT_THAT(decoded.error().message(), HasSubstr("geometry stream"));
}

TEST_F(DecodeInputTest, AllBlackCaptureGivesAnEmptyMap) {
  auto path = Copy("black", [](int, AnyImage f) -> std::optional<AnyImage> {
    return AnyImage(Image<uint16_t>(WidthOf(f), HeightOf(f), ChannelsOf(f), uint16_t(64)));
  });
  auto decoded = Decode(path);
  ASSERT_TRUE(decoded) << decoded.error().message();
  EXPECT_EQ(decoded->merged.ValidFraction(), 0.0);
  auto map = processing::Triangulate(
      decoded->merged, SimWorld::Create(testing::SmallRig()).value()->renderer().TrueCalibration(),
      {});
  ASSERT_TRUE(map);
  EXPECT_EQ(map->ValidCount(), 0u);
}

TEST_F(DecodeInputTest, NotAGeometryScan) {
  toile::testing::TempDir other;
  auto writer = RecordingWriter::Create(other / "r", StartDoc{});
  ASSERT_TRUE(writer);
  ASSERT_TRUE(writer->AddStream("reflectance"));
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  auto decoded = Decode(other / "r");
  ASSERT_FALSE(decoded);
  EXPECT_THAT(decoded.error().message(), HasSubstr("no 'geometry' stream"));
}

}  // namespace
}  // namespace toile::sim
