#include "toile/sim/painting.h"

#include <gtest/gtest.h>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"

namespace toile::sim {
namespace {

TEST(Painting, SameSeedSameBytesOtherSeedOtherPainting) {
  const auto rig = testing::SmallRig();
  auto a = GeneratePainting(rig.painting);
  auto b = GeneratePainting(rig.painting);
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(std::equal(a->height_mm.values().begin(), a->height_mm.values().end(),
                         b->height_mm.values().begin()));
  EXPECT_TRUE(std::equal(a->material_id.values().begin(), a->material_id.values().end(),
                         b->material_id.values().begin()));
  PaintingOptions other = rig.painting;
  other.seed += 1;
  auto c = GeneratePainting(other);
  ASSERT_TRUE(c);
  EXPECT_FALSE(std::equal(a->height_mm.values().begin(), a->height_mm.values().end(),
                          c->height_mm.values().begin()));
}

TEST(Painting, HasTheReliefAndMaterialsAsked) {
  PaintingOptions options;  // the default painting
  options.width_mm = 40;
  options.height_mm = 30;
  auto p = GeneratePainting(options);
  ASSERT_TRUE(p) << p.error().message();
  EXPECT_EQ(p->canvas_width, 400);
  EXPECT_EQ(p->canvas_height, 300);
  // Impasto up to about 2 mm above the weave; the frame well above the canvas; the wall below.
  EXPECT_GT(p->canvas_max_height_mm, 0.5f);
  EXPECT_LT(p->canvas_max_height_mm, 3.0f);
  float frame_top = -1e9f, wall = 1e9f;
  int dark = 0, bright = 0, canvas = 0;
  double k_min = 1e9, k_max = 0;
  for (int j = 0; j < p->height(); ++j) {
    for (int i = 0; i < p->width(); ++i) {
      const auto region = Region(p->region(i, j));
      if (region == Region::kFrame) frame_top = std::max(frame_top, p->height_mm(i, j));
      if (region == Region::kWall) wall = std::min(wall, p->height_mm(i, j));
      if (region != Region::kCanvas) continue;
      ++canvas;
      const auto& m = p->MaterialAt(i, j);
      const double albedo = m.rho_d[1] * M_PI;
      dark += albedo < 0.035;
      bright += albedo > 0.85;
      k_min = std::min(k_min, m.lobe.k);
      k_max = std::max(k_max, m.lobe.k);
    }
  }
  EXPECT_GE(frame_top, 10.0f);
  EXPECT_NEAR(wall, -options.wall_depth_mm, 1e-6);
  EXPECT_GT(double(dark) / canvas, 0.04) << "very dark paint must cover a real part of the canvas";
  EXPECT_GT(double(bright) / canvas, 0.04)
      << "very bright paint must cover a real part of the canvas";
  EXPECT_LT(k_min, 20);
  EXPECT_GT(k_max, 100);
}

TEST(Painting, GroundTruthFilesReadBack) {
  toile::testing::TempDir dir;
  auto p = GeneratePainting(testing::SmallRig().painting);
  ASSERT_TRUE(p);
  ASSERT_TRUE(WriteGroundTruth(*p, dir.path()));
  auto height = ReadExr(dir / TruthDirectory::kHeight, {"h"});
  ASSERT_TRUE(height) << height.error().message();
  EXPECT_EQ(height->pixels.width(), p->canvas_width);
  EXPECT_EQ(height->pixels(10, 20), p->height_mm(10 + p->canvas_x0, 20 + p->canvas_y0));
  auto lobe = ReadExr(dir / "lobe.exr", {"Cx", "Cy", "Cz", "k"});
  ASSERT_TRUE(lobe);
  EXPECT_EQ(lobe->pixels(3, 4, 3), float(p->MaterialAt(3 + p->canvas_x0, 4 + p->canvas_y0).lobe.k));
  for (const char* f :
       {"normals.exr", "rho_d.exr", "rho_s.exr", "canvas_mask.png", "preview.png", "truth.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / f)) << f;
  }
  auto geometry = ReadTruthGeometry(dir.path());
  ASSERT_TRUE(geometry) << geometry.error().message();
  EXPECT_EQ(geometry->pitch_mm, p->pitch_mm);
  EXPECT_EQ(geometry->height(10, 20), height->pixels(10, 20));
  EXPECT_EQ(geometry->normal.channels(), 3);
  // A truth without its normals, in an older layout, or without its pitch: errors that name the
  // file.
  std::filesystem::remove(dir / TruthDirectory::kNormals);
  auto no_normals = ReadTruthGeometry(dir.path());
  ASSERT_FALSE(no_normals);
  EXPECT_NE(no_normals.error().message().find(TruthDirectory::kNormals), std::string::npos)
      << no_normals.error().message();
  // A truth in the older layout (its height map heightfield.exr): the error says so.
  std::filesystem::rename(dir / TruthDirectory::kHeight, dir / "heightfield.exr");
  auto old_layout = ReadTruthGeometry(dir.path());
  ASSERT_FALSE(old_layout);
  EXPECT_NE(old_layout.error().message().find("older Toile"), std::string::npos)
      << old_layout.error().message();
  ASSERT_TRUE(WriteFileAtomic(dir / TruthDirectory::kFacts, "{\"pitch_mm\": -1}"));
  auto no_pitch = ReadTruthGeometry(dir.path());
  ASSERT_FALSE(no_pitch);
  EXPECT_NE(no_pitch.error().message().find("pitch_mm"), std::string::npos)
      << no_pitch.error().message();
}

TEST(Painting, BadOptionsNameTheField) {
  PaintingOptions options;
  options.pitch_mm = 0;
  auto p = GeneratePainting(options);
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().key(), "pitch_mm");
}

}  // namespace
}  // namespace toile::sim
