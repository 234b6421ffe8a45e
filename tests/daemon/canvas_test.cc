// toiled's heightfield on the small rig is the canvas: no pixel of the frame or the wall beyond
// the canvas's edge in its mask (against the simulator's per-pixel truth), its maximum height
// within 10 % of the truth's, and a canvas larger or smaller than the configured size reported in
// products.json. Run on etc/sim-rig-small.yaml (whose 6 mm frame has a 3.7 mm rabbet lip), as
// placed there and with another painting, tilted and moved.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../core/test_dir.h"
#include "small_rig.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/sim/capture.h"
#include "toile/sim/scores.h"

namespace toile {
namespace {

namespace fs = std::filesystem;

struct Placement {
  const char* name;
  int seed;
  std::string placement;  // the rig's placement section, or empty
};

class SmallRigCanvas : public ::testing::TestWithParam<Placement> {};

std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// sim-rig-small.yaml with the painting's seed and placement, and toiled's configuration for it: the
// demo's plan, the canvas's expected size.
fs::path WriteDemoRig(const fs::path& dir, const Placement& p, const std::string& expected_size) {
  std::string rig = ReadText(std::string(TOILE_SOURCE_DIR) + "/etc/sim-rig-small.yaml");
  const std::string seed = "  seed: 5\n";
  rig.replace(rig.find(seed), seed.size(), "  seed: " + std::to_string(p.seed) + "\n");
  std::ofstream(dir / "rig.yaml") << rig << p.placement;
  std::ofstream(dir / "toiled.yaml")
      << testing::SimDevices() << "scan:\n"
      << "  geometry_exposures_us: [4000, 12000]\n"
      << "  reflectance_exposures_us: [5000]\n"
      << "  phase_steps: 4\n"
      << "  rings: [{elevation_deg: 25, count: 8}, {elevation_deg: 50, count: 6}, "
         "{elevation_deg: 75, count: 4}]\n"
      << "storage: {margin_mb: 1}\n"
      << "processing:\n"
      << "  heightfield: {canvas: {max_relief_mm: 3, expected_size_mm: " << expected_size
      << "}}\n";  // as etc/toile-sim-small.yaml: the frame's lip is 3.7 mm
  return dir / "toiled.yaml";
}

// toiled with `args` to its end: its exit status.
int RunToiled(const std::vector<std::string>& args, const fs::path& log) {
  const pid_t pid = testing::SpawnToiled(args, log);
  return pid > 0 ? testing::WaitExit(pid) : -1;
}

TEST_P(SmallRigCanvas, ToiledsHeightfieldIsTheCanvas) {
  testing::TempDir dir;
  const fs::path config = WriteDemoRig(dir.path(), GetParam(), "[20, 15]");
  const fs::path session = dir / "session";
  ASSERT_EQ(RunToiled({"--config", config.string(), "--session", session.string()}, dir / "log"), 0)
      << ReadText(dir / "log");

  auto mask = ReadImageAs<uint8_t>(session / "products/heightfield/canvas_mask.png");
  ASSERT_TRUE(mask) << mask.error().message();
  auto truth = sim::ReadCameraTruth(session / "truth");
  ASSERT_TRUE(truth) << truth.error().message();
  auto score = sim::ScoreCanvasMask(*mask, truth->surface);
  ASSERT_TRUE(score) << score.error().message();
  size_t true_canvas = 0;
  for (int y = 0; y < mask->height(); ++y)
    for (int x = 0; x < mask->width(); ++x)
      true_canvas +=
          truth->surface(x, y) == uint8_t(sim::SurfaceCode::kCanvas) && truth->projector_lit(x, y);
  // Most of the canvas the projector reaches (the structured light measures nothing elsewhere)
  // is found: all of it as in the demo, 85 % tilted and moved (its edges by the frame are lost).
  EXPECT_GT(score->kept, size_t(0.8 * double(true_canvas)));
  // Issue 24's goal: no pixel of the frame or the wall more than one camera pixel beyond the
  // canvas's edge. A pixel astride the edge may be kept: its centre ray meets the frame's foot,
  // its decoded point is the canvas's.
  EXPECT_EQ(score->kept_beyond_edge, 0u)
      << "mask pixels on the frame or the wall beyond the canvas's edge, of " << score->kept;

  const auto products = nlohmann::json::parse(ReadText(session / "products/products.json"));
  const auto facts = nlohmann::json::parse(ReadText(session / "truth/truth.json"));
  const double max_height = products["heightfield"]["max_height_mm"].get<double>(),
               true_max = facts["canvas"]["max_height_mm"].get<double>();
  std::printf(
      "%s: %zu mask pixels (of %zu lit canvas pixels), %zu not canvas (%zu beyond its edge); "
      "%.1f x %.1f mm, maximum height %.3f mm (truth %.3f mm)\n",
      GetParam().name, score->kept, true_canvas, score->frame_or_wall_kept, score->kept_beyond_edge,
      products["heightfield"]["size_mm"][0].get<double>(),
      products["heightfield"]["size_mm"][1].get<double>(), max_height, true_max);
  EXPECT_NEAR(max_height, true_max, 0.1 * true_max);
  EXPECT_TRUE(products["heightfield"]["warnings"].empty()) << products["heightfield"].dump(2);
  EXPECT_TRUE(products["reflectance"]["holdout_psnr_db"].is_null())
      << "no light was held out: no held-out PSNR";

  // The same session against a canvas said to be smaller: reported, in the products and the log.
  const fs::path small = WriteDemoRig(dir.path(), GetParam(), "[15, 10]");
  ASSERT_EQ(RunToiled({"--config", small.string(), "--session", session.string(), "--process-only"},
                      dir / "log2"),
            0);
  const auto again = nlohmann::json::parse(ReadText(session / "products/products.json"));
  ASSERT_EQ(again["heightfield"]["warnings"].size(), 1u) << again["heightfield"].dump(2);
  EXPECT_NE(again["heightfield"]["warnings"][0].get<std::string>().find("frame"),
            std::string::npos);
  EXPECT_NE(ReadText(dir / "log2").find("the expected 15.0 x 10.0 mm"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(
    Placements, SmallRigCanvas,
    ::testing::Values(Placement{"as_in_the_demo", 5, ""},
                      Placement{"another_painting_tilted_and_moved", 11,
                                "placement: {offset_mm: [1.5, -1], tilt_deg: 4, tilt_axis_deg: 30, "
                                "rotation_deg: 3}\n"}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

}  // namespace
}  // namespace toile
