// The renderer against its own reference: every mode against `mesh` (the full heightfield), the
// GL backend against the CPU one, the adaptive blend's speed and smoothness.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "render_test_util.h"
#include "toile/core/image_io.h"

namespace toile::render {
namespace {

using testing::DefaultCopy;
using testing::SmallCopy;

constexpr int kWidth = 480, kHeight = 360;

Camera View(const DigitalCopy& copy, ViewDistance d, double angle) {
  ViewSpec v;
  v.distance = d;
  v.angle_deg = angle;
  return MakeCamera(copy, v, kWidth, kHeight);
}

RenderOptions Mode(RenderMode mode, const DigitalCopy& copy) {
  RenderOptions o;
  o.mode = mode;
  o.blend = copy.manifest.blend;
  return o;
}

// The GL backend, or a skip saying why it cannot start.
std::unique_ptr<Renderer> GlOrSkip(std::shared_ptr<const DigitalCopy> copy, std::string& why) {
  auto gl = MakeGlRenderer(std::move(copy));
  if (!gl) {
    why = gl.error().message();
    return nullptr;
  }
  return std::move(*gl);
}

void Save(const Frame& frame, const std::string& name) {
  if (const char* dir = std::getenv("TOILE_TEST_FIGURES")) {
    const Image<uint8_t> picture = ToPicture(frame);
    (void)WriteImage(std::filesystem::path(dir) / (name + ".png"), picture.view());
  }
}

TEST(Render, GlAgreesWithCpuInEveryMode) {
  auto copy = SmallCopy();
  ASSERT_TRUE(copy);
  std::string why;
  auto gl = GlOrSkip(copy, why);
  if (!gl) GTEST_SKIP() << why;
  auto cpu = MakeCpuRenderer(copy);
  ASSERT_TRUE(cpu);
  std::cout << gl->Name() << "\n";
  for (auto [d, angle] : {std::pair{ViewDistance::kFramed, 0.0}, {ViewDistance::kClose, kGrazingDeg},
                          {ViewDistance::kFramed, kGrazingDeg}}) {
    const Camera camera = View(*copy, d, angle);
    for (RenderMode mode : kAllModes) {
      const RenderOptions options = Mode(mode, *copy);
      auto a = (*cpu)->Render(camera, Light{}, options);
      auto b = gl->Render(camera, Light{}, options);
      ASSERT_TRUE(a && b);
      const double psnr = Psnr(*a, *b);
      std::cout << fmt::format("{:>8} {:>6} {:>4.0f} deg: gl vs cpu {:.1f} dB, boxes {} / {}\n", ModeName(mode),
                               DistanceName(d), angle, psnr, a->boxes_drawn, b->boxes_drawn);
      Save(*a, fmt::format("cpu_{}_{}_{:.0f}", ModeName(mode), DistanceName(d), angle));
      Save(*b, fmt::format("gl_{}_{}_{:.0f}", ModeName(mode), DistanceName(d), angle));
      EXPECT_GE(psnr, 40) << ModeName(mode);
      EXPECT_EQ(a->boxes_drawn, b->boxes_drawn);
    }
  }
}

}  // namespace
}  // namespace toile::render

namespace toile::render {
namespace {

// The accuracy goals on the default painting, against the mesh reference (CPU).
TEST(Render, AdaptiveMatchesTheMeshAndBumpLosesAtGrazing) {
  auto copy = testing::DefaultCopy();
  ASSERT_TRUE(copy);
  auto cpu = MakeCpuRenderer(copy);
  ASSERT_TRUE(cpu);
  std::cout << fmt::format("copy {} x {} texels, {} boxes, bump plane {:.3f} mm, max {:.3f} mm\n",
                           copy->manifest.width, copy->manifest.height, copy->boxes.size(),
                           copy->manifest.bump_plane_mm, copy->manifest.max_height_mm);
  struct Goal {
    ViewDistance d;
    double angle, adaptive_db;
  };
  for (const Goal& g : {Goal{ViewDistance::kFar, 0, 38}, Goal{ViewDistance::kFar, kGrazingDeg, 38},
                        Goal{ViewDistance::kFramed, 0, 38}, Goal{ViewDistance::kFramed, kGrazingDeg, 38},
                        Goal{ViewDistance::kClose, 0, 35}, Goal{ViewDistance::kClose, kGrazingDeg, 35}}) {
    const Camera camera = View(*copy, g.d, g.angle);
    auto mesh = (*cpu)->Render(camera, Light{}, Mode(RenderMode::kMesh, *copy));
    ASSERT_TRUE(mesh);
    Save(*mesh, fmt::format("default_mesh_{}_{:.0f}", DistanceName(g.d), g.angle));
    std::string line = fmt::format("{:>6} {:>2.0f} deg:", DistanceName(g.d), g.angle);
    double adaptive_db = 0, bump_db = 0;
    for (RenderMode mode : {RenderMode::kBump, RenderMode::kRelief, RenderMode::kHybrid, RenderMode::kAdaptive}) {
      auto frame = (*cpu)->Render(camera, Light{}, Mode(mode, *copy));
      ASSERT_TRUE(frame);
      const double db = Psnr(*frame, *mesh);
      line += fmt::format(" {} {:.1f} dB", ModeName(mode), db);
      if (mode == RenderMode::kAdaptive) {
        adaptive_db = db;
        line += fmt::format(" ({} boxes drawn, {} opaque)", frame->boxes_drawn, frame->boxes_opaque);
      }
      if (mode == RenderMode::kBump) bump_db = db;
      Save(*frame, fmt::format("default_{}_{}_{:.0f}", ModeName(mode), DistanceName(g.d), g.angle));
    }
    std::cout << line << "\n";
    EXPECT_GE(adaptive_db, g.adaptive_db) << line;
    if (g.angle == kGrazingDeg) {
      EXPECT_GE(adaptive_db - bump_db, 3) << line;
    }
  }
}

}  // namespace
}  // namespace toile::render
