#include "toile/processing/structured_light/decode.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "../core/test_dir.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::processing {
namespace {

using ::testing::HasSubstr;

// Camera pixel (x, y) sees projector position col = a x + b, row = c y + d. Each frame is what the
// projector shows there: Gray bits of the projector pixel, the phase at the exact sub-pixel
// position.
struct SyntheticScene {
  int width = 160, height = 120;
  double a = 0.73, b = 5.3, c = 0.61, d = 3.7;
  double black = 200, white = 3000;  // DN
  double Col(int x) const { return a * x + b; }
  double Row(int y) const { return c * y + d; }

  // `full_scale`: where the sensor clips.
  std::vector<AnyImage> Frames(const PatternDescriptor& desc, double gain = 1.0,
                               double full_scale = 65535) const {
    std::vector<AnyImage> frames;
    for (int i = 0; i < desc.size(); ++i) {
      Image<uint16_t> frame(width, height, 1);
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
          const double level = PatternLevelAt(desc, i, Col(x), Row(y));
          frame(x, y) =
              uint16_t(std::min(full_scale, std::round(gain * (black + (white - black) * level))));
        }
      frames.emplace_back(std::move(frame));
    }
    return frames;
  }
};

PatternDescriptor Descriptor() {
  PatternOptions o;
  o.width = 128;
  o.height = 80;
  o.phase_steps = 8;
  o.phase_period_px = 16;
  return DescribePatterns(o).value();
}

std::vector<const AnyImage*> Pointers(const std::vector<AnyImage>& frames) {
  std::vector<const AnyImage*> out;
  for (const auto& f : frames) out.push_back(&f);
  return out;
}

TEST(Decode, RecoversSubPixelProjectorCoordinates) {
  SyntheticScene scene;
  const auto desc = Descriptor();
  const auto frames = scene.Frames(desc);
  auto decoded = DecodeExposure(desc, Pointers(frames), 12, DecodeOptions{});
  ASSERT_TRUE(decoded) << decoded.error().message();
  int valid = 0;
  double worst = 0;
  for (int y = 0; y < scene.height; ++y)
    for (int x = 0; x < scene.width; ++x) {
      if (!decoded->valid(x, y)) continue;
      ++valid;
      worst = std::max({worst, std::abs(decoded->column(x, y) - scene.Col(x)),
                        std::abs(decoded->row(x, y) - scene.Row(y))});
      EXPECT_EQ(decoded->gray_column(x, y), std::lround(scene.Col(x))) << x << "," << y;
    }
  EXPECT_EQ(valid, scene.width * scene.height);
  EXPECT_LT(worst, 0.01) << "projector pixels";
}

TEST(Decode, ABracketKeepsTheUnsaturatedExposure) {
  SyntheticScene scene;
  const auto desc = Descriptor();
  const auto dim = scene.Frames(desc, 0.05);  // contrast 140 DN: valid, weak
  // White at 30000 DN on 12 bits: six or seven of the eight phase frames clip, too many to fit.
  const auto bright = scene.Frames(desc, 10.0, 4095);
  auto a = DecodeExposure(desc, Pointers(dim), 12, DecodeOptions{});
  auto b = DecodeExposure(desc, Pointers(bright), 12, DecodeOptions{});
  ASSERT_TRUE(a && b);
  a->exposure_index = 0;
  b->exposure_index = 1;
  EXPECT_EQ(b->ValidFraction(), 0.0);
  EXPECT_TRUE(b->flags(10, 10) & kDecodeSaturated);
  std::vector<ProjectorCoordinates> both;
  both.push_back(std::move(*a));
  both.push_back(std::move(*b));
  auto merged = MergeExposures(both);
  ASSERT_TRUE(merged);
  EXPECT_EQ(merged->ValidFraction(), 1.0);
  EXPECT_EQ(merged->exposure(10, 10), 0);
}

// A varnish's highlight of the projector saturates the white frame: the phase is fitted to the
// phase frames that stay below full scale, and the Gray code (a lit frame against a dark one)
// still reads. With the option at 1 the same pixels are refused as saturated.
TEST(Decode, ASaturatedPixelIsReadFromItsUnclippedPhaseFrames) {
  SyntheticScene scene;
  const auto desc = Descriptor();
  const auto clipped = scene.Frames(desc, 2.0, 4095);  // white at 6000 DN: three frames clip
  auto decoded = DecodeExposure(desc, Pointers(clipped), 12, DecodeOptions{});
  ASSERT_TRUE(decoded) << decoded.error().message();
  double worst = 0;
  for (int y = 0; y < scene.height; ++y)
    for (int x = 0; x < scene.width; ++x) {
      ASSERT_TRUE(decoded->valid(x, y)) << x << "," << y << ": flags " << int(decoded->flags(x, y));
      worst = std::max({worst, std::abs(decoded->column(x, y) - scene.Col(x)),
                        std::abs(decoded->row(x, y) - scene.Row(y))});
    }
  EXPECT_LT(worst, 0.01) << "projector pixels";
  DecodeOptions refuse;
  refuse.min_unclipped_phase_fraction = 1;
  auto refused = DecodeExposure(desc, Pointers(clipped), 12, refuse);
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->ValidFraction(), 0.0);
  EXPECT_TRUE(refused->flags(10, 10) & kDecodeSaturated);
  DecodeOptions nonsense;
  nonsense.min_unclipped_phase_fraction = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(DecodeExposure(desc, Pointers(clipped), 12, nonsense));
}

