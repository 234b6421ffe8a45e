// The renderer against its own reference: every mode against `mesh` (the full heightfield), the
// GL backend against the CPU one, the adaptive blend's speed and smoothness.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "toile/core/image_io.h"
#include "toile/processing/colour_map.h"
#include "truth_copy.h"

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
    // Only a machine without EGL / OpenGL 4.5 skips; a shader that does not compile fails.
    EXPECT_EQ(gl.error().code(), ErrorCode::kUnsupported) << gl.error().message();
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
  for (auto [d, angle] : {std::pair{ViewDistance::kFramed, 0.0},
                          {ViewDistance::kClose, kGrazingDeg},
                          {ViewDistance::kFramed, kGrazingDeg}}) {
    const Camera camera = View(*copy, d, angle);
    for (RenderMode mode : kAllModes) {
      const RenderOptions options = Mode(mode, *copy);
      auto a = (*cpu)->Render(camera, Light{}, options);
      auto b = gl->Render(camera, Light{}, options);
      ASSERT_TRUE(a && b);
      const double psnr = Psnr(*a, *b);
      std::cout << fmt::format("{:>8} {:>6} {:>4.0f} deg: gl vs cpu {:.1f} dB, boxes {} / {}\n",
                               ModeName(mode), DistanceName(d), angle, psnr, a->boxes_drawn,
                               b->boxes_drawn);
      Save(*a, fmt::format("cpu_{}_{}_{:.0f}", ModeName(mode), DistanceName(d), angle));
      Save(*b, fmt::format("gl_{}_{}_{:.0f}", ModeName(mode), DistanceName(d), angle));
      EXPECT_GE(psnr, 40) << ModeName(mode);
      EXPECT_EQ(a->boxes_drawn, b->boxes_drawn);
    }
  }
  // Another side, another lamp, the boxes tinted by their alpha.
  ViewSpec v;
  v.angle_deg = 50;
  v.azimuth_deg = 30;
  const Camera camera = MakeCamera(*copy, v, kWidth, kHeight);
  const Light light{.azimuth_deg = 300, .elevation_deg = 25};
  RenderOptions options = Mode(RenderMode::kAdaptive, *copy);
  options.show_boxes = true;
  auto a = (*cpu)->Render(camera, light, options);
  auto b = gl->Render(camera, light, options);
  ASSERT_TRUE(a && b);
  std::cout << fmt::format("adaptive, boxes shown, 50 deg from azimuth 30: gl vs cpu {:.1f} dB\n",
                           Psnr(*a, *b));
  EXPECT_GE(Psnr(*a, *b), 40);
  EXPECT_GT(a->boxes_drawn, 0u);
}

}  // namespace
}  // namespace toile::render

