// The channel order and the keys of the images the processing stages write: a known red comes
// out red (rho_d.png, the RTI export's and import's pictures, the colour maps), a flat surface's
// normals.png is (128, 128, 255), the pictures stand upright, and the keyed figures carry their
// key under the picture.
#include <gtest/gtest.h>

#include <numbers>

#include "../core/test_dir.h"
#include "toile/core/image_io.h"
#include "toile/processing/colour_map.h"
#include "toile/processing/reflectance/reflectance.h"
#include "toile/processing/reflectance/rti.h"

namespace toile::processing {
namespace {

namespace fs = std::filesystem;

Image<uint8_t> Read(const fs::path& path) {
  auto image = ReadImageAs<uint8_t>(path);
  EXPECT_TRUE(image) << image.error().message();
  return image ? std::move(*image) : Image<uint8_t>(1, 1, 3, uint8_t(0));
}

// Maps of w x h whose bottom row (texel row 0, or image row 0 for MapRows::kDown's top) is red
// and whose other rows are blue.
ReflectanceMaps RedRowZero(int w, int h) {
  ReflectanceMaps m = ReflectanceMaps::Empty(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool red = y == 0;
      m.rho_d(x, y, 0) = float((red ? 0.8 : 0.0) / std::numbers::pi);
      m.rho_d(x, y, 1) = 0;
      m.rho_d(x, y, 2) = float((red ? 0.0 : 0.8) / std::numbers::pi);
      for (int c = 0; c < 3; ++c) m.rho_s(x, y, c) = 0;
      m.fitted(x, y) = 255;
    }
  return m;
}

TEST(Figures, ARedReflectanceComesOutRedAndUpright) {
  testing::TempDir dir;
  ASSERT_TRUE(WriteReflectanceFigures(dir / "canvas", RedRowZero(6, 4)));
  const Image<uint8_t> up = Read(dir / "canvas" / "rho_d.png");
  // Texel row 0 is the canvas's bottom: the picture's last row.
  EXPECT_GT(up(2, 3, 0), 200);
  EXPECT_LT(up(2, 3, 2), 10);
  EXPECT_LT(up(2, 0, 0), 10);
  EXPECT_GT(up(2, 0, 2), 200);
  ASSERT_TRUE(WriteReflectanceFigures(dir / "image", RedRowZero(6, 4), MapRows::kDown));
  const Image<uint8_t> down = Read(dir / "image" / "rho_d.png");
  // Image row 0 is the top.
  EXPECT_GT(down(2, 0, 0), 200);
  EXPECT_LT(down(2, 0, 2), 10);
}

TEST(Figures, AFlatSurfacesNormalPictureIsPaleBlue) {
  testing::TempDir dir;
  RtiResult rti;
  rti.maps = RedRowZero(5, 3);
  rti.maps.normal = Image<float>(5, 3, 3, 0.f);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x) rti.maps.normal(x, y, 2) = 1;
  rti.ptm = Image<float>(5, 3, 18, 0.f);
  ASSERT_TRUE(WriteRti(dir.path(), rti, {}));
  const Image<uint8_t> normals = Read(dir / "normals.png");
  EXPECT_EQ(normals(1, 1, 0), 128);
  EXPECT_EQ(normals(1, 1, 1), 128);
  EXPECT_EQ(normals(1, 1, 2), 255);
}

TEST(Figures, TheTurboMapRunsFromBlueToRed) {
  Image<float> level(2, 1, 1);
  level(0, 0) = 0.1f;
  level(1, 0) = 0.9f;
  const Image<uint8_t> c = TurboColours(level, Image<uint8_t>(2, 1, 1, uint8_t(255)));
  EXPECT_GT(c(0, 0, 2), c(0, 0, 0)) << "low: blue";
  EXPECT_GT(c(1, 0, 0), c(1, 0, 2)) << "high: red";
}

TEST(Figures, KeysGoUnderThePicture) {
  const Image<uint8_t> grey(40, 30, 1, uint8_t(77));
  const Image<uint8_t> bar = WithColourBar(grey, "depth (mm)", "far", "near");
  ASSERT_EQ(bar.channels(), 3);
  EXPECT_GT(bar.height(), 30);
  EXPECT_GE(bar.width(), 40);
  EXPECT_EQ(bar(5, 5, 0), 77) << "the picture itself, unchanged";
  // The bar's left end is the map's low (blue), its right end the high (red).
  const int low = bar.width() / 8, high = bar.width() * 7 / 8;
  int row = -1;
  for (int y = 30; y < bar.height() && row < 0; ++y)
    if (bar(low, y, 2) > 150 && bar(low, y, 0) < 120) row = y;
  ASSERT_GE(row, 0) << "a blue end of the bar";
  EXPECT_GT(bar(high, row, 0), bar(high, row, 2) + 100) << "and a red one";
  const Image<uint8_t> legend =
      WithLegend(grey, "why", {{"saturated", {230, 40, 40}}, {"no code", {0, 0, 0}}});
  EXPECT_GT(legend.height(), 30);
  bool red_swatch = false;
  for (int y = 30; y < legend.height(); ++y)
    for (int x = 0; x < legend.width(); ++x)
      red_swatch |= legend(x, y, 0) == 230 && legend(x, y, 1) == 40 && legend(x, y, 2) == 40;
  EXPECT_TRUE(red_swatch);
}

}  // namespace
}  // namespace toile::processing