TEST(Decode, AllBlackGivesNoValidPixelAndNoCrash) {
  const auto desc = Descriptor();
  std::vector<AnyImage> frames;
  for (int i = 0; i < desc.size(); ++i)
    frames.emplace_back(Image<uint16_t>(64, 48, 1, uint16_t(64)));
  auto decoded = DecodeExposure(desc, Pointers(frames), 12, DecodeOptions{});
  ASSERT_TRUE(decoded);
  EXPECT_EQ(decoded->ValidFraction(), 0.0);
  EXPECT_TRUE(decoded->flags(3, 3) & kDecodeLowContrast);
}

TEST(Decode, BadInputNamesTheFrame) {
  const auto desc = Descriptor();
  SyntheticScene scene;
  auto frames = scene.Frames(desc);
  frames.pop_back();
  auto short_sequence = DecodeExposure(desc, Pointers(frames), 12, DecodeOptions{});
  ASSERT_FALSE(short_sequence);
  EXPECT_THAT(
      short_sequence.error().message(),
      HasSubstr(fmt::format("lists {} patterns but {} frames", desc.size(), desc.size() - 1)));
  frames.emplace_back(Image<uint16_t>(10, 10, 1));
  auto wrong_size = DecodeExposure(desc, Pointers(frames), 12, DecodeOptions{});
  ASSERT_FALSE(wrong_size);
  EXPECT_THAT(wrong_size.error().message(),
              HasSubstr(fmt::format("frame {} is 10x10", desc.size() - 1)));
  frames.back() = Image<uint8_t>(scene.width, scene.height, 1);
  auto wrong_depth = DecodeExposure(desc, Pointers(frames), 12, DecodeOptions{});
  ASSERT_FALSE(wrong_depth);
  EXPECT_THAT(wrong_depth.error().message(), HasSubstr("u8"));
}

TEST(Map3D, WritesAndReadsBackAndExportsPly) {
  toile::testing::TempDir dir;
  Map3D map;
  map.xyz = Image<float>(8, 6, 3, std::numeric_limits<float>::quiet_NaN());
  map.confidence = Image<float>(8, 6, 1, 0.f);
  map.valid = Image<uint8_t>(8, 6, 1, 0);
  for (int k = 0; k < 5; ++k) {
    map.xyz(k, 2, 0) = float(k);
    map.xyz(k, 2, 1) = 1.5f;
    map.xyz(k, 2, 2) = 400.25f;
    map.confidence(k, 2) = 100.f + k;
    map.valid(k, 2) = 255;
  }
  ASSERT_TRUE(WriteMap(dir / "map.exr", map));
  auto back = ReadMap(dir / "map.exr");
  ASSERT_TRUE(back) << back.error().message();
  EXPECT_EQ(back->ValidCount(), 5u);
  EXPECT_EQ(back->xyz(3, 2, 2), 400.25f);
  EXPECT_EQ(back->confidence(4, 2), 104.f);
  ASSERT_TRUE(WritePly(dir / "map.ply", map));
  auto ply = ReadFileText(dir / "map.ply");
  ASSERT_TRUE(ply);
  EXPECT_THAT(*ply, HasSubstr("element vertex 5\n"));
  EXPECT_EQ(ply->size(), ply->find("end_header\n") + 11 + 5 * 16);
  // A float EXR that is not a map is refused.
  Image<float> other(4, 4, 1, 0.f);
  ASSERT_TRUE(WriteExr(dir / "other.exr", other.view(), {"X"}));
  EXPECT_FALSE(ReadMap(dir / "other.exr"));
}

}  // namespace
}  // namespace toile::processing

#include "plane_scene.h"