namespace toile::render {
namespace {

struct Goal {
  ViewDistance distance;
  double angle, adaptive_db;
};

// Renders every mode at each view on the default painting against the mesh reference (CPU),
// prints the figures and checks the goals.
void CheckAgainstMesh(const std::vector<Goal>& goals) {
  auto copy = testing::DefaultCopy();
  ASSERT_TRUE(copy);
  auto cpu = MakeCpuRenderer(copy);
  ASSERT_TRUE(cpu);
  std::cout << fmt::format("copy {} x {} texels, {} boxes, bump plane {:.3f} mm, max {:.3f} mm\n",
                           copy->manifest.width, copy->manifest.height, copy->boxes.size(),
                           copy->manifest.bump_plane_mm, copy->manifest.max_height_mm);
  for (const Goal& g : goals) {
    const Camera camera = View(*copy, g.distance, g.angle);
    auto mesh = (*cpu)->Render(camera, Light{}, Mode(RenderMode::kMesh, *copy));
    ASSERT_TRUE(mesh);
    Save(*mesh, fmt::format("default_mesh_{}_{:.0f}", DistanceName(g.distance), g.angle));
    std::string line = fmt::format("{:>6} {:>2.0f} deg:", DistanceName(g.distance), g.angle);
    double adaptive_db = 0, bump_db = 0;
    for (RenderMode mode :
         {RenderMode::kBump, RenderMode::kRelief, RenderMode::kHybrid, RenderMode::kAdaptive}) {
      auto frame = (*cpu)->Render(camera, Light{}, Mode(mode, *copy));
      ASSERT_TRUE(frame);
      const double db = Psnr(*frame, *mesh);
      line += fmt::format(" {} {:.1f} dB", ModeName(mode), db);
      if (mode == RenderMode::kAdaptive) {
        adaptive_db = db;
        line +=
            fmt::format(" ({} boxes drawn, {} opaque)", frame->boxes_drawn, frame->boxes_opaque);
      }
      if (mode == RenderMode::kBump) bump_db = db;
      Save(*frame,
           fmt::format("default_{}_{}_{:.0f}", ModeName(mode), DistanceName(g.distance), g.angle));
    }
    std::cout << line << "\n";
    EXPECT_GE(adaptive_db, g.adaptive_db) << line;
    // The parallax error the boxes exist to fix.
    if (g.angle == kGrazingDeg) {
      EXPECT_GE(adaptive_db - bump_db, 3) << line;
    }
  }
}

// The goals met: face-on at every distance.
TEST(Render, AdaptiveMatchesTheMeshFaceOn) {
  CheckAgainstMesh(
      {{ViewDistance::kFar, 0, 38}, {ViewDistance::kFramed, 0, 38}, {ViewDistance::kClose, 0, 35}});
}

// The grazing goals: far, framed and close (and bump alone at least 3 dB worse at each).
TEST(Render, AdaptiveMatchesTheMeshAtGrazing) {
  CheckAgainstMesh({{ViewDistance::kFar, kGrazingDeg, 38},
                    {ViewDistance::kFramed, kGrazingDeg, 38},
                    {ViewDistance::kClose, kGrazingDeg, 35}});
}

// The paper's |IB| / |CI| cannot meet both the speed goal (no box far/front) and the far/grazing
// one: it grows only by 1 / cos 70 deg from one to the other, while the boxes' relief above the
// plane ranges over 26x. Set, as its copies were, to draw no box far/front, it leaves far/grazing
// far below the goal; the parallax is what the defaults use.
TEST(Render, ThePapersMeasureMissesFarGrazingWhereTheParallaxDoesNot) {
  auto copy = testing::DefaultCopy();
  ASSERT_TRUE(copy);
  auto cpu = MakeCpuRenderer(copy);
  ASSERT_TRUE(cpu);
  RenderOptions parallax = Mode(RenderMode::kAdaptive, *copy), paper = parallax;
  paper.blend.r = BlendRatio::kIbOverCi;
  paper.blend.k = 62;  // the version 1 default: the tallest box just out far/front
  double db[2][2];
  for (int a = 0; a < 2; ++a) {
    const Camera camera = View(*copy, ViewDistance::kFar, a ? kGrazingDeg : 0);
    auto mesh = (*cpu)->Render(camera, Light{}, Mode(RenderMode::kMesh, *copy));
    ASSERT_TRUE(mesh);
    for (int m = 0; m < 2; ++m) {
      auto f = (*cpu)->Render(camera, Light{}, m ? paper : parallax);
      ASSERT_TRUE(f);
      db[m][a] = Psnr(*f, *mesh);
      std::cout << fmt::format("far {:>2.0f} deg, {}: {:.1f} dB, {} boxes drawn\n",
                               a ? kGrazingDeg : 0.0, m ? "|IB| / |CI|" : "parallax", db[m][a],
                               f->boxes_drawn);
      if (!a) {
        EXPECT_EQ(f->boxes_drawn, 0u);
      }
    }
  }
  EXPECT_GE(db[0][1], 38);
  EXPECT_LT(db[1][1], 38);
}

}  // namespace
}  // namespace toile::render