namespace toile::processing {
namespace {

// The whole chain on an exact plane: every pixel the projector reaches triangulates onto the
// plane, and triangulating a bracket in one pass gives the map of merge-then-triangulate.
TEST(Chain, PlaneIsRecoveredAndTheBracketPathsAgree) {
  const auto scene = testing::PlaneScene::Make(256, 192, 128, 96);
  PatternOptions o;
  o.width = 128;
  o.height = 96;
  const auto descriptor = DescribePatterns(o).value();
  std::vector<ProjectorCoordinates> bracket;
  for (auto [black, white] : {std::pair{10.0, 120.0}, std::pair{20.0, 250.0}}) {
    const auto frames = scene.Frames(descriptor, black, white);
    std::vector<const AnyImage*> pointers;
    for (const auto& f : frames) pointers.push_back(&f);
    auto decoded = DecodeExposure(descriptor, pointers, 8, DecodeOptions{});
    ASSERT_TRUE(decoded);
    decoded->exposure_index = int(bracket.size());
    bracket.push_back(std::move(*decoded));
  }
  auto merged = MergeExposures(bracket);
  ASSERT_TRUE(merged);
  auto triangulator = Triangulator::Create(scene.calibration, TriangulationOptions{});
  ASSERT_TRUE(triangulator);
  auto from_merged = triangulator->Run(*merged);
  ASSERT_TRUE(from_merged);
  Map3D in_one_pass;
  ASSERT_TRUE(triangulator->RunInto(bracket, in_one_pass));
  size_t lit = 0, valid = 0;
  double se = 0;
  for (int y = 0; y < 192; ++y)
    for (int x = 0; x < 256; ++x) {
      EXPECT_EQ(from_merged->valid(x, y), in_one_pass.valid(x, y));
      if (!std::isfinite(scene.projector_column(x, y))) continue;
      ++lit;
      if (!in_one_pass.valid(x, y)) continue;
      ++valid;
      EXPECT_EQ(from_merged->xyz(x, y, 2), in_one_pass.xyz(x, y, 2));
      se += std::pow(in_one_pass.xyz(x, y, 2) - scene.plane_z_mm, 2);
    }
  ASSERT_GT(lit, 10000u);
  EXPECT_GT(double(valid) / lit, 0.99);
  // A coarse rig (2.2 mm projector pixels on the plane): the 8-bit rounding of the sinusoids
  // alone is about 4e-3 rad of phase, some 70 um of depth here.
  EXPECT_LT(std::sqrt(se / valid), 0.1) << "mm";
  // A calibration with a column ripple triangulates each pixel as the ripple-free calibration
  // does the column less the ripple's error there.
  RigCalibration rippled = scene.calibration;
  rippled.projector_column_ripple_px = {0.05, -0.02};
  auto with_ripple = Triangulator::Create(rippled, TriangulationOptions{});
  ASSERT_TRUE(with_ripple);
  auto a = with_ripple->Run(*merged);
  for (int y = 0; y < 192; ++y)
    for (int x = 0; x < 256; ++x)
      if (std::isfinite(merged->column(x, y)))
        merged->column(x, y) -=
            float(ColumnRipple(rippled.projector_column_ripple_px, merged->column(x, y)));
  auto b = triangulator->Run(*merged);
  ASSERT_TRUE(a && b);
  size_t compared = 0;
  for (int y = 0; y < 192; ++y)
    for (int x = 0; x < 256; ++x)
      if (a->valid(x, y) && b->valid(x, y)) {
        EXPECT_NEAR(a->xyz(x, y, 2), b->xyz(x, y, 2), 2e-3);
        ++compared;
      }
  EXPECT_GT(compared, 10000u);
}

}  // namespace
}  // namespace toile::processing

#include "toile/processing/structured_light/figures.h"

namespace toile::processing {
namespace {

TEST(Figures, DecodeFiguresArePictures) {
  toile::testing::TempDir dir;
  SyntheticScene scene;
  const auto desc = Descriptor();
  const auto frames = scene.Frames(desc);
  auto decoded = DecodeExposure(desc, Pointers(frames), 12, DecodeOptions{});
  ASSERT_TRUE(decoded);
  Map3D map;
  map.xyz = Image<float>(scene.width, scene.height, 3, 400.f);
  map.confidence = Image<float>(scene.width, scene.height, 1, 1.f);
  map.valid = Image<uint8_t>(scene.width, scene.height, 1, 255);
  for (int x = 0; x < scene.width; ++x) map.xyz(x, 7, 2) = 401.f + x * 0.01f;
  ASSERT_TRUE(WriteDecodeFigures(dir / "figures", *decoded, map));
  for (const char* name : {"depth.png", "flags.png", "exposure.png"}) {
    auto image = ReadImage(dir / "figures" / name);
    ASSERT_TRUE(image) << name << ": " << image.error().message();
    EXPECT_GE(WidthOf(*image), scene.width);
    EXPECT_GT(HeightOf(*image), scene.height) << name << ": the picture and its key under it";
  }
}

}  // namespace
}  // namespace toile::processing