namespace toile::render {
namespace {

// The paper's point: far and face-on, the boxes fade out and the plane alone is drawn.
TEST(Render, AdaptiveIsThreeTimesFasterThanReliefFarFrontOnGl) {
  auto copy = testing::DefaultCopy();
  ASSERT_TRUE(copy);
  std::string why;
  auto gl = GlOrSkip(copy, why);
  if (!gl) GTEST_SKIP() << why;
  const Camera camera = MakeCamera(*copy, ViewSpec{.distance = ViewDistance::kFar}, 1024, 768);
  RenderOptions relief = Mode(RenderMode::kRelief, *copy),
                adaptive = Mode(RenderMode::kAdaptive, *copy);
  relief.supersampling = adaptive.supersampling = 1;
  // Interleaved, best of five, so that a busy moment of the machine does not pick the winner.
  double relief_s = 1e9, adaptive_s = 1e9;
  for (int round = 0; round < 5; ++round) {
    auto r = gl->TimeFrames(camera, Light{}, relief, 10);
    auto a = gl->TimeFrames(camera, Light{}, adaptive, 10);
    ASSERT_TRUE(r && a);
    relief_s = std::min(relief_s, *r);
    adaptive_s = std::min(adaptive_s, *a);
  }
  std::cout << fmt::format(
      "{}: far/front 1024 x 768: relief {:.2f} ms, adaptive {:.2f} ms: {:.1f}x\n", gl->Name(),
      relief_s * 1e3, adaptive_s * 1e3, relief_s / adaptive_s);
  EXPECT_GE(relief_s / adaptive_s, 3);
}

// A camera path that crosses the boxes' alpha transitions (far to 4x nearer at 35 degrees, in
// fine steps so that motion alone changes little): no 8 x 8 tile may change more than relief
// mapping's worst tile over the same step, plus a small tolerance (no popping). The control: the
// plain bump plane (no parallax-corrected look-ups) under the same boxes does pop, and the
// measure sees it.
TEST(Render, AdaptiveDoesNotPopAlongACameraPath) {
  auto copy = SmallCopy();
  ASSERT_TRUE(copy);
  auto cpu = MakeCpuRenderer(copy);
  ASSERT_TRUE(cpu);
  RenderOptions relief = Mode(RenderMode::kRelief, *copy),
                adaptive = Mode(RenderMode::kAdaptive, *copy);
  relief.supersampling = adaptive.supersampling = 2;
  RenderOptions popping = adaptive;
  popping.parallax_iterations = 0;
  constexpr int kSteps = 120;
  constexpr double kTolerance = 0.01;  // of the sRGB range, mean over a tile
  std::optional<Frame> last[3];
  double worst_excess = -1, control_excess = -1;
  size_t transitions = 0;
  for (int step = 0; step <= kSteps; ++step) {
    ViewSpec v;
    v.distance = ViewDistance::kFar;
    v.zoom = std::pow(4.0, double(step) / kSteps);
    v.angle_deg = 35;
    const Camera camera = MakeCamera(*copy, v, 200, 150);
    std::optional<Frame> now[3];
    for (int k = 0; k < 3; ++k) {
      auto f = (*cpu)->Render(camera, Light{}, k == 0 ? relief : k == 1 ? adaptive : popping);
      ASSERT_TRUE(f);
      now[k] = std::move(*f);
    }
    transitions += now[1]->boxes_drawn - now[1]->boxes_opaque;
    if (last[0]) {
      const double dr = MaxBlockDifference(*now[0], *last[0]),
                   da = MaxBlockDifference(*now[1], *last[1]),
                   dp = MaxBlockDifference(*now[2], *last[2]);
      worst_excess = std::max(worst_excess, da - dr);
      control_excess = std::max(control_excess, dp - dr);
      EXPECT_LE(da, dr + kTolerance)
          << "step " << step << ": a tile of adaptive changed " << da << ", relief " << dr;
    }
    for (int k = 0; k < 3; ++k) last[k] = std::move(now[k]);
  }
  std::cout << fmt::format(
      "{} box-frames partly blended along the path; worst tile change over relief's: "
      "adaptive {:.4f}, the plain bump plane's {:.4f} (tolerance {})\n",
      transitions, worst_excess, control_excess, kTolerance);
  EXPECT_GT(transitions, 0u);             // the path does cross transitions
  EXPECT_GT(control_excess, kTolerance);  // and the measure would see popping
}

TEST(Render, AnIsolatedPixelIsFoundWhereAHighlightThatSpreadsIsNot) {
  Frame frame;
  frame.rgb = Image<float>(12, 10, 3, 0.2f);
  frame.coverage = Image<uint8_t>(12, 10, 1, 255);
  EXPECT_EQ(FindIsolatedPixels(frame, 0.0).count, 0u) << "a flat frame has none";
  // A spread highlight: a 3 x 3 patch stands above its surroundings, no pixel above all its own.
  for (int y = 2; y <= 4; ++y)
    for (int x = 2; x <= 4; ++x)
      for (int c = 0; c < 3; ++c) frame.rgb(x, y, c) = 0.9f;
  EXPECT_EQ(FindIsolatedPixels(frame, 0.0).count, 0u);
  // One texel's green lobe, alone.
  frame.rgb(8, 6, 1) = 1.0f;
  const IsolatedPixels found = FindIsolatedPixels(frame, 0.1);
  EXPECT_EQ(found.count, 1u);
  EXPECT_EQ(found.max_x, 8);
  EXPECT_EQ(found.max_y, 6);
  EXPECT_NEAR(found.max_excess, 1.0 - processing::SrgbEncode(0.2), 1e-6);
  // Beside what the copy did not draw, a pixel is not judged.
  frame.coverage(9, 7) = 0;
  EXPECT_EQ(FindIsolatedPixels(frame, 0.1).count, 0u);
}

TEST(Render, RefusesBadOptionsAndNames) {
  RenderOptions o;
  o.min_linear_steps = 0;
  auto s = o.Validate();
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().key(), "min_linear_steps");
  o = {};
  o.blend.eps_max = o.blend.eps_min;
  EXPECT_FALSE(o.Validate());
  EXPECT_FALSE(ParseMode("voxel"));
  EXPECT_FALSE(ParseDistance("near"));
  EXPECT_FALSE(ParseAngle("90"));
  EXPECT_FALSE(ParseLight("135"));
  EXPECT_FALSE(ParseLight("135,-5"));
  EXPECT_DOUBLE_EQ(*ParseAngle("grazing"), kGrazingDeg);
  EXPECT_EQ(*ParseMode("adaptive"), RenderMode::kAdaptive);
  EXPECT_FALSE(MakeCpuRenderer(nullptr));
}

}  // namespace
}  // namespace toile::render
